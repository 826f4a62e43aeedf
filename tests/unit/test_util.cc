#include "test_util.h"

#include <random>

#include "himm/common/clock.h"

namespace himm::testing {

TempDir::TempDir() {
  path_ = std::filesystem::temp_directory_path() / RandomId("himm-test-");
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

Observation SampleObservation(const std::string& episode, uint32_t step, int w, int h) {
  Observation o;
  o.episode_id = episode;
  o.step = step;
  o.stamp_ns = 1700000000000000000 + step;
  o.pose.position = {1.0 + step, 2.0, 1.2};
  o.pose.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * step, Eigen::Vector3d::UnitZ()));
  // A 65-degree horizontal field of view at every size.
  const double f = 50.0 * w / 64.0;
  o.intrinsics = {static_cast<uint32_t>(w), static_cast<uint32_t>(h), f, f, w / 2.0, h / 2.0};
  cv::Mat bgr(h, w, CV_8UC3);
  cv::RNG rng(step + 1);  // the same step always has the same image
  rng.fill(bgr, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(255));
  o.rgb = *EncodeRgb(bgr, ImageEncoding::kJpeg);
  cv::Mat depth(h, w, CV_32FC1, cv::Scalar(1.5f + 0.01f * step));
  o.depth = *EncodeDepth(depth, ImageEncoding::kPng16Mm);
  Region r;
  r.label = "chair";
  r.score = 0.8f;
  r.box = {1, 2, 10, 12};
  r.box_3d = Box3D{{0, 0, 0}, {0.5, 0.5, 1.0}};
  o.regions.push_back(r);
  o.cognitive_state = CognitiveState::kExploration;
  o.decision_log = "explore the left frontier";
  return o;
}

Episode SampleEpisode(const std::string& id, const std::string& env, const std::string& robot) {
  Episode e;
  e.episode_id = id;
  e.environment_id = env;
  e.robot_id = robot;
  e.task_kind = TaskKind::kEqa;
  e.instruction = "Where is the fridge?";
  e.split = Split::kTrain;
  e.start_ns = 1700000000000000000;
  e.ground_truth_answer = "kitchen";
  e.ground_truth_trajectory = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}};
  return e;
}

}  // namespace himm::testing
