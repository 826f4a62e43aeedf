#pragma once

// From a camera's frames to the observations himm stores: colour and depth paired by
// approximate time, a keyframe chosen by motion and time, and the observation made of a
// keyframe, its camera's intrinsics and its pose in the environment's map frame. himm-recorder
// runs it on live topics and himmctl import-bag on a bag's records; every frame that does not
// become an observation is counted by its reason.

#include <array>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "himm/bridge/ros_messages.h"
#include "himm/bridge/transform_buffer.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bridge {

// Why a frame did not become an observation.
enum class DropReason : uint8_t {
  kUnpaired,      // no depth frame (or colour frame) within the skew bound came with it
  kNoCameraInfo,  // no calibration of its size was received yet
  kSizeMismatch,  // colour, depth and calibration disagree on the image's size
  kUnregistered,  // depth in another frame than colour (publish depth aligned to colour)
  kNoTransform,   // the camera's pose in the map frame at its stamp was not known
  kTooSoon,       // within min_interval of the last keyframe
  kNotMoved,      // the robot had not moved or turned enough since the last keyframe
  kUndecodable,   // the message could not be decoded
  kCount,
};
std::string_view ToString(DropReason r);

struct KeyframeOptions {
  // Colour and depth frames at most this far apart pair. Default: 20 ms (a frame at 30 fps
  // is 33 ms).
  int64_t max_skew_ns = 20'000'000;
  // Frames waiting for their partner, per stream; older ones are dropped unpaired.
  size_t max_waiting = 30;
  // A keyframe needs this long since the last one, and this much motion: translation of the
  // camera, or its rotation. Default: 0.2 s, 0.25 m, 15 degrees.
  int64_t min_interval_ns = 200'000'000;
  double min_translation_m = 0.25;
  double min_rotation_rad = 0.2618;
  // After this long without one, any motion past the noise floor makes a keyframe (a slow
  // robot still leaves a trail); a robot standing still stores nothing. Default: 2 s,
  // 2 cm, 2 degrees.
  int64_t max_interval_ns = 2'000'000'000;
  double still_translation_m = 0.02;
  double still_rotation_rad = 0.0349;
  // Detection sets kept for the frames still to come; the oldest go first.
  size_t max_detection_sets = 100'000;
};

// A colour frame with the depth frame taken with it.
struct FramePair {
  CameraImage colour;
  CameraImage depth;
};

// Pairs colour and depth frames by approximate time, whichever order they arrive in. Not
// thread-safe: one caller feeds it (the recorder serialises its callbacks onto one thread).
class FramePairer {
 public:
  explicit FramePairer(KeyframeOptions options = {}) : options_(options) {}

  // Adds a frame; returns the pair it completes, if any. Frames older than a pair made, or
  // pushed out of a full queue, are counted as dropped (kUnpaired).
  std::optional<FramePair> Add(CameraImage frame);
  uint64_t unpaired() const { return unpaired_; }

 private:
  std::optional<FramePair> Match();
  KeyframeOptions options_;
  std::deque<CameraImage> colour_, depth_;
  uint64_t unpaired_ = 0;
};

// Chooses keyframes by motion and time. Not thread-safe.
class KeyframeSelector {
 public:
  explicit KeyframeSelector(KeyframeOptions options = {}) : options_(options) {}
  // Whether a frame at `stamp_ns` with the camera at `pose` (map frame) is a keyframe; if so
  // it becomes the reference for the next. The reason when it is not.
  std::optional<DropReason> Consider(int64_t stamp_ns, const Pose& pose);

 private:
  KeyframeOptions options_;
  std::optional<std::pair<int64_t, Pose>> last_;
};

// The whole pipeline for one camera: frames and calibrations in, observations out.
struct CameraTopics {
  std::string map_frame = "map";  // the environment's frame (REP 105), z up
};

class ObservationPipeline {
 public:
  // Frames read with ImageOptions::header_only get their pixels decoded with `images` once
  // they make a keyframe.
  ObservationPipeline(const TransformBuffer& tf, CameraTopics topics, KeyframeOptions options = {},
                      ImageOptions images = {});

  void SetCalibration(CameraCalibration calibration) { calibration_ = std::move(calibration); }
  // The depth camera's, for depth published in its own optical frame: such depth is
  // registered to colour (depth_registration.h) through the transform between the two
  // frames at the depth frame's stamp. Without it, unaligned depth is dropped unregistered.
  void SetDepthCalibration(CameraCalibration calibration) {
    depth_calibration_ = std::move(calibration);
  }
  // A detector's regions for the colour image of their header's stamp (and frame): the
  // keyframe made of that image gets them, clipped to it. The last `max_detection_sets`
  // are kept (a bag's are all added before its frames).
  void AddDetections(Detections detections);
  // Whether detections for the colour image of `stamp_ns` have arrived (RegionsOf's match).
  bool HasDetections(int64_t stamp_ns) const;
  // A colour or depth frame; returns the observation it completes, if it makes one. The
  // observation's episode id and step are the caller's to set.
  std::optional<Observation> Add(CameraImage frame);
  // A frame that could not be decoded.
  void CountUndecodable() { Drop(DropReason::kUndecodable); }

  uint64_t dropped(DropReason r) const { return dropped_[static_cast<size_t>(r)]; }
  uint64_t observations() const { return observations_; }
  // The last reason a frame was dropped, with its detail ("map -> camera at ...: ...").
  const std::string& last_problem() const { return last_problem_; }

 private:
  void Drop(DropReason r, std::string detail = "");
  std::optional<Observation> FromPair(FramePair pair);
  // Replaces `depth`'s pixels by their registration to the colour camera.
  Status Register(CameraImage& depth, const Rigid& colour_from_depth) const;
  // The detections of the colour image of `stamp_ns`; nullptr when none arrived.
  const Detections* DetectionsAt(int64_t stamp_ns) const;
  // The regions detected on the colour image `c`, clipped to it.
  std::vector<Region> RegionsOf(const CameraImage& c) const;

  const TransformBuffer& tf_;
  CameraTopics topics_;
  ImageOptions images_;
  FramePairer pairer_;
  KeyframeSelector selector_;
  size_t max_detection_sets_;
  std::optional<CameraCalibration> calibration_, depth_calibration_;
  std::map<int64_t, Detections> detections_;  // by stamp
  std::array<uint64_t, static_cast<size_t>(DropReason::kCount)> dropped_{};
  uint64_t observations_ = 0;
  uint64_t unpaired_seen_ = 0;
  std::string last_problem_;
};

}  // namespace himm::bridge
