#include "himm/bridge/ros_messages.h"

#include <fastdds/rtps/common/SerializedPayload.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <opencv2/core.hpp>

#include "himm/bridge/ros_cdr.h"
#include "himm/common/image_codec.h"
#include "himm/wire/cdr_check.h"
#include "himm/wire/ros_views.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "ros2/tf2_msgsPubSubTypes.h"
#include "ros2/vision_msgsPubSubTypes.h"

namespace himm::bridge {

namespace {

// A sample of the generated type `Msg`, checked against its layout and then decoded.
template <class Msg, class PubSubType>
Result<Msg> Deserialize(std::span<const uint8_t> cdr) {
  PubSubType type;
  const std::string name = type.getName();
  const wire::CdrStruct* layout = wire::FindCdrStruct(name);
  if (layout == nullptr) return Status::Internal("no CDR layout for " + name);
  HIMM_RETURN_IF_ERROR(wire::CheckCdr(*layout, cdr).WithContext(name));
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(cdr.size()));
  std::memcpy(payload.data, cdr.data(), cdr.size());
  payload.length = static_cast<uint32_t>(cdr.size());
  Msg msg;
  try {
    if (!type.deserialize(&payload, &msg)) {
      return Status::InvalidArgument(name + ": Fast CDR could not decode the sample");
    }
  } catch (const std::exception& e) {
    return Status::InvalidArgument(name + ": Fast CDR could not decode the sample: " + e.what());
  }
  return msg;
}

Result<RosHeader> HeaderOf(int32_t sec, uint32_t nanosec, std::string frame_id) {
  if (nanosec >= 1'000'000'000u) {
    return Status::InvalidArgument("header.stamp.nanosec is " + std::to_string(nanosec) +
                                   ", past a second");
  }
  return RosHeader{int64_t{sec} * 1'000'000'000 + nanosec, std::move(frame_id)};
}

Result<RosHeader> HeaderOf(const std_msgs::msg::Header& h) {
  return HeaderOf(h.stamp().sec(), h.stamp().nanosec(), h.frame_id());
}

// Reads the fields of a CDR sample CheckCdr has passed, in order, in place: what a
// megabyte-sized message needs so that its bytes are not copied to learn its header.
class CdrCursor {
 public:
  explicit CdrCursor(std::span<const uint8_t> cdr)
      : body_(cdr.size() >= 4 ? cdr.subspan(4) : std::span<const uint8_t>()),
        little_(cdr.size() >= 2 && cdr[1] == 1) {}

  bool U8(uint8_t* v) {
    if (at_ >= body_.size()) return false;
    *v = body_[at_++];
    return true;
  }
  bool U32(uint32_t* v) {
    at_ = (at_ + 3) & ~size_t{3};
    if (at_ + 4 > body_.size()) return false;
    const uint8_t* p = body_.data() + at_;
    *v = little_
             ? uint32_t{p[0]} | uint32_t{p[1]} << 8 | uint32_t{p[2]} << 16 | uint32_t{p[3]} << 24
             : uint32_t{p[3]} | uint32_t{p[2]} << 8 | uint32_t{p[1]} << 16 | uint32_t{p[0]} << 24;
    at_ += 4;
    return true;
  }
  bool I32(int32_t* v) {
    uint32_t u = 0;
    if (!U32(&u)) return false;
    *v = static_cast<int32_t>(u);
    return true;
  }
  // A string: its length (with the terminating NUL), then its bytes.
  bool String(std::string* s) {
    uint32_t n = 0;
    if (!U32(&n) || n == 0 || n > body_.size() - at_) return false;
    s->assign(reinterpret_cast<const char*>(body_.data() + at_), n - 1);
    at_ += n;
    return true;
  }
  // A sequence<uint8>, in place.
  bool Bytes(std::span<const uint8_t>* out) {
    uint32_t n = 0;
    if (!U32(&n) || n > body_.size() - at_) return false;
    *out = body_.subspan(at_, n);
    at_ += n;
    return true;
  }

 private:
  std::span<const uint8_t> body_;
  bool little_;
  size_t at_ = 0;
};

// sensor_msgs/Image with its pixels left in the sample.
struct ImageView {
  RosHeader header;
  uint32_t height = 0, width = 0;
  std::string encoding;
  uint8_t is_bigendian = 0;
  uint32_t step = 0;
  std::span<const uint8_t> data;
};

Result<ImageView> ReadImage(std::span<const uint8_t> cdr) {
  static const std::string kName = sensor_msgs::msg::ImagePubSubType().getName();
  static const wire::CdrStruct* layout = wire::FindCdrStruct(kName);
  if (layout == nullptr) return Status::Internal("no CDR layout for " + kName);
  HIMM_RETURN_IF_ERROR(wire::CheckCdr(*layout, cdr).WithContext(kName));
  CdrCursor c(cdr);
  ImageView v;
  int32_t sec = 0;
  uint32_t nanosec = 0;
  std::string frame;
  if (!c.I32(&sec) || !c.U32(&nanosec) || !c.String(&frame) || !c.U32(&v.height) ||
      !c.U32(&v.width) || !c.String(&v.encoding) || !c.U8(&v.is_bigendian) || !c.U32(&v.step) ||
      !c.Bytes(&v.data)) {
    return Status::Internal(kName + ": a checked sample could not be read");
  }
  HIMM_ASSIGN_OR_RETURN(v.header, HeaderOf(sec, nanosec, std::move(frame)));
  return v;
}

Rigid RigidOf(const geometry_msgs::msg::Vector3& t, const geometry_msgs::msg::Quaternion& q) {
  return {{t.x(), t.y(), t.z()}, Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z())};
}

// What one pixel of a sensor_msgs/Image encoding is.
struct PixelLayout {
  int bytes;     // per pixel
  int channels;  // 1, 3 or 4
  bool depth;    // 16UC1 millimetres or 32FC1 metres
  bool swap_rb;  // rgb order
  int cv_type;   // of one pixel as read
};

Result<PixelLayout> LayoutOf(const std::string& encoding) {
  if (encoding == "bgr8") return PixelLayout{3, 3, false, false, CV_8UC3};
  if (encoding == "rgb8") return PixelLayout{3, 3, false, true, CV_8UC3};
  if (encoding == "bgra8") return PixelLayout{4, 4, false, false, CV_8UC4};
  if (encoding == "rgba8") return PixelLayout{4, 4, false, true, CV_8UC4};
  if (encoding == "mono8") return PixelLayout{1, 1, false, false, CV_8UC1};
  if (encoding == "16UC1") return PixelLayout{2, 1, true, false, CV_16UC1};
  if (encoding == "32FC1") return PixelLayout{4, 1, true, false, CV_32FC1};
  return Status::InvalidArgument("image encoding '" + encoding +
                                 "' is not one himm reads (rgb8, bgr8, rgba8, bgra8, mono8, "
                                 "16UC1 millimetres, 32FC1 metres)");
}

Status CheckSize(uint32_t width, uint32_t height, uint32_t max_side) {
  if (width == 0 || height == 0) return Status::InvalidArgument("the image is empty (0 pixels)");
  if (width > max_side || height > max_side) {
    return Status::InvalidArgument("the image is " + std::to_string(width) + "x" +
                                   std::to_string(height) + ", over " + std::to_string(max_side) +
                                   " pixels a side");
  }
  return Status::Ok();
}

// Depth in metres with every reading that is none (NaN, infinite, not positive) 0. (Plain
// loops: a camera's depth is a few hundred thousand pixels, and the recorder's threads are
// its own.)
cv::Mat Metres(const cv::Mat& depth, bool millimetres) {
  cv::Mat m;
  depth.convertTo(m, CV_32FC1, millimetres ? 0.001 : 1.0);
  for (int y = 0; y < m.rows; ++y) {
    auto* row = m.ptr<float>(y);
    for (int x = 0; x < m.cols; ++x) {
      if (!std::isfinite(row[x]) || row[x] < 0) row[x] = 0;
    }
  }
  return m;
}

Result<CameraImage> Encoded(RosHeader header, const cv::Mat& pixels, bool depth,
                            const ImageOptions& options) {
  CameraImage out{std::move(header),
                  depth,
                  static_cast<uint32_t>(pixels.cols),
                  static_cast<uint32_t>(pixels.rows),
                  {}};
  if (depth) {
    HIMM_ASSIGN_OR_RETURN(out.image, EncodeDepth(pixels, options.depth));
  } else {
    HIMM_ASSIGN_OR_RETURN(out.image, EncodeRgb(pixels, options.colour));
  }
  return out;
}

// The 12 bytes image_transport's compressedDepth puts before the PNG: the format (an
// int32, 0 for inverse depth) and two float quantisation parameters, in the publisher's
// byte order (little endian on every platform ROS 2 supports).
struct DepthConfig {
  int32_t format;
  float quant_a;
  float quant_b;
};
constexpr size_t kDepthConfigBytes = 12;

Result<CameraImage> CompressedDepth(RosHeader header, const std::string& format,
                                    const std::vector<uint8_t>& data, const ImageOptions& options) {
  const std::string encoding = format.substr(0, format.find(';'));
  const std::string rest = format.substr(std::min(format.size(), encoding.size()));
  if (rest.find("compressedDepth rvl") != std::string::npos) {
    return Status::InvalidArgument(
        "compressedDepth RVL is not read by himm; publish the "
        "depth with compressedDepth png (format: '" +
        format + "')");
  }
  if (data.size() <= kDepthConfigBytes) {
    return Status::InvalidArgument("compressedDepth data is " + std::to_string(data.size()) +
                                   " bytes, no more than its 12-byte configuration header");
  }
  DepthConfig config{};
  std::memcpy(&config.format, data.data(), 4);
  std::memcpy(&config.quant_a, data.data() + 4, 4);
  std::memcpy(&config.quant_b, data.data() + 8, 4);
  Image png{ImageEncoding::kPng16Mm,
            std::vector<uint8_t>(data.begin() + kDepthConfigBytes, data.end())};
  HIMM_ASSIGN_OR_RETURN(cv::Size size, ImageHeaderSize(png.data));
  HIMM_RETURN_IF_ERROR(CheckSize(static_cast<uint32_t>(size.width),
                                 static_cast<uint32_t>(size.height), options.max_side));
  if (encoding == "16UC1") {
    // Millimetres as they are: the PNG is stored as sent; validation decodes it at ingest.
    if (options.depth == ImageEncoding::kPng16Mm) {
      return CameraImage{std::move(header), true, static_cast<uint32_t>(size.width),
                         static_cast<uint32_t>(size.height), std::move(png)};
    }
    HIMM_ASSIGN_OR_RETURN(cv::Mat metres, DecodeDepth(png, 0, 0, options.max_side));
    return Encoded(std::move(header), metres, true, options);
  }
  if (encoding != "32FC1") {
    return Status::InvalidArgument("compressedDepth of '" + encoding +
                                   "' (only 16UC1 and 32FC1 depth are compressed so)");
  }
  if (config.format != 0 || !std::isfinite(config.quant_a) || !std::isfinite(config.quant_b) ||
      !(config.quant_a > 0)) {
    return Status::InvalidArgument(
        "compressedDepth 32FC1 configuration is not an inverse-depth "
        "quantisation (format " +
        std::to_string(config.format) + ", A " + std::to_string(config.quant_a) + ", B " +
        std::to_string(config.quant_b) + ")");
  }
  // DecodeDepth reads the 16-bit values v as v / 1000 metres; the quantised inverse depth
  // is A / (v - B) metres, 0 for v = 0 (no reading).
  HIMM_ASSIGN_OR_RETURN(cv::Mat read, DecodeDepth(png, 0, 0, options.max_side));
  for (int y = 0; y < read.rows; ++y) {
    auto* row = read.ptr<float>(y);
    for (int x = 0; x < read.cols; ++x) {
      const float v = std::round(row[x] * 1000.0f);
      const float depth = v == 0 ? 0.0f : config.quant_a / (v - config.quant_b);
      row[x] = std::isfinite(depth) && depth > 0 ? depth : 0.0f;
    }
  }
  return Encoded(std::move(header), read, true, options);
}

bool IsJpeg(const std::vector<uint8_t>& d) { return d.size() >= 3 && d[0] == 0xFF && d[1] == 0xD8; }
bool IsPng(const std::vector<uint8_t>& d) {
  static constexpr uint8_t kMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  return d.size() >= 8 && std::equal(kMagic, kMagic + 8, d.begin());
}

}  // namespace

