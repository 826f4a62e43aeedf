#pragma once

// Cameras of level-mounted robots: the pose of a camera looking horizontally, and pinhole
// intrinsics from a field of view.

#include "himm/common/types.h"

namespace himm {

// A camera at `position` looking horizontally along `yaw` (radians from +x,
// counter-clockwise), in the convention of Pose (x right, y down, z forward).
Pose LevelCamera(const Eigen::Vector3d& position, double yaw);
// Pinhole intrinsics with a horizontal field of view in degrees, principal point centred.
Intrinsics PinholeIntrinsics(int width, int height, double fov_deg);

}  // namespace himm
