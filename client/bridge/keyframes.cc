#include "himm/bridge/keyframes.h"

#include <algorithm>
#include <cstdlib>
#include <utility>

#include "himm/bridge/depth_registration.h"
#include "himm/common/image_codec.h"

namespace himm::bridge {

std::string_view ToString(DropReason r) {
  switch (r) {
    case DropReason::kUnpaired:
      return "unpaired";
    case DropReason::kNoCameraInfo:
      return "no_camera_info";
    case DropReason::kSizeMismatch:
      return "size_mismatch";
    case DropReason::kUnregistered:
      return "unregistered_depth";
    case DropReason::kNoTransform:
      return "no_transform";
    case DropReason::kTooSoon:
      return "too_soon";
    case DropReason::kNotMoved:
      return "not_moved";
    case DropReason::kUndecodable:
      return "undecodable";
    case DropReason::kCount:
      break;
  }
  return "unknown";
}

std::optional<FramePair> FramePairer::Add(CameraImage frame) {
  auto& queue = frame.depth ? depth_ : colour_;
  queue.push_back(std::move(frame));
  while (queue.size() > options_.max_waiting) {
    queue.pop_front();
    ++unpaired_;
  }
  return Match();
}

// The oldest colour frame pairs with the nearest depth frame within the skew; a colour
// frame that no depth frame can reach any more (the newest depth is past it by more than
// the skew) is dropped, and so is a depth frame no colour frame can reach.
std::optional<FramePair> FramePairer::Match() {
  const int64_t skew = options_.max_skew_ns;
  while (!colour_.empty() && !depth_.empty()) {
    const int64_t c = colour_.front().header.stamp_ns;
    size_t best = depth_.size();
    int64_t best_gap = 0;
    for (size_t i = 0; i < depth_.size(); ++i) {
      const int64_t gap = std::llabs(depth_[i].header.stamp_ns - c);
      if (gap <= skew && (best == depth_.size() || gap < best_gap)) {
        best = i;
        best_gap = gap;
      }
    }
    if (best < depth_.size()) {
      FramePair pair{std::move(colour_.front()), std::move(depth_[best])};
      colour_.pop_front();
      unpaired_ += best;  // the depth frames before it have no colour frame left
      depth_.erase(depth_.begin(), depth_.begin() + static_cast<long>(best) + 1);
      return pair;
    }
    if (depth_.back().header.stamp_ns > c + skew) {
      colour_.pop_front();
      ++unpaired_;
      continue;
    }
    if (colour_.back().header.stamp_ns > depth_.front().header.stamp_ns + skew) {
      depth_.pop_front();
      ++unpaired_;
      continue;
    }
    break;  // both may still get their partner
  }
  return std::nullopt;
}

std::optional<DropReason> KeyframeSelector::Consider(int64_t stamp_ns, const Pose& pose) {
  if (last_) {
    const auto& [last_ns, last_pose] = *last_;
    const int64_t since = stamp_ns - last_ns;
    if (since < options_.min_interval_ns) return DropReason::kTooSoon;
    const double moved = (pose.position - last_pose.position).norm();
    const double turned = pose.orientation.angularDistance(last_pose.orientation);
    const bool enough = moved >= options_.min_translation_m || turned >= options_.min_rotation_rad;
    const bool some =
        moved >= options_.still_translation_m || turned >= options_.still_rotation_rad;
    if (!enough && !(since >= options_.max_interval_ns && some)) return DropReason::kNotMoved;
  }
  last_ = {stamp_ns, pose};
  return std::nullopt;
}

namespace {

template <class Sized>
std::string Size(const Sized& s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

}  // namespace

ObservationPipeline::ObservationPipeline(const TransformBuffer& tf, CameraTopics topics,
                                         KeyframeOptions options, ImageOptions images)
    : tf_(tf),
      topics_(std::move(topics)),
      images_(images),
      pairer_(options),
      selector_(options),
      max_detection_sets_(options.max_detection_sets) {}

void ObservationPipeline::Drop(DropReason r, std::string detail) {
  ++dropped_[static_cast<size_t>(r)];
  last_problem_ = std::string(ToString(r)) + (detail.empty() ? "" : ": " + detail);
}

std::optional<Observation> ObservationPipeline::Add(CameraImage frame) {
  std::optional<FramePair> pair = pairer_.Add(std::move(frame));
  // The pairer counts what it dropped; the pipeline keeps those counts with its own.
  const uint64_t unpaired = pairer_.unpaired();
  for (; unpaired_seen_ < unpaired; ++unpaired_seen_) Drop(DropReason::kUnpaired);
  if (!pair) return std::nullopt;
  return FromPair(std::move(*pair));
}

Status ObservationPipeline::Register(CameraImage& depth, const Rigid& colour_from_depth) const {
  const Intrinsics& dk = depth_calibration_->intrinsics;
  HIMM_ASSIGN_OR_RETURN(cv::Mat metres, DecodeDepth(depth.image, static_cast<int>(dk.width),
                                                    static_cast<int>(dk.height)));
  const cv::Mat registered = RegisterDepth(metres, dk, calibration_->intrinsics, colour_from_depth);
  HIMM_ASSIGN_OR_RETURN(depth.image, EncodeDepth(registered, ImageEncoding::kPng16Mm));
  depth.width = calibration_->intrinsics.width;
  depth.height = calibration_->intrinsics.height;
  return Status::Ok();
}

void ObservationPipeline::AddDetections(Detections detections) {
  const int64_t stamp = detections.header.stamp_ns;
  detections_[stamp] = std::move(detections);
  while (detections_.size() > max_detection_sets_) detections_.erase(detections_.begin());
}

const Detections* ObservationPipeline::DetectionsAt(int64_t stamp_ns) const {
  // Detectors copy the image's header; a millisecond covers stamps rounded on the way.
  auto it = detections_.lower_bound(stamp_ns - 1'000'000);
  if (it == detections_.end() || it->first > stamp_ns + 1'000'000) return nullptr;
  return &it->second;
}

bool ObservationPipeline::HasDetections(int64_t stamp_ns) const {
  return DetectionsAt(stamp_ns) != nullptr;
}

std::vector<Region> ObservationPipeline::RegionsOf(const CameraImage& c) const {
  const Detections* found = DetectionsAt(c.header.stamp_ns);
  if (found == nullptr) return {};
  const Detections& d = *found;
  if (!d.header.frame_id.empty() && d.header.frame_id != c.header.frame_id) return {};
  std::vector<Region> out;
  const auto width = static_cast<float>(c.width), height = static_cast<float>(c.height);
  for (Region r : d.regions) {
    const float x0 = std::clamp(r.box.x, 0.0f, width), y0 = std::clamp(r.box.y, 0.0f, height);
    const float x1 = std::clamp(r.box.x + r.box.width, 0.0f, width);
    const float y1 = std::clamp(r.box.y + r.box.height, 0.0f, height);
    if (x1 - x0 < 1 || y1 - y0 < 1) continue;  // outside the image, or less than a pixel
    r.box = {x0, y0, x1 - x0, y1 - y0};
    out.push_back(std::move(r));
  }
  return out;
}

std::optional<Observation> ObservationPipeline::FromPair(FramePair pair) {
  const CameraImage& c = pair.colour;
  const CameraImage& d = pair.depth;
  if (!calibration_) {
    Drop(DropReason::kNoCameraInfo, "no camera_info received yet");
    return std::nullopt;
  }
  const Intrinsics& k = calibration_->intrinsics;
  if (c.width != k.width || c.height != k.height) {
    Drop(DropReason::kSizeMismatch, "colour " + Size(c) + ", camera_info " + Size(k));
    return std::nullopt;
  }
  // Depth in its own frame is registered to colour once the frame is a keyframe.
  std::optional<Rigid> colour_from_depth;
  if (d.header.frame_id == c.header.frame_id) {
    if (d.width != c.width || d.height != c.height) {
      Drop(DropReason::kSizeMismatch, "colour " + Size(c) + ", depth " + Size(d));
      return std::nullopt;
    }
  } else {
    if (!depth_calibration_) {
      Drop(DropReason::kUnregistered, "depth in '" + d.header.frame_id + "', colour in '" +
                                          c.header.frame_id +
                                          "', and no depth camera_info to register it with");
      return std::nullopt;
    }
    const Intrinsics& dk = depth_calibration_->intrinsics;
    if (d.width != dk.width || d.height != dk.height) {
      Drop(DropReason::kSizeMismatch, "depth " + Size(d) + ", its camera_info " + Size(dk));
      return std::nullopt;
    }
    auto between = tf_.Lookup(c.header.frame_id, d.header.frame_id, d.header.stamp_ns);
    if (!between.ok()) {
      Drop(DropReason::kNoTransform, between.status().message());
      return std::nullopt;
    }
    colour_from_depth = *between;
  }
  auto pose = tf_.Lookup(topics_.map_frame, c.header.frame_id, c.header.stamp_ns);
  if (!pose.ok()) {
    Drop(DropReason::kNoTransform, pose.status().message());
    return std::nullopt;
  }
  const Pose camera{pose->translation, pose->rotation};
  if (auto why = selector_.Consider(c.header.stamp_ns, camera)) {
    Drop(*why);
    return std::nullopt;
  }
  for (CameraImage* frame : {&pair.colour, &pair.depth}) {
    if (Status st = CompleteImage(*frame, images_); !st.ok()) {
      Drop(DropReason::kUndecodable, st.message());
      return std::nullopt;
    }
  }
  if (colour_from_depth) {
    if (Status st = Register(pair.depth, *colour_from_depth); !st.ok()) {
      Drop(DropReason::kUndecodable, st.message());
      return std::nullopt;
    }
  }
  Observation obs;
  obs.stamp_ns = c.header.stamp_ns;
  obs.pose = camera;
  obs.intrinsics = k;
  obs.regions = RegionsOf(pair.colour);
  obs.rgb = std::move(pair.colour.image);
  obs.depth = std::move(pair.depth.image);
  ++observations_;
  return obs;
}

}  // namespace himm::bridge