Result<CameraImage> DecodeImage(std::span<const uint8_t> cdr, const ImageOptions& options) {
  HIMM_ASSIGN_OR_RETURN(ImageView msg, ReadImage(cdr));
  RosHeader header = std::move(msg.header);
  HIMM_ASSIGN_OR_RETURN(PixelLayout px, LayoutOf(msg.encoding));
  const uint32_t w = msg.width, h = msg.height;
  HIMM_RETURN_IF_ERROR(CheckSize(w, h, options.max_side));
  if (msg.is_bigendian > 1) {
    return Status::InvalidArgument("is_bigendian is " + std::to_string(msg.is_bigendian) +
                                   ", neither 0 nor 1");
  }
  const uint64_t row = uint64_t{w} * static_cast<uint64_t>(px.bytes);
  if (msg.step < row) {
    return Status::InvalidArgument("step " + std::to_string(msg.step) + " is shorter than a row (" +
                                   std::to_string(w) + " x " + std::to_string(px.bytes) +
                                   " bytes, " + msg.encoding + ")");
  }
  const uint64_t needed = uint64_t{msg.step} * (h - 1) + row;
  if (msg.data.size() < needed) {
    return Status::InvalidArgument("data is " + std::to_string(msg.data.size()) + " bytes; " +
                                   std::to_string(h) + " rows of step " + std::to_string(msg.step) +
                                   " need " + std::to_string(needed));
  }
  if (options.header_only) {
    return CameraImage{std::move(header),
                       px.depth,
                       w,
                       h,
                       {},
                       options.no_deferred_copy ? std::vector<uint8_t>()
                                                : std::vector<uint8_t>(cdr.begin(), cdr.end()),
                       false};
  }
  cv::Mat pixels(static_cast<int>(h), static_cast<int>(w), px.cv_type);
  for (uint32_t y = 0; y < h; ++y) {
    std::memcpy(pixels.ptr(static_cast<int>(y)), msg.data.data() + uint64_t{msg.step} * y, row);
  }
  const bool swap_bytes = px.bytes > 1 && px.channels == 1 &&
                          (msg.is_bigendian == 1) != (std::endian::native == std::endian::big);
  if (swap_bytes) {
    for (int y = 0; y < pixels.rows; ++y) {
      uint8_t* p = pixels.ptr(y);
      for (int x = 0; x < pixels.cols; ++x, p += px.bytes) std::reverse(p, p + px.bytes);
    }
  }
  if (px.depth) return Encoded(std::move(header), Metres(pixels, px.bytes == 2), true, options);
  cv::Mat bgr;
  if (px.channels == 4) {
    cv::Mat three(pixels.size(), CV_8UC3);
    const int from_to[] = {0, 0, 1, 1, 2, 2};
    cv::mixChannels(&pixels, 1, &three, 1, from_to, 3);
    bgr = three;
  } else {
    bgr = pixels;
  }
  if (px.swap_rb) {
    cv::Mat swapped(bgr.size(), CV_8UC3);
    const int from_to[] = {0, 2, 1, 1, 2, 0};
    cv::mixChannels(&bgr, 1, &swapped, 1, from_to, 3);
    bgr = swapped;
  }
  return Encoded(std::move(header), bgr, false, options);
}

