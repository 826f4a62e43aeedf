#pragma once

// The standard ROS 2 messages a robot publishes, decoded from their serialized CDR (a DDS
// sample's payload or a bag record, with its 4-byte encapsulation header) into what himm
// stores: camera images as an Observation carries them, the camera's intrinsics, /tf's
// transforms, odometry's pose.
//
// Every sample is checked against its type's layout (himm/wire/cdr_check.h) before anything
// decodes it, so a hostile or broken sample is an INVALID_ARGUMENT naming the field and the
// problem, never a crash or an allocation out of proportion to its size. The types are the
// ROS 2 definitions (idl/ros2), under their DDS names ("sensor_msgs::msg::dds_::Image_").

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "himm/bridge/transform_buffer.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::bridge {

// The ROS 2 names of the standard types himm reads and writes, as bags and schemas name them.
namespace ros_type {
inline constexpr std::string_view kImage = "sensor_msgs/msg/Image";
inline constexpr std::string_view kCompressedImage = "sensor_msgs/msg/CompressedImage";
inline constexpr std::string_view kCameraInfo = "sensor_msgs/msg/CameraInfo";
inline constexpr std::string_view kTfMessage = "tf2_msgs/msg/TFMessage";
inline constexpr std::string_view kOccupancyGrid = "nav_msgs/msg/OccupancyGrid";
inline constexpr std::string_view kPath = "nav_msgs/msg/Path";
inline constexpr std::string_view kMarkerArray = "visualization_msgs/msg/MarkerArray";
inline constexpr std::string_view kDetection2DArray = "vision_msgs/msg/Detection2DArray";
}  // namespace ros_type

// A standard message's std_msgs/Header.
struct RosHeader {
  int64_t stamp_ns = 0;  // builtin_interfaces/Time as UNIX ns
  std::string frame_id;
};

// How raw pixels are stored: colour as JPEG (or PNG), depth as a 16-bit millimetre PNG (or
// raw float32 metres). Images that come compressed keep their bytes where himm reads them.
struct ImageOptions {
  ImageEncoding colour = ImageEncoding::kJpeg;
  ImageEncoding depth = ImageEncoding::kPng16Mm;
  uint32_t max_side = 8192;  // larger images are refused
  // Check the message and read its header and size, but leave the pixels for CompleteImage:
  // what a pipeline that keeps one frame in ten should do first. Default: off.
  bool header_only = false;
  // With header_only: leave CameraImage::deferred empty, for a caller that moves the message
  // there itself and so spares a copy of it (bridge::DecodeFrame). Default: off.
  bool no_deferred_copy = false;
};

// One camera image as an Observation carries it.
struct CameraImage {
  RosHeader header;
  bool depth = false;  // a depth image (metres) rather than a colour one
  uint32_t width = 0;
  uint32_t height = 0;
  Image image{};  // jpeg/png colour; png16_mm or f32_m depth
  // When decoded with header_only: the serialized message, for CompleteImage.
  std::vector<uint8_t> deferred{};
  bool deferred_compressed = false;
};

// sensor_msgs/CameraInfo, as far as himm uses it.
struct CameraCalibration {
  RosHeader header;
  Intrinsics intrinsics;  // from K, at the image's size (binning and ROI applied)
  std::string distortion_model;
  std::vector<double> distortion;  // D
};

// nav_msgs/Odometry's pose: `child` in `header.frame_id` at the stamp.
struct OdometryPose {
  RosHeader header;
  std::string child_frame_id;
  Rigid pose;
};

// sensor_msgs/Image: rgb8, bgr8, rgba8, bgra8, mono8 colour; 16UC1 (millimetres) and
// 32FC1 (metres; NaN and infinities are "no reading") depth; either byte order; rows padded
// to `step`. An encoding outside these, a step shorter than a row or data shorter than the
// rows are INVALID_ARGUMENT naming them.
Result<CameraImage> DecodeImage(std::span<const uint8_t> cdr, const ImageOptions& options = {});

// sensor_msgs/CompressedImage: "jpeg" or "png" colour (image_transport's "rgb8; jpeg
// compressed bgr8" form too), whose bytes are kept as sent after their header is read; and
// image_transport's compressedDepth ("16UC1; compressedDepth png", or "32FC1; ..." with its
// inverse-depth quantisation), whose 12-byte configuration header is read and checked. RVL
// compression is refused with the reason.
Result<CameraImage> DecodeCompressedImage(std::span<const uint8_t> cdr,
                                          const ImageOptions& options = {});

// Decodes the pixels of a frame read with ImageOptions::header_only into `frame.image`
// (options.header_only is ignored); nothing to do for a frame decoded in full.
Status CompleteImage(CameraImage& frame, const ImageOptions& options = {});

// sensor_msgs/CameraInfo. INVALID_ARGUMENT for an uncalibrated camera (K all zero), a K that
// is not a pinhole matrix, or a size of zero.
Result<CameraCalibration> DecodeCameraInfo(std::span<const uint8_t> cdr);

// tf2_msgs/TFMessage: its transforms, each parent (header.frame_id) to child. A transform
// that is not finite is refused with its index and frames (TransformBuffer::Add checks the
// rest).
Result<std::vector<StampedTransform>> DecodeTfMessage(std::span<const uint8_t> cdr);

// nav_msgs/Odometry.
Result<OdometryPose> DecodeOdometry(std::span<const uint8_t> cdr);

// A detector's vision_msgs/Detection2DArray (4.x; 3.x has the same wire layout) as regions of
// the image it was run on (its header's stamp and frame): each detection's most likely
// hypothesis as the label and score, its box (rotated by theta: the box around it) in
// pixels, not yet clipped to an image. Detections without a hypothesis or with an empty
// class are left out; more than `max_regions` refused, as are boxes that are not finite.
struct Detections {
  RosHeader header;
  std::vector<Region> regions;
};
Result<Detections> DecodeDetection2DArray(std::span<const uint8_t> cdr, size_t max_regions = 256);

}  // namespace himm::bridge
