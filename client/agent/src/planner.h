#pragma once

// Navigation on the agent's occupancy map (private to himm_agent).

#include <Eigen/Core>
#include <limits>
#include <opencv2/core.hpp>
#include <vector>

#include "himm/agent/agent.h"
#include "himm/common/occupancy_map.h"

namespace himm::agent {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Ids of floor seen from afar count up from here, above any frontier id of the map.
constexpr uint32_t kFloorIds = 1'000'000;

// `a` wrapped into [-pi, pi].
double Wrap(double a);
// The heading of the camera's optical axis in the map plane (rad).
double YawOf(const Pose& p);

// Where to stand to look again at an object remembered at `target` that a camera at
// `viewpoint` saw: on the line of that view, `standoff` from the target, or the viewpoint itself
// when it was nearer. The line was open when the view was taken, so the object is in sight
// from there, not behind a wall that is merely near it.
Eigen::Vector2d ApproachPoint(const Eigen::Vector2d& target, const Eigen::Vector2d& viewpoint,
                              double standoff);

// A cost map over the agent's occupancy map: cells near obstacles are blocked or dear,
// unknown cells cost more than free ones (the robot prefers known floor but may plan
// through the unseen), and the grid grows to hold goals outside the map. Built for one step;
// not thread-safe.
class Planner {
 public:
  // `extra`: goals the grid must hold. `bumps`: where the bumper found obstacles the camera
  // did not show (too low or too near).
  Planner(const OccupancyMap& map, const Eigen::Vector2d& robot,
          const std::vector<Eigen::Vector2d>& extra, const std::vector<Eigen::Vector2d>& bumps,
          const NavigationOptions& options);

  // Path metres from the robot to the nearest cell within `radius` of `xy`; infinite when
  // there is no path.
  double PathLengthTo(const Eigen::Vector2d& xy, double radius);

  // Floor seen only from afar: each cluster of at least `min_cells` free cells no camera has
  // explored from close, represented by its cell nearest to the robot along a path. Ids
  // count up from kFloorIds.
  std::vector<Frontier> UnexploredFloor(const OccupancyMap& map, int min_cells);

  struct Step {
    bool ok = false;       // a path exists
    bool reached = false;  // the robot is within the goal radius
    double turn = 0, forward = 0;
    double distance = kInf;  // path metres left
  };
  // The next drive toward any point within `radius` of `goal`.
  Step Toward(const Eigen::Vector2d& robot, double yaw, const Eigen::Vector2d& goal, double radius,
              double step_length) const;

 private:
  cv::Point Cell(const Eigen::Vector2d& xy) const;
  Eigen::Vector2d Centre(cv::Point c) const;
  // Path metres from the robot to every cell, computed once.
  const cv::Mat& FromRobot();

  const NavigationOptions& o_;
  double cell_;
  Eigen::Vector2d origin_;
  cv::Mat cost_;
  cv::Point robot_;
  cv::Mat from_robot_;
};

}  // namespace himm::agent
