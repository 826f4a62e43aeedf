#include "himm/bridge/depth_registration.h"

#include <cmath>

namespace himm::bridge {

cv::Mat RegisterDepth(const cv::Mat& depth_m, const Intrinsics& depth_k, const Intrinsics& colour_k,
                      const Rigid& colour_from_depth) {
  const int width = static_cast<int>(colour_k.width), height = static_cast<int>(colour_k.height);
  cv::Mat out(height, width, CV_32FC1, cv::Scalar(0));
  const Eigen::Matrix3d r = colour_from_depth.rotation.toRotationMatrix();
  const Eigen::Vector3d& t = colour_from_depth.translation;
  for (int v = 0; v < depth_m.rows; ++v) {
    const float* row = depth_m.ptr<float>(v);
    // The ray through each pixel's centre, scaled by its reading.
    const double y = (v - depth_k.cy) / depth_k.fy;
    for (int u = 0; u < depth_m.cols; ++u) {
      const float z = row[u];
      if (!(z > 0)) continue;
      const Eigen::Vector3d p(z * (u - depth_k.cx) / depth_k.fx, z * y, z);
      const Eigen::Vector3d q = r * p + t;
      if (!(q.z() > 0)) continue;
      const long cu = std::lround(colour_k.fx * q.x() / q.z() + colour_k.cx);
      const long cv = std::lround(colour_k.fy * q.y() / q.z() + colour_k.cy);
      if (cu < 0 || cv < 0 || cu >= width || cv >= height) continue;
      float& at = out.at<float>(static_cast<int>(cv), static_cast<int>(cu));
      const auto depth = static_cast<float>(q.z());
      if (at == 0 || depth < at) at = depth;
    }
  }
  return out;
}

}  // namespace himm::bridge
