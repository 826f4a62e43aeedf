// himm-make-episode: writes a recorded episode of a synthetic room with known geometry, for
// tests and the quickstart.
//
// The room is the box [0, 6] x [0, 4] x [0, 2.5] m (environment frame: x east, y north,
// z up). A red "refrigerator" cube stands in the north-east corner, a blue "sofa" box by the
// west wall. The camera (1.2 m high, looking horizontally) walks a circle of radius 1 m around
// (3, 2), turning as it goes; depth is ray-cast exactly, walls carry a checker texture in a
// per-wall colour so that views of different places look different.

#include <CLI/CLI.hpp>
#include <cmath>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "himm/common/episode_format.h"
#include "himm/common/image_codec.h"

namespace {

using Eigen::Vector3d;

struct Box {
  Vector3d min, max;
  cv::Vec3b colour;  // BGR
  const char* label;
};

const Vector3d kRoomMin(0, 0, 0), kRoomMax(6, 4, 2.5);
const Box kObjects[] = {
    {{5.2, 3.2, 0.0}, {6.0, 4.0, 1.8}, {40, 40, 200}, "refrigerator"},
    {{0.0, 0.8, 0.0}, {0.9, 2.6, 0.8}, {170, 90, 40}, "sofa"},
};

// Slab intersection of the ray o + t d with an axis-aligned box; the entry t, if any.
std::optional<double> HitBox(const Vector3d& o, const Vector3d& d, const Box& b) {
  double t0 = 1e-6, t1 = 1e9;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (o[i] < b.min[i] || o[i] > b.max[i]) return std::nullopt;
      continue;
    }
    double a = (b.min[i] - o[i]) / d[i], c = (b.max[i] - o[i]) / d[i];
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
  }
  if (t0 > t1) return std::nullopt;
  return t0;
}

// Exit t of the ray from inside the room, and which face it leaves through (0..5).
std::pair<double, int> HitRoom(const Vector3d& o, const Vector3d& d) {
  double best = 1e9;
  int face = 0;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) continue;
    const double t = ((d[i] > 0 ? kRoomMax[i] : kRoomMin[i]) - o[i]) / d[i];
    if (t > 0 && t < best) {
      best = t;
      face = 2 * i + (d[i] > 0 ? 1 : 0);
    }
  }
  return {best, face};
}

