#include "planner.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "himm/common/grid_path.h"
#include "himm/common/occupancy_grid.h"

namespace himm::agent {

using Eigen::Vector2d;

double Wrap(double a) { return std::remainder(a, 2 * M_PI); }

double YawOf(const Pose& p) {
  const Eigen::Vector3d z = p.orientation * Eigen::Vector3d::UnitZ();
  return std::atan2(z.y(), z.x());
}

Vector2d ApproachPoint(const Vector2d& target, const Vector2d& viewpoint, double standoff) {
  const Vector2d back = viewpoint - target;
  if (back.norm() <= standoff) return viewpoint;
  return target + standoff * back.normalized();
}

Planner::Planner(const OccupancyMap& map, const Vector2d& robot, const std::vector<Vector2d>& extra,
                 const std::vector<Vector2d>& bumps, const NavigationOptions& options)
    : o_(options), cell_(map.options().cell_size) {
  Vector2d lo = map.origin(), hi = map.origin() + cell_ * Vector2d(map.width(), map.height());
  for (const Vector2d& p : extra) {
    lo = lo.cwiseMin(p - Vector2d::Constant(2.0));
    hi = hi.cwiseMax(p + Vector2d::Constant(2.0));
  }
  lo = lo.cwiseMin(robot - Vector2d::Constant(1.0));
  hi = hi.cwiseMax(robot + Vector2d::Constant(1.0));
  const cv::Point offset(static_cast<int>(std::floor((map.origin().x() - lo.x()) / cell_)),
                         static_cast<int>(std::floor((map.origin().y() - lo.y()) / cell_)));
  origin_ = map.origin() - cell_ * Vector2d(offset.x, offset.y);
  const int cols = static_cast<int>(std::ceil((hi.x() - origin_.x()) / cell_)) + 1;
  const int rows = static_cast<int>(std::ceil((hi.y() - origin_.y()) / cell_)) + 1;
  cv::Mat occupied = cv::Mat::zeros(rows, cols, CV_8UC1);
  cost_ = cv::Mat(rows, cols, CV_32FC1, cv::Scalar(static_cast<float>(o_.unknown_cost)));
  const cv::Mat& cells = map.grid().cells();
  for (int y = 0; y < cells.rows; ++y) {
    for (int x = 0; x < cells.cols; ++x) {
      const auto s = static_cast<CellState>(cells.at<uint8_t>(y, x));
      const cv::Point c(x + offset.x, y + offset.y);
      if (s == CellState::kFree) cost_.at<float>(c) = 1.0f;
      if (s == CellState::kOccupied) occupied.at<uint8_t>(c) = 1;
    }
  }
  for (const Vector2d& b : bumps) {
    if (OnGrid(occupied, Cell(b))) occupied.at<uint8_t>(Cell(b)) = 1;
  }
  // Cells within blocked_distance of an obstacle cannot be entered, cells nearer than the
  // clearance cost more the nearer they are: paths keep clear of walls where they can and
  // squeeze through a narrow door where they must (the bumper catches the rest).
  cv::Mat distance;
  cv::Mat not_occupied = occupied == 0;
  cv::distanceTransform(not_occupied, distance, cv::DIST_L2, 3);
  const double blocked = o_.blocked_distance, clearance = o_.clearance;
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const double d = distance.at<float>(y, x) * cell_;
      float& c = cost_.at<float>(y, x);
      if (d < blocked) {
        c = std::numeric_limits<float>::infinity();
      } else if (d < clearance) {
        c *= static_cast<float>(1.0 + o_.clearance_cost * (clearance - d) / (clearance - blocked));
      }
    }
  }
  // The robot may always leave where it stands, even within the clearance of an obstacle.
  robot_ = Cell(robot);
  const int r = static_cast<int>(std::ceil(clearance / cell_));
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const cv::Point c(robot_.x + dx, robot_.y + dy);
      // Where the robot stands is no obstacle, whatever noisy depth said.
      const bool under = std::abs(dx) <= 1 && std::abs(dy) <= 1;
      if (OnGrid(cost_, c) && (under || !occupied.at<uint8_t>(c)) &&
          !std::isfinite(cost_.at<float>(c))) {
        cost_.at<float>(c) = static_cast<float>(o_.leave_cost);
      }
    }
  }
}