Result<CameraImage> DecodeCompressedImage(std::span<const uint8_t> cdr,
                                          const ImageOptions& options) {
  HIMM_ASSIGN_OR_RETURN(
      auto msg,
      (Deserialize<sensor_msgs::msg::CompressedImage, sensor_msgs::msg::CompressedImagePubSubType>(
          cdr)));
  HIMM_ASSIGN_OR_RETURN(RosHeader header, HeaderOf(msg.header()));
  const std::string& format = msg.format();
  if (format.find("compressedDepth") != std::string::npos) {
    if (options.header_only) {
      ImageOptions full = options;
      full.header_only = false;
      // The configuration and the PNG's header are checked now; the inflate waits.
      if (msg.data().size() <= kDepthConfigBytes)
        return CompressedDepth(std::move(header), format, msg.data(), full);
      std::vector<uint8_t> png(msg.data().begin() + kDepthConfigBytes, msg.data().end());
      HIMM_ASSIGN_OR_RETURN(cv::Size size, ImageHeaderSize(png));
      HIMM_RETURN_IF_ERROR(CheckSize(static_cast<uint32_t>(size.width),
                                     static_cast<uint32_t>(size.height), options.max_side));
      return CameraImage{std::move(header),
                         true,
                         static_cast<uint32_t>(size.width),
                         static_cast<uint32_t>(size.height),
                         {},
                         options.no_deferred_copy ? std::vector<uint8_t>()
                                                  : std::vector<uint8_t>(cdr.begin(), cdr.end()),
                         true};
    }
    return CompressedDepth(std::move(header), format, msg.data(), options);
  }
  const bool jpeg =
      format.find("jpeg") != std::string::npos || format.find("jpg") != std::string::npos;
  const bool png = format.find("png") != std::string::npos;
  if (jpeg == png) {
    return Status::InvalidArgument("compressed image format '" + format +
                                   "' names neither jpeg nor png");
  }
  if (jpeg ? !IsJpeg(msg.data()) : !IsPng(msg.data())) {
    return Status::InvalidArgument("compressed image says '" + format + "' but its bytes are not " +
                                   (jpeg ? "a JPEG" : "a PNG"));
  }
  HIMM_ASSIGN_OR_RETURN(cv::Size size, ImageHeaderSize(msg.data()));
  HIMM_RETURN_IF_ERROR(CheckSize(static_cast<uint32_t>(size.width),
                                 static_cast<uint32_t>(size.height), options.max_side));
  return CameraImage{
      std::move(header), false, static_cast<uint32_t>(size.width),
      static_cast<uint32_t>(size.height),
      Image{jpeg ? ImageEncoding::kJpeg : ImageEncoding::kPng, std::move(msg.data())}};
}

