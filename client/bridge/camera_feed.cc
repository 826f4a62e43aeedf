#include "himm/bridge/camera_feed.h"

#include <algorithm>

namespace himm::bridge {

namespace {

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

}  // namespace

std::string_view ToString(FeedRole role) {
  switch (role) {
    case FeedRole::kColour:
      return "colour";
    case FeedRole::kDepth:
      return "depth";
    case FeedRole::kCameraInfo:
      return "camera_info";
    case FeedRole::kDepthCameraInfo:
      return "depth_camera_info";
    case FeedRole::kDetections:
      return "detections";
    case FeedRole::kTf:
      return "tf";
    case FeedRole::kTfStatic:
      return "tf_static";
    case FeedRole::kOther:
      break;
  }
  return "other";
}

FeedRole RoleOf(const FeedTopics& topics, std::string_view name) {
  const std::pair<const std::string&, FeedRole> roles[] = {
      {topics.colour, FeedRole::kColour},
      {topics.depth, FeedRole::kDepth},
      {topics.camera_info, FeedRole::kCameraInfo},
      {topics.depth_camera_info, FeedRole::kDepthCameraInfo},
      {topics.detections, FeedRole::kDetections},
      {topics.tf, FeedRole::kTf},
      {topics.tf_static, FeedRole::kTfStatic}};
  for (const auto& [topic, role] : roles) {
    if (!topic.empty() && topic == name) return role;
  }
  return FeedRole::kOther;
}

std::string_view LiveTypeOf(FeedRole role, std::string_view name) {
  switch (role) {
    case FeedRole::kColour:
    case FeedRole::kDepth:
      return EndsWith(name, "/compressed") || EndsWith(name, "/compressedDepth")
                 ? ros_type::kCompressedImage
                 : ros_type::kImage;
    case FeedRole::kCameraInfo:
    case FeedRole::kDepthCameraInfo:
      return ros_type::kCameraInfo;
    case FeedRole::kDetections:
      return ros_type::kDetection2DArray;
    case FeedRole::kTf:
    case FeedRole::kTfStatic:
      return ros_type::kTfMessage;
    case FeedRole::kOther:
      break;
  }
  return {};
}

namespace {

Result<CameraImage> DecodeHeader(FeedRole role, std::string_view topic, bool compressed,
                                 std::span<const uint8_t> data, ImageOptions headers) {
  headers.header_only = true;
  Result<CameraImage> frame =
      compressed ? DecodeCompressedImage(data, headers) : DecodeImage(data, headers);
  if (!frame.ok()) return frame.status().WithContext(std::string(topic));
  if (frame->depth != (role == FeedRole::kDepth)) {
    return Status::InvalidArgument(std::string(topic) + " carries " +
                                   (frame->depth ? "depth" : "colour") + " images");
  }
  return frame;
}

}  // namespace

Result<CameraImage> DecodeFrame(FeedRole role, std::string_view topic, bool compressed,
                                std::span<const uint8_t> data, const ImageOptions& images) {
  return DecodeHeader(role, topic, compressed, data, images);
}

Result<CameraImage> DecodeFrame(FeedRole role, std::string_view topic, bool compressed,
                                std::vector<uint8_t>&& data, const ImageOptions& images) {
  ImageOptions headers = images;
  headers.no_deferred_copy = true;
  Result<CameraImage> frame = DecodeHeader(role, topic, compressed, data, headers);
  // A frame whose pixels wait (raw, compressedDepth) gets the message itself.
  if (frame.ok() && frame->image.data.empty()) frame->deferred = std::move(data);
  return frame;
}

CameraFeed::CameraFeed(TransformBuffer& tf, const FeedOptions& options)
    : tf_(tf), pipeline_(tf, {options.topics.map_frame}, options.keyframes, options.images) {}

Status CameraFeed::Take(FeedRole role, std::string_view topic, std::span<const uint8_t> data) {
  switch (role) {
    case FeedRole::kTf:
    case FeedRole::kTfStatic: {
      auto transforms = DecodeTfMessage(data);
      if (!transforms.ok()) return transforms.status().WithContext(std::string(topic));
      for (const StampedTransform& t : *transforms) {
        if (Status added = tf_.Add(t, role == FeedRole::kTfStatic); added.ok()) {
          ++transforms_;
        } else {
          ++refused_transforms_;
          Note(std::string(topic) + ": " + added.message());
        }
      }
      return Status::Ok();
    }
    case FeedRole::kCameraInfo:
    case FeedRole::kDepthCameraInfo: {
      auto info = DecodeCameraInfo(data);
      if (!info.ok()) return info.status().WithContext(std::string(topic));
      if (role == FeedRole::kCameraInfo) {
        pipeline_.SetCalibration(std::move(*info));
      } else {
        pipeline_.SetDepthCalibration(std::move(*info));
      }
      return Status::Ok();
    }
    case FeedRole::kDetections: {
      auto found = DecodeDetection2DArray(data);
      if (!found.ok()) return found.status().WithContext(std::string(topic));
      ++detections_;
      pipeline_.AddDetections(std::move(*found));
      return Status::Ok();
    }
    case FeedRole::kColour:
    case FeedRole::kDepth:
      return Status::InvalidArgument(std::string(topic) + ": a frame goes through AddFrame");
    case FeedRole::kOther:
      break;
  }
  return Status::Ok();
}

std::optional<Observation> CameraFeed::AddFrame(CameraImage frame) {
  return pipeline_.Add(std::move(frame));
}

void CameraFeed::CountUndecodable(const Status& why) {
  pipeline_.CountUndecodable();
  Note(why.message());
}

void CameraFeed::Note(std::string problem) {
  if (problems_.size() < 16) problems_.push_back(std::move(problem));
}

std::vector<std::string> CameraFeed::problems() const {
  std::vector<std::string> out = problems_;
  if (!pipeline_.last_problem().empty()) out.push_back(pipeline_.last_problem());
  return out;
}

}  // namespace himm::bridge
