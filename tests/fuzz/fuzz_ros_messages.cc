// libFuzzer target: the decoders of the standard ROS 2 messages himm reads from a robot's
// topics and bags. The first byte picks sensor_msgs/Image, CompressedImage, CameraInfo,
// tf2_msgs/TFMessage, nav_msgs/Odometry or vision_msgs/Detection2DArray; the rest is the
// serialized sample. Images are
// capped at 512 pixels a side here so that each run stays fast; each decoded transform is
// also fed to a TransformBuffer and looked up.

#include <cstdint>
#include <span>

#include "himm/bridge/ros_messages.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::span<const uint8_t> cdr(data + 1, size - 1);
  himm::bridge::ImageOptions options;
  options.max_side = 512;
  switch (data[0] % 6) {
    case 0:
      (void)himm::bridge::DecodeImage(cdr, options);
      break;
    case 1:
      (void)himm::bridge::DecodeCompressedImage(cdr, options);
      break;
    case 2:
      (void)himm::bridge::DecodeCameraInfo(cdr);
      break;
    case 3: {
      auto tf = himm::bridge::DecodeTfMessage(cdr);
      if (!tf.ok()) break;
      himm::bridge::TransformBuffer buffer({.max_frames = 64, .max_samples_per_frame = 64});
      for (const auto& t : *tf) (void)buffer.Add(t, t.stamp_ns == 0);
      for (const auto& t : *tf) (void)buffer.Lookup(t.parent, t.child, t.stamp_ns);
      if (!tf->empty()) (void)buffer.Lookup(tf->front().child, tf->back().child, 0);
      break;
    }
    case 4:
      (void)himm::bridge::DecodeOdometry(cdr);
      break;
    default:
      (void)himm::bridge::DecodeDetection2DArray(cdr);
  }
  return 0;
}
