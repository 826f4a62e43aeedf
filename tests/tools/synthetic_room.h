#pragma once

// A synthetic room with known geometry, rendered exactly: the 6 x 4 x 2.5 m box
// [0, 6] x [0, 4] x [0, 2.5] (x east, y north, z up) with a red refrigerator in the
// north-east corner and a blue sofa by the west wall. Walls carry a checker texture in a
// per-wall colour, so views of different places look different. Used by himm-make-episode
// and by tests that need ground truth.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "himm/common/camera.h"
#include "himm/common/types.h"

namespace himm::testing {

struct RoomObject {
  Eigen::Vector3d min, max;
  cv::Vec3b colour;  // BGR
  std::string label;
};

const std::vector<RoomObject>& RoomObjects();
inline const Eigen::Vector3d kRoomMin(0, 0, 0);
inline const Eigen::Vector3d kRoomMax(6, 4, 2.5);

struct RoomView {
  cv::Mat bgr;                 // CV_8UC3
  cv::Mat depth;               // CV_32FC1 metres (z-depth)
  std::vector<cv::Mat> masks;  // CV_8UC1 per RoomObjects() entry, 255 where it is visible
};

using himm::LevelCamera;
using himm::PinholeIntrinsics;
// Ray-casts the room as seen from `pose`.
RoomView RenderRoom(const Pose& pose, const Intrinsics& k);
// The same room furnished with `objects` instead (moved, removed or added ones); masks follow
// their order.
RoomView RenderRoom(const Pose& pose, const Intrinsics& k, const std::vector<RoomObject>& objects);

// What a perfect detector reports of `view` (rendered with `objects`): a region per object
// whose visible part's bounding box covers at least `min_box_area` pixels, with its label,
// that box and the PNG of its mask. No 3D box: himmd measures it from the depth in the mask.
std::vector<Region> PerfectDetections(const RoomView& view, const std::vector<RoomObject>& objects,
                                      int min_box_area = 4);

// The observation a robot with a perfect detector sends from `pose` in the room furnished with
// `objects`: JPEG, 16-bit depth PNG and PerfectDetections(view, objects, min_box_area). The
// rendering goes to `view` when given.
Observation RoomObservation(const std::string& episode_id, uint32_t step, int64_t stamp_ns,
                            const Pose& pose, const Intrinsics& k,
                            const std::vector<RoomObject>& objects, int min_box_area = 4,
                            RoomView* view = nullptr);

}  // namespace himm::testing