Status CompleteImage(CameraImage& frame, const ImageOptions& options) {
  if (frame.deferred.empty()) return Status::Ok();
  ImageOptions full = options;
  full.header_only = false;
  HIMM_ASSIGN_OR_RETURN(CameraImage whole, frame.deferred_compressed
                                               ? DecodeCompressedImage(frame.deferred, full)
                                               : DecodeImage(frame.deferred, full));
  frame.image = std::move(whole.image);
  frame.deferred.clear();
  return Status::Ok();
}

Result<CameraCalibration> DecodeCameraInfo(std::span<const uint8_t> cdr) {
  HIMM_ASSIGN_OR_RETURN(
      auto msg,
      (Deserialize<sensor_msgs::msg::CameraInfo, sensor_msgs::msg::CameraInfoPubSubType>(cdr)));
  HIMM_ASSIGN_OR_RETURN(RosHeader header, HeaderOf(msg.header()));
  const auto& k = msg.k();
  if (!std::all_of(k.begin(), k.end(), [](double v) { return std::isfinite(v); })) {
    return Status::InvalidArgument("camera_info K is not finite");
  }
  if (k[0] == 0)
    return Status::InvalidArgument("camera_info K is zero: the camera is uncalibrated");
  if (!(k[0] > 0) || !(k[4] > 0) || k[1] != 0 || k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1) {
    return Status::InvalidArgument(
        "camera_info K is not a pinhole matrix [fx 0 cx; 0 fy cy; 0 0 1]");
  }
  if (msg.width() == 0 || msg.height() == 0) {
    return Status::InvalidArgument("camera_info size is " + std::to_string(msg.width()) + "x" +
                                   std::to_string(msg.height()));
  }
  // ROI and binning as image_geometry applies them: the image is the ROI, binned.
  const auto& roi = msg.roi();
  const bool has_roi = roi.width() != 0 && roi.height() != 0 &&
                       (roi.width() != msg.width() || roi.height() != msg.height());
  const double bx = msg.binning_x() > 1 ? msg.binning_x() : 1;
  const double by = msg.binning_y() > 1 ? msg.binning_y() : 1;
  Intrinsics in;
  in.width = static_cast<uint32_t>((has_roi ? roi.width() : msg.width()) / bx);
  in.height = static_cast<uint32_t>((has_roi ? roi.height() : msg.height()) / by);
  in.fx = k[0] / bx;
  in.fy = k[4] / by;
  in.cx = (k[2] - (has_roi ? roi.x_offset() : 0)) / bx;
  in.cy = (k[5] - (has_roi ? roi.y_offset() : 0)) / by;
  if (in.width == 0 || in.height == 0) {
    return Status::InvalidArgument("camera_info binning leaves no pixels");
  }
  return CameraCalibration{std::move(header), in, msg.distortion_model(), msg.d()};
}

