#pragma once

// The simulated robot in a house: a level RGB-D camera rendered by ray casting, a detector
// and a place classifier with fixed noise models, a localisation estimate with correlated
// error, a drive with actuation noise and a bumper, and the ground truth the benchmark scores
// with (true poses, path length, geodesic distances). docs/simulator.md states the models.

#include <random>

#include "himm/agent/robot.h"
#include "himm/sim/house.h"

namespace himm::sim {

struct CameraSpec {
  int width = 160, height = 120;
  double hfov_deg = 90;
  double mount_height = 1.0;  // metres above the floor
  double max_range = 6.0;     // depth beyond is no reading
};

// The noise models. Changing a value changes the benchmark: they are fixed before it runs.
struct NoiseModel {
  // Depth: Gaussian with sigma = depth_sigma_base + depth_sigma_quadratic * (d - 0.4)^2,
  // the axial noise Nguyen et al. (2012) measured for a Kinect (2.6 cm at 4 m).
  double depth_sigma_base = 0.0012;
  double depth_sigma_quadratic = 0.0019;
  // RGB: per-pixel Gaussian noise, grey levels.
  double rgb_sigma = 4.0;
  // Detection: an object is detectable with at least min_pixels visible pixels; it is
  // detected with probability detect_max * clamp((detect_range - d) / (detect_range - 1), 0,
  // 1) * min(1, pixels / full_pixels), d its median depth.
  int min_pixels = 30;
  int full_pixels = 150;
  double detect_max = 0.95;
  double detect_range = 6.0;
  // Labels: the category is replaced by a look-alike with this probability.
  double label_error = 0.07;
  // Colours: wrong with probability min(colour_error_max, colour_error_base +
  // colour_error_per_m * d) — attributes get harder to read with distance.
  double colour_error_base = 0.04;
  double colour_error_per_m = 0.09;
  double colour_error_max = 0.6;
  // Detector confidence: clamp(score_base - score_per_m * d + N(0, score_sigma), .05, .99).
  double score_base = 0.9, score_per_m = 0.08, score_sigma = 0.05;
  // False detections per frame (Poisson mean) with scores uniform in [0.25, 0.6].
  double false_detections = 0.08;
  // Place classifier: right with this probability, else a uniformly drawn other room type.
  double room_accuracy = 0.9;
  // Localisation: AR(1) error e_t = a e_{t-1} + N(0, sigma), per axis (metres) and in
  // heading (radians).
  double localisation_ar = 0.9;
  double position_sigma = 0.02;
  double heading_sigma = 0.009;
  // Drive: turns scaled by 1 + N(0, turn_scale) plus N(0, turn_sigma) radians, distances
  // scaled by 1 + N(0, drive_scale); the drive stops where the robot's disc would touch an
  // obstacle (the bumper).
  double turn_scale = 0.05;
  double turn_sigma = 0.01;
  double drive_scale = 0.03;
};

struct RenderedView {
  cv::Mat bgr;        // CV_8UC3
  cv::Mat depth_m;    // CV_32FC1, noise-free z-depth, 0 beyond range
  cv::Mat object_id;  // CV_16SC1: index into House::objects, -1 for walls, floor, ceiling
};

// The camera pose of a level camera at `xy` looking along `yaw` (radians, counter-clockwise
// from +x).
Pose CameraPose(const Eigen::Vector2d& xy, double yaw, double mount_height);
Intrinsics CameraIntrinsics(const CameraSpec& spec);
// Ray-casts the house from a level camera.
RenderedView RenderView(const House& house, const Eigen::Vector2d& xy, double yaw,
                        const CameraSpec& spec);

// Geodesic distances over the house's free space to a goal region.
class Geodesic {
 public:
  // The goal: every free robot position within `radius` of any of `boxes` (2D footprints).
  Geodesic(const House& house,
           const std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>>& boxes, double radius);
  // Metres along the shortest collision-free path; +infinity when unreachable.
  double DistanceFrom(const Eigen::Vector2d& xy) const;
  // The shortest path's points, from `xy` to the goal region, z = 0.
  std::vector<Eigen::Vector3d> PathFrom(const Eigen::Vector2d& xy) const;

 private:
  // The cell a path from `xy` starts at, and its field value (cells).
  std::pair<cv::Point, double> Entry(const Eigen::Vector2d& xy) const;

  const House& house_;
  cv::Mat field_;
};

// A robot in a house. Implements the agent's Robot; the rest is ground truth for scoring.
class SimRobot final : public agent::Robot {
 public:
  SimRobot(const House& house, Eigen::Vector2d xy, double yaw, uint64_t seed,
           CameraSpec camera = {}, NoiseModel noise = {});

  agent::Frame Sense() override;
  agent::MotionResult Move(double turn, double forward) override;

  // Ground truth.
  Eigen::Vector2d true_position() const { return xy_; }
  double true_yaw() const { return yaw_; }
  double path_length() const { return path_length_; }
  void reset_path_length() { path_length_ = 0; }
  const std::vector<Eigen::Vector2d>& true_trajectory() const { return trajectory_; }
  int64_t now_ns() const { return clock_ns_; }
  void set_clock(int64_t ns) { clock_ns_ = ns; }

 private:
  void AddSensorNoise(const RenderedView& view, agent::Frame& f);
  void DetectObjects(const RenderedView& view, agent::Frame& f);
  void AddFalseDetections(agent::Frame& f);
  void ClassifyRoom(agent::Frame& f);

  const House& house_;
  Eigen::Vector2d xy_;
  double yaw_;
  std::mt19937_64 rng_;
  CameraSpec camera_;
  NoiseModel noise_;
  Eigen::Vector2d position_error_ = Eigen::Vector2d::Zero();
  double heading_error_ = 0;
  double path_length_ = 0;
  std::vector<Eigen::Vector2d> trajectory_;
  int64_t clock_ns_ = 0;
};

}  // namespace himm::sim
