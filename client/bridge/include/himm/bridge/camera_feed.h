#pragma once

// One robot camera's standard topics turned into observations, message by message: what
// himm-recorder does with live samples and himmctl import-bag with a bag's records. Each
// message has a role by its topic's name (FeedTopics); transforms go to the transform
// buffer, calibrations and detections to the keyframe pipeline, frames through it.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "himm/bridge/keyframes.h"
#include "himm/bridge/ros_messages.h"
#include "himm/bridge/transform_buffer.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bridge {

// The topics of a RealSense-style driver with depth aligned to colour, by default.
struct FeedTopics {
  // Colour and depth: sensor_msgs/Image, or CompressedImage. A live topic is read as
  // CompressedImage when its name ends in /compressed or /compressedDepth (image_transport's
  // names), as Image otherwise; a bag names each topic's type.
  std::string colour = "/camera/color/image_raw";
  std::string depth = "/camera/aligned_depth_to_color/image_raw";
  std::string camera_info = "/camera/color/camera_info";
  // The depth camera's calibration, read when depth is in a frame of its own (not aligned),
  // to register it to colour; a robot may not publish it.
  std::string depth_camera_info = "/camera/depth/camera_info";
  // A detector's vision_msgs/Detection2DArray on the colour images; none when empty.
  std::string detections;
  std::string tf = "/tf";
  std::string tf_static = "/tf_static";
  std::string map_frame = "map";
};

struct FeedOptions {
  FeedTopics topics;
  KeyframeOptions keyframes;
  ImageOptions images;
};

enum class FeedRole : uint8_t {
  kColour,
  kDepth,
  kCameraInfo,
  kDepthCameraInfo,
  kDetections,
  kTf,
  kTfStatic,
  kOther,
};

// "colour", "depth", "camera_info", ... as the configuration names the roles' topics.
std::string_view ToString(FeedRole role);
// What a topic named `name` is to the feed; kOther when it is none of the configured ones.
FeedRole RoleOf(const FeedTopics& topics, std::string_view name);
// Whether a message of `role` is a camera frame.
inline bool IsFrame(FeedRole role) { return role == FeedRole::kColour || role == FeedRole::kDepth; }
// The ROS 2 type a topic of `role` named `name` carries live (see FeedTopics).
std::string_view LiveTypeOf(FeedRole role, std::string_view name);

// A frame's message as far as pairing needs it: its header and size checked and read, its
// pixels left for when it makes a keyframe. INVALID_ARGUMENT naming the topic for a message
// that does not decode, or that carries depth on the colour topic (or colour on the depth
// one).
Result<CameraImage> DecodeFrame(FeedRole role, std::string_view topic, bool compressed,
                                std::span<const uint8_t> data, const ImageOptions& images);
// The same with the message moved into the frame (for its pixels later), not copied: what
// a live feed does with each sample, a megabyte at VGA.
Result<CameraImage> DecodeFrame(FeedRole role, std::string_view topic, bool compressed,
                                std::vector<uint8_t>&& data, const ImageOptions& images);

// Not thread-safe: one caller feeds it. The transform buffer is the caller's (the recorder
// fills it from its /tf readers; an import reads a bag's transforms first).
class CameraFeed {
 public:
  CameraFeed(TransformBuffer& tf, const FeedOptions& options);

  // A transform, calibration or detection message of `role` (from `topic`). INVALID_ARGUMENT
  // naming the topic when it does not decode; a transform the buffer refuses is counted in
  // refused_transforms() and its reason kept in problems().
  Status Take(FeedRole role, std::string_view topic, std::span<const uint8_t> data);
  // A frame read by DecodeFrame; the observation it completes, if it makes one (its episode
  // id and step are the caller's to set).
  std::optional<Observation> AddFrame(CameraImage frame);
  // A frame that could not be decoded: counted, and its reason kept in problems().
  void CountUndecodable(const Status& why);
  // Another message that could not be used: its reason kept in problems().
  void NoteProblem(const Status& why) { Note(why.message()); }

  const ObservationPipeline& pipeline() const { return pipeline_; }
  uint64_t transforms() const { return transforms_; }
  uint64_t refused_transforms() const { return refused_transforms_; }
  uint64_t detections() const { return detections_; }
  // The first problems met (at most 16), then the pipeline's last drop.
  std::vector<std::string> problems() const;

 private:
  void Note(std::string problem);

  TransformBuffer& tf_;
  ObservationPipeline pipeline_;
  uint64_t transforms_ = 0, refused_transforms_ = 0, detections_ = 0;
  std::vector<std::string> problems_;
};

}  // namespace himm::bridge