Result<std::vector<StampedTransform>> DecodeTfMessage(std::span<const uint8_t> cdr) {
  HIMM_ASSIGN_OR_RETURN(
      auto msg, (Deserialize<tf2_msgs::msg::TFMessage, tf2_msgs::msg::TFMessagePubSubType>(cdr)));
  std::vector<StampedTransform> out;
  out.reserve(msg.transforms().size());
  for (size_t i = 0; i < msg.transforms().size(); ++i) {
    const auto& t = msg.transforms()[i];
    const std::string what = "transforms[" + std::to_string(i) + "] (" + t.header().frame_id() +
                             " -> " + t.child_frame_id() + ")";
    Result<RosHeader> header = HeaderOf(t.header());
    if (!header.ok()) return header.status().WithContext(what);
    Rigid r = RigidOf(t.transform().translation(), t.transform().rotation());
    if (!r.translation.allFinite() || !r.rotation.coeffs().allFinite()) {
      return Status::InvalidArgument(what + ": the transform is not finite");
    }
    out.push_back({header->frame_id, t.child_frame_id(), header->stamp_ns, r});
  }
  return out;
}

std::vector<uint8_t> SerializeRos(eprosima::fastdds::dds::TopicDataType& type, void* msg) {
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(msg)());
  if (!type.serialize(msg, &payload)) return {};
  return {payload.data, payload.data + payload.length};
}