cv::Vec3b WallColour(int face, const Vector3d& p) {
  static const cv::Vec3b kFaces[6] = {{60, 180, 60},  {200, 200, 60}, {60, 140, 220},
                                      {180, 60, 180}, {90, 90, 90},   {230, 230, 230}};
  const int checker =
      (static_cast<int>(std::floor(p.x() * 2)) + static_cast<int>(std::floor(p.y() * 2)) +
       static_cast<int>(std::floor(p.z() * 2))) &
      1;
  cv::Vec3b c = kFaces[face];
  if (checker) c = cv::Vec3b(c[0] * 3 / 4, c[1] * 3 / 4, c[2] * 3 / 4);
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"himm-make-episode - write a synthetic recorded episode with known geometry"};
  std::string out_dir, episode_id = "synthetic-room-0001", env = "synthetic-room";
  std::string robot = "sim-robot-1", rgb_format = "jpeg", split = "train";
  int steps = 12, width = 160, height = 120;
  double fov_deg = 90;
  double rgb_noise = 0;
  bool ended = true;
  app.add_option("DIR", out_dir, "Output directory (absent or empty)")->required();
  app.add_option("--steps", steps, "Observation steps")->check(CLI::Range(1, 100000));
  app.add_option("--width", width, "Image width")->check(CLI::Range(8, 4096));
  app.add_option("--height", height, "Image height")->check(CLI::Range(8, 4096));
  app.add_option("--fov", fov_deg, "Horizontal field of view in degrees");
  app.add_option("--episode-id", episode_id, "Episode id");
  app.add_option("--env", env, "Environment id");
  app.add_option("--robot", robot, "Robot id");
  app.add_option("--split", split, "train | test | live");
  app.add_option("--rgb-format", rgb_format, "jpeg | png")->check(CLI::IsMember({"jpeg", "png"}));
  app.add_option("--rgb-noise", rgb_noise,
                 "Standard deviation of Gaussian sensor noise on RGB, in grey levels");
  app.add_flag("!--open", ended, "Leave the episode open (no outcome)");
  CLI11_PARSE(app, argc, argv);

  himm::Episode e;
  e.episode_id = episode_id;
  e.environment_id = env;
  e.robot_id = robot;
  e.task_kind = himm::TaskKind::kEqa;
  e.instruction = "What color is the refrigerator?";
  e.split = *himm::ParseSplit(split);
  e.start_ns = 1765600000000000000;
  e.ground_truth_answer = "red";

  himm::Intrinsics k;
  k.width = static_cast<uint32_t>(width);
  k.height = static_cast<uint32_t>(height);
  k.fx = k.fy = 0.5 * width / std::tan(0.5 * fov_deg * M_PI / 180.0);
  k.cx = 0.5 * width;
  k.cy = 0.5 * height;

  std::vector<himm::Observation> observations;
  double path = 0;
  Vector3d previous;
  for (int s = 0; s < steps; ++s) {
    const double phase = 2 * M_PI * s / steps;
    const Vector3d c(3 + std::cos(phase), 2 + std::sin(phase), 1.2);
    const double yaw = phase + M_PI / 2;  // facing along the walk
    Eigen::Matrix3d r;
    r.col(0) = Vector3d(std::sin(yaw), -std::cos(yaw), 0);  // camera x: right
    r.col(1) = Vector3d(0, 0, -1);                          // camera y: down
    r.col(2) = Vector3d(std::cos(yaw), std::sin(yaw), 0);   // camera z: forward
    if (s > 0) path += (c - previous).norm();
    previous = c;
    e.ground_truth_trajectory.push_back(c);

    cv::Mat bgr(height, width, CV_8UC3), depth(height, width, CV_32FC1);
    std::vector<cv::Mat> masks;
    for (size_t i = 0; i < std::size(kObjects); ++i)
      masks.emplace_back(cv::Mat::zeros(height, width, CV_8UC1));
    for (int v = 0; v < height; ++v) {
      for (int u = 0; u < width; ++u) {
        const Vector3d ray_cam((u + 0.5 - k.cx) / k.fx, (v + 0.5 - k.cy) / k.fy, 1.0);
        const Vector3d d = r * ray_cam;
        auto [t, face] = HitRoom(c, d);
        cv::Vec3b colour = WallColour(face, c + t * d);
        for (size_t i = 0; i < std::size(kObjects); ++i) {
          if (auto tb = HitBox(c, d, kObjects[i]); tb && *tb < t) {
            t = *tb;
            colour = kObjects[i].colour;
            masks[i].at<uint8_t>(v, u) = 255;
          }
        }
        for (size_t i = 0; i < std::size(kObjects); ++i) {
          if (masks[i].at<uint8_t>(v, u) && colour != kObjects[i].colour)
            masks[i].at<uint8_t>(v, u) = 0;
        }
        bgr.at<cv::Vec3b>(v, u) = colour;
        depth.at<float>(v, u) = static_cast<float>(t);  // ray_cam.z == 1: t is z-depth
      }
    }
    if (rgb_noise > 0) {
      cv::Mat noise(bgr.size(), CV_16SC3);
      cv::RNG rng(static_cast<uint64_t>(s) + 1);  // reproducible per step
      rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(rgb_noise));
      cv::Mat noisy;
      bgr.convertTo(noisy, CV_16SC3);
      noisy += noise;
      noisy.convertTo(bgr, CV_8UC3);  // saturating
    }
    himm::Observation o;
    o.episode_id = episode_id;
    o.step = static_cast<uint32_t>(s);
    o.stamp_ns = e.start_ns + static_cast<int64_t>(s) * 500000000;
    o.pose.position = c;
    o.pose.orientation = Eigen::Quaterniond(r).normalized();
    o.intrinsics = k;
    o.rgb = *himm::EncodeRgb(
        bgr, rgb_format == "png" ? himm::ImageEncoding::kPng : himm::ImageEncoding::kJpeg);
    o.depth = *himm::EncodeDepth(depth, himm::ImageEncoding::kPng16Mm);
    for (size_t i = 0; i < std::size(kObjects); ++i) {
      const cv::Rect box = cv::boundingRect(masks[i]);
      if (box.area() < 4) continue;
      himm::Region region;
      region.label = kObjects[i].label;
      region.score = 0.9f;
      region.box = {static_cast<float>(box.x), static_cast<float>(box.y),
                    static_cast<float>(box.width), static_cast<float>(box.height)};
      cv::imencode(".png", masks[i], region.mask_png);
      region.box_3d = himm::Box3D{kObjects[i].min, kObjects[i].max};
      o.regions.push_back(std::move(region));
    }
    o.cognitive_state = s + 1 < steps ? himm::CognitiveState::kExploration
                                      : himm::CognitiveState::kCheckReadyToAnswer;
    o.decision_log = "step " + std::to_string(s) + ": " +
                     (o.regions.empty() ? std::string("no target in view, keep exploring")
                                        : "saw " + o.regions[0].label);
    observations.push_back(std::move(o));
  }
  if (ended) {
    e.end_ns = e.start_ns + static_cast<int64_t>(steps) * 500000000;
    e.outcome = {true, "red", path};
  }

  auto writer = himm::EpisodeWriter::Create(out_dir, e);
  if (!writer.ok()) {
    std::cerr << "himm-make-episode: " << writer.status().ToString() << "\n";
    return 1;
  }
  for (const auto& o : observations) {
    if (auto st = (*writer)->AddStep(o); !st.ok()) {
      std::cerr << "himm-make-episode: " << st.ToString() << "\n";
      return 1;
    }
  }
  if (auto st = (*writer)->Finish(); !st.ok()) {
    std::cerr << "himm-make-episode: " << st.ToString() << "\n";
    return 1;
  }
  std::cout << "wrote " << steps << " steps to " << out_dir << "\n";
  return 0;
}
