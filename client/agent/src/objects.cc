#include "objects.h"

#include <algorithm>
#include <map>
#include <opencv2/core.hpp>

namespace himm::agent {

std::string Majority(const std::vector<Vote>& votes, double max_distance, int* count) {
  std::map<std::string, double> tally;
  int n = 0;
  for (const Vote& v : votes) {
    if (v.distance > max_distance || v.value.empty()) continue;
    tally[v.value] += 1.0 + 1e-3 / (1.0 + v.distance);
    ++n;
  }
  if (count != nullptr) *count = n;
  std::string best;
  double best_w = 0;
  for (const auto& [value, w] : tally) {
    if (w > best_w) {
      best_w = w;
      best = value;
    }
  }
  return best;
}

std::optional<Eigen::Vector2d> Locate(const Frame& f, const Detection& d) {
  const int x0 = static_cast<int>(d.box.x + d.box.width * 0.25f);
  const int y0 = static_cast<int>(d.box.y + d.box.height * 0.25f);
  const cv::Rect roi = cv::Rect(x0, y0, std::max(1, static_cast<int>(d.box.width * 0.5f)),
                                std::max(1, static_cast<int>(d.box.height * 0.5f))) &
                       cv::Rect(0, 0, f.depth_m.width, f.depth_m.height);
  std::vector<float> z;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      if (const float d = f.depth_m.depth(x, y); d > 0) z.push_back(d);
    }
  }
  if (z.empty()) return std::nullopt;
  std::nth_element(z.begin(), z.begin() + static_cast<std::ptrdiff_t>(z.size() / 2), z.end());
  const double depth = z[z.size() / 2];
  const Intrinsics& k = f.intrinsics;
  const double u = d.box.x + d.box.width / 2, v = d.box.y + d.box.height / 2;
  const Eigen::Vector3d cam((u - k.cx) / k.fx * depth, (v - k.cy) / k.fy * depth, depth);
  return (f.pose.position + f.pose.orientation.toRotationMatrix() * cam).head<2>().eval();
}

}  // namespace himm::agent