std_msgs::msg::Header RosHeaderAt(int64_t stamp_ns, const std::string& frame) {
  return wire::RosHeaderAt(stamp_ns, frame);
}

std::vector<uint8_t> EncodeTfMessage(const std::vector<StampedTransform>& transforms) {
  tf2_msgs::msg::TFMessage msg;
  for (const StampedTransform& t : transforms) {
    geometry_msgs::msg::TransformStamped s;
    s.header(RosHeaderAt(t.stamp_ns, t.parent));
    s.child_frame_id(t.child);
    s.transform().translation().x(t.transform.translation.x());
    s.transform().translation().y(t.transform.translation.y());
    s.transform().translation().z(t.transform.translation.z());
    s.transform().rotation().w(t.transform.rotation.w());
    s.transform().rotation().x(t.transform.rotation.x());
    s.transform().rotation().y(t.transform.rotation.y());
    s.transform().rotation().z(t.transform.rotation.z());
    msg.transforms().push_back(std::move(s));
  }
  return SerializeRos<tf2_msgs::msg::TFMessagePubSubType>(msg);
}

Result<OdometryPose> DecodeOdometry(std::span<const uint8_t> cdr) {
  HIMM_ASSIGN_OR_RETURN(
      auto msg, (Deserialize<nav_msgs::msg::Odometry, nav_msgs::msg::OdometryPubSubType>(cdr)));
  HIMM_ASSIGN_OR_RETURN(RosHeader header, HeaderOf(msg.header()));
  const auto& p = msg.pose().pose();
  geometry_msgs::msg::Vector3 position;
  position.x(p.position().x());
  position.y(p.position().y());
  position.z(p.position().z());
  Rigid pose = RigidOf(position, p.orientation());
  if (!pose.translation.allFinite() || !pose.rotation.coeffs().allFinite()) {
    return Status::InvalidArgument("odometry pose is not finite");
  }
  return OdometryPose{std::move(header), msg.child_frame_id(), pose};
}