cv::Point Planner::Cell(const Vector2d& xy) const {
  return {static_cast<int>(std::floor((xy.x() - origin_.x()) / cell_)),
          static_cast<int>(std::floor((xy.y() - origin_.y()) / cell_))};
}

Vector2d Planner::Centre(cv::Point c) const {
  return origin_ + cell_ * Vector2d(c.x + 0.5, c.y + 0.5);
}

const cv::Mat& Planner::FromRobot() {
  if (from_robot_.empty()) from_robot_ = DistanceField(cost_, {robot_});
  return from_robot_;
}

double Planner::PathLengthTo(const Vector2d& xy, double radius) {
  const cv::Point c = Cell(xy);
  const int r = static_cast<int>(std::ceil(radius / cell_));
  double best = kInf;
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const cv::Point n(c.x + dx, c.y + dy);
      if (OnGrid(cost_, n) && (Centre(n) - xy).norm() <= radius) {
        best = std::min(best, static_cast<double>(FromRobot().at<float>(n)) * cell_);
      }
    }
  }
  return best;
}

std::vector<Frontier> Planner::UnexploredFloor(const OccupancyMap& map, int min_cells) {
  const OccupancyGrid& grid = map.grid();
  cv::Mat mask = (grid.cells() == static_cast<uint8_t>(CellState::kFree)) & (grid.explored() == 0);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  std::vector<Frontier> out(static_cast<size_t>(std::max(0, n - 1)));
  std::vector<double> best(out.size(), kInf);
  const double c = map.options().cell_size;
  for (int y = 0; y < labels.rows; ++y) {
    for (int x = 0; x < labels.cols; ++x) {
      const int label = labels.at<int>(y, x);
      if (label == 0 || stats.at<int>(label, cv::CC_STAT_AREA) < min_cells) continue;
      const Vector2d p = map.origin() + c * Vector2d(x + 0.5, y + 0.5);
      const cv::Point pc = Cell(p);
      const double d = OnGrid(cost_, pc) ? FromRobot().at<float>(pc) * cell_ : kInf;
      const size_t i = static_cast<size_t>(label - 1);
      if (d < best[i]) {
        best[i] = d;
        out[i].point = p;
        out[i].cells = static_cast<uint32_t>(stats.at<int>(label, cv::CC_STAT_AREA));
      }
    }
  }
  std::vector<Frontier> found;
  for (size_t i = 0; i < out.size(); ++i) {
    if (!std::isfinite(best[i])) continue;
    out[i].id = kFloorIds + static_cast<uint32_t>(found.size());
    out[i].centroid = out[i].point;
    found.push_back(out[i]);
  }
  return found;
}

Planner::Step Planner::Toward(const Vector2d& robot, double yaw, const Vector2d& goal,
                              double radius, double step_length) const {
  Step s;
  if ((robot - goal).norm() <= radius) {
    s.ok = s.reached = true;
    s.distance = 0;
    return s;
  }
  std::vector<cv::Point> sources;
  const int r = static_cast<int>(std::ceil(radius / cell_));
  const cv::Point g = Cell(goal);
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const cv::Point c(g.x + dx, g.y + dy);
      if (OnGrid(cost_, c) && (Centre(c) - goal).norm() <= radius) sources.push_back(c);
    }
  }
  const cv::Mat field = DistanceField(cost_, sources);
  const std::vector<cv::Point> path = DescendField(field, robot_);
  if (path.empty()) return s;
  s.ok = true;
  s.distance = field.at<float>(robot_) * cell_;
  const size_t ahead = std::min(path.size() - 1, static_cast<size_t>(step_length / cell_));
  const Vector2d wp = ahead == 0 ? goal : Centre(path[ahead]);
  const Vector2d d = wp - robot;
  s.turn = Wrap(std::atan2(d.y(), d.x()) - yaw);
  s.forward = std::abs(s.turn) > o_.max_drive_turn ? 0.0 : std::min(step_length, d.norm());
  if (path.size() <= 2) s.reached = s.forward < 0.05;
  return s;
}

}  // namespace himm::agent
