#include "himm/common/camera.h"

#include <cmath>

namespace himm {

Pose LevelCamera(const Eigen::Vector3d& position, double yaw) {
  Eigen::Matrix3d r;
  r.col(0) = Eigen::Vector3d(std::sin(yaw), -std::cos(yaw), 0);  // camera x: right
  r.col(1) = Eigen::Vector3d(0, 0, -1);                          // camera y: down
  r.col(2) = Eigen::Vector3d(std::cos(yaw), std::sin(yaw), 0);   // camera z: forward
  Pose p;
  p.position = position;
  p.orientation = Eigen::Quaterniond(r).normalized();
  return p;
}

Intrinsics PinholeIntrinsics(int width, int height, double fov_deg) {
  Intrinsics k;
  k.width = static_cast<uint32_t>(width);
  k.height = static_cast<uint32_t>(height);
  k.fx = k.fy = 0.5 * width / std::tan(0.5 * fov_deg * M_PI / 180.0);
  k.cx = 0.5 * width;
  k.cy = 0.5 * height;
  return k;
}

}  // namespace himm
