#include "himm/common/grid_path.h"

#include <cmath>
#include <limits>
#include <queue>

namespace himm {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
constexpr float kStep[8] = {1, 1, 1, 1, 1.41421356f, 1.41421356f, 1.41421356f, 1.41421356f};

struct Item {
  float d;
  int x, y;
  bool operator>(const Item& o) const { return d > o.d; }
};

}  // namespace

cv::Mat DistanceField(const cv::Mat& cost, const std::vector<cv::Point>& sources) {
  CV_Assert(cost.type() == CV_32FC1);
  cv::Mat dist(cost.size(), CV_32FC1, cv::Scalar(kInf));
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  for (const cv::Point& s : sources) {
    if (!OnGrid(cost, s) || !std::isfinite(cost.at<float>(s))) continue;
    dist.at<float>(s) = 0;
    open.push({0, s.x, s.y});
  }
  while (!open.empty()) {
    const Item it = open.top();
    open.pop();
    if (it.d > dist.at<float>(it.y, it.x)) continue;
    for (int k = 0; k < 8; ++k) {
      const int x = it.x + kDx[k], y = it.y + kDy[k];
      if (x < 0 || y < 0 || x >= cost.cols || y >= cost.rows) continue;
      const float c = cost.at<float>(y, x);
      if (!std::isfinite(c)) continue;
      // No corner cutting: a diagonal step needs both side cells passable.
      if (k >= 4 &&
          (!std::isfinite(cost.at<float>(it.y, x)) || !std::isfinite(cost.at<float>(y, it.x)))) {
        continue;
      }
      const float d = it.d + kStep[k] * c;
      if (d < dist.at<float>(y, x)) {
        dist.at<float>(y, x) = d;
        open.push({d, x, y});
      }
    }
  }
  return dist;
}

std::vector<cv::Point> DescendField(const cv::Mat& field, cv::Point from) {
  std::vector<cv::Point> path;
  if (!OnGrid(field, from) || !std::isfinite(field.at<float>(from))) return path;
  path.push_back(from);
  cv::Point at = from;
  while (field.at<float>(at) > 0) {
    cv::Point best = at;
    float best_d = field.at<float>(at);
    for (int k = 0; k < 8; ++k) {
      const cv::Point n(at.x + kDx[k], at.y + kDy[k]);
      if (OnGrid(field, n) && field.at<float>(n) < best_d) {
        best_d = field.at<float>(n);
        best = n;
      }
    }
    if (best == at) break;  // a plateau: cannot happen with positive costs
    at = best;
    path.push_back(at);
  }
  return path;
}

}  // namespace himm