Result<Detections> DecodeDetection2DArray(std::span<const uint8_t> cdr, size_t max_regions) {
  using Array = vision_msgs::msg::Detection2DArray;
  HIMM_ASSIGN_OR_RETURN(auto msg,
                        (Deserialize<Array, vision_msgs::msg::Detection2DArrayPubSubType>(cdr)));
  Detections out;
  HIMM_ASSIGN_OR_RETURN(out.header, HeaderOf(msg.header()));
  if (msg.detections().size() > max_regions) {
    return Status::InvalidArgument(std::to_string(msg.detections().size()) +
                                   " detections, over the " + std::to_string(max_regions) +
                                   " regions an observation holds");
  }
  for (size_t i = 0; i < msg.detections().size(); ++i) {
    const auto& d = msg.detections()[i];
    const auto best =
        std::max_element(d.results().begin(), d.results().end(), [](const auto& a, const auto& b) {
          return a.hypothesis().score() < b.hypothesis().score();
        });
    if (best == d.results().end() || best->hypothesis().class_id().empty()) continue;
    const auto& box = d.bbox();
    const double cx = box.center().position().x(), cy = box.center().position().y();
    const double theta = box.center().theta();
    const double score = best->hypothesis().score();
    if (!std::isfinite(cx) || !std::isfinite(cy) || !std::isfinite(theta) ||
        !std::isfinite(box.size_x()) || !std::isfinite(box.size_y()) || !std::isfinite(score) ||
        box.size_x() < 0 || box.size_y() < 0) {
      return Status::InvalidArgument("detections[" + std::to_string(i) + "] (" +
                                     best->hypothesis().class_id() +
                                     ") has a box or score that is not finite and positive");
    }
    // The axis-aligned box around the rotated one.
    const double c = std::abs(std::cos(theta)), s = std::abs(std::sin(theta));
    const double w = c * box.size_x() + s * box.size_y(), h = s * box.size_x() + c * box.size_y();
    Region r;
    r.label = best->hypothesis().class_id();
    r.score = static_cast<float>(score);
    r.box = {static_cast<float>(cx - w / 2), static_cast<float>(cy - h / 2), static_cast<float>(w),
             static_cast<float>(h)};
    out.regions.push_back(std::move(r));
  }
  return out;
}

}  // namespace himm::bridge
