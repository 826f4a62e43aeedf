// The standard ROS 2 messages as a camera driver, tf2 and a localisation stack serialize
// them (the generated types of idl/ros2, Fast CDR), decoded into what himm stores; and
// every malformed one refused with its reason.

#include "himm/bridge/ros_messages.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cdr_samples.h"
#include "himm/common/image_codec.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "ros2/tf2_msgsPubSubTypes.h"
#include "ros2/vision_msgsPubSubTypes.h"

namespace himm::bridge {
namespace ros_messages_test {
namespace {

template <class Type, class Msg>
std::vector<uint8_t> Serialize(Msg msg) {
  Type type;
  return himm::testing::EncodeSample(type, msg);
}

std_msgs::msg::Header Header(int32_t sec, uint32_t nanosec, const std::string& frame) {
  std_msgs::msg::Header h;
  h.stamp().sec(sec);
  h.stamp().nanosec(nanosec);
  h.frame_id(frame);
  return h;
}

// A w x h image of `encoding` whose pixel (x, y) has channel c = (x + 3y + 50c) mod 256,
// rows padded to `step`.
sensor_msgs::msg::Image Pixels(const std::string& encoding, int channels, uint32_t w, uint32_t h,
                               uint32_t step) {
  sensor_msgs::msg::Image m;
  m.header(Header(1800000000, 250000000, "camera_color_optical_frame"));
  m.width(w);
  m.height(h);
  m.encoding(encoding);
  m.step(step);
  m.data().assign(size_t{step} * h, 0xEE);  // padding bytes that must not be read as pixels
  for (uint32_t y = 0; y < h; ++y) {
    for (uint32_t x = 0; x < w; ++x) {
      for (int c = 0; c < channels; ++c) {
        m.data()[y * step + x * channels + c] = static_cast<uint8_t>((x + 3 * y + 50 * c) % 256);
      }
    }
  }
  return m;
}

TEST(RosMessagesTest, ColourImagesOfEveryEncodingArriveAsTheirPixelsInBgr) {
  ImageOptions lossless;
  lossless.colour = ImageEncoding::kPng;
  for (const auto& [encoding, channels, rgb] :
       {std::tuple{"rgb8", 3, true}, {"bgr8", 3, false}, {"rgba8", 4, true}, {"bgra8", 4, false}}) {
    auto got = DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(
                               Pixels(encoding, channels, 7, 5, 7 * channels + 3)),
                           lossless);
    ASSERT_TRUE(got.ok()) << encoding << ": " << got.status().ToString();
    EXPECT_FALSE(got->depth);
    EXPECT_EQ(got->width, 7u);
    EXPECT_EQ(got->header.stamp_ns, 1800000000250000000);
    EXPECT_EQ(got->header.frame_id, "camera_color_optical_frame");
    auto bgr = DecodeRgb(got->image);
    ASSERT_TRUE(bgr.ok());
    const cv::Vec3b px = bgr->at<cv::Vec3b>(4, 6);  // x 6, y 4: channels 18, 68, 118
    const cv::Vec3b expected = rgb ? cv::Vec3b(118, 68, 18) : cv::Vec3b(18, 68, 118);
    EXPECT_EQ(px, expected) << encoding;
  }
  auto mono = DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(Pixels("mono8", 1, 4, 4, 4)),
                          lossless);
  ASSERT_TRUE(mono.ok()) << mono.status().ToString();
  // The default stores colour as JPEG.
  auto jpeg =
      DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(Pixels("rgb8", 3, 64, 48, 192)));
  ASSERT_TRUE(jpeg.ok());
  EXPECT_EQ(jpeg->image.encoding, ImageEncoding::kJpeg);
}

sensor_msgs::msg::Image DepthMm(const std::vector<uint16_t>& mm, uint32_t w, bool big_endian,
                                uint32_t pad) {
  sensor_msgs::msg::Image m;
  m.header(Header(1800000000, 0, "camera_depth_optical_frame"));
  m.width(w);
  m.height(static_cast<uint32_t>(mm.size() / w));
  m.encoding("16UC1");
  m.is_bigendian(big_endian ? 1 : 0);
  m.step(w * 2 + pad);
  m.data().assign(size_t{m.step()} * m.height(), 0xAB);
  for (size_t i = 0; i < mm.size(); ++i) {
    uint8_t* p = m.data().data() + (i / w) * m.step() + (i % w) * 2;
    p[big_endian ? 0 : 1] = static_cast<uint8_t>(mm[i] >> 8);
    p[big_endian ? 1 : 0] = static_cast<uint8_t>(mm[i] & 0xFF);
  }
  return m;
}

TEST(RosMessagesTest, DepthInMillimetresEitherByteOrderKeepsEveryReading) {
  const std::vector<uint16_t> mm = {0, 1, 999, 1000, 1234, 4500, 65535, 2};
  for (bool big : {false, true}) {
    auto got = DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(DepthMm(mm, 4, big, 6)));
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    EXPECT_TRUE(got->depth);
    EXPECT_EQ(got->image.encoding, ImageEncoding::kPng16Mm);
    auto metres = DecodeDepth(got->image, 4, 2);
    ASSERT_TRUE(metres.ok()) << metres.status().ToString();
    for (size_t i = 0; i < mm.size(); ++i) {
      EXPECT_FLOAT_EQ(metres->at<float>(static_cast<int>(i / 4), static_cast<int>(i % 4)),
                      mm[i] / 1000.0f)
          << "pixel " << i << (big ? " big endian" : " little endian");
    }
  }
}

TEST(RosMessagesTest, FloatDepthTurnsNanAndNegativeIntoNoReading) {
  sensor_msgs::msg::Image m;
  m.header(Header(1800000000, 0, "depth"));
  m.width(3);
  m.height(1);
  m.encoding("32FC1");
  m.step(12);
  const float values[3] = {1.5f, std::numeric_limits<float>::quiet_NaN(), -2.0f};
  m.data().resize(12);
  std::memcpy(m.data().data(), values, 12);
  ImageOptions raw;
  raw.depth = ImageEncoding::kFloat32M;
  auto got = DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(m), raw);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  auto metres = DecodeDepth(got->image, 3, 1);
  ASSERT_TRUE(metres.ok()) << metres.status().ToString();
  EXPECT_FLOAT_EQ(metres->at<float>(0, 0), 1.5f);
  EXPECT_EQ(metres->at<float>(0, 1), 0.0f);
  EXPECT_EQ(metres->at<float>(0, 2), 0.0f);
}

TEST(RosMessagesTest, ImagesThatLieAboutThemselvesAreRefusedWithTheReason) {
  auto refused = [](sensor_msgs::msg::Image m) {
    return DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(std::move(m))).status();
  };
  auto m = Pixels("rgb8", 3, 8, 4, 24);
  m.encoding("yuv422");
  EXPECT_NE(refused(m).message().find("yuv422"), std::string::npos);
  m = Pixels("rgb8", 3, 8, 4, 24);
  m.step(20);
  EXPECT_NE(refused(m).message().find("shorter than a row"), std::string::npos);
  m = Pixels("rgb8", 3, 8, 4, 24);
  m.data().resize(24 * 3 + 10);
  EXPECT_NE(refused(m).message().find("need"), std::string::npos);
  m = Pixels("rgb8", 3, 8, 4, 24);
  m.is_bigendian(7);
  EXPECT_NE(refused(m).message().find("is_bigendian"), std::string::npos);
  m = Pixels("rgb8", 3, 8, 4, 24);
  m.width(0);
  EXPECT_EQ(refused(m).code(), Code::kInvalidArgument);
  m = Pixels("mono8", 1, 1, 1, 1);
  m.width(100000);
  m.step(100000);
  EXPECT_NE(refused(m).message().find("pixels a side"), std::string::npos);
  m = Pixels("rgb8", 3, 2, 2, 6);
  m.header().stamp().nanosec(2000000000u);
  EXPECT_NE(refused(m).message().find("nanosec"), std::string::npos);
}

TEST(RosMessagesTest, HostileBytesAreRefusedBeforeAnythingDecodesThem) {
  auto good = Serialize<sensor_msgs::msg::ImagePubSubType>(Pixels("rgb8", 3, 8, 4, 24));
  // Cut short anywhere, or with the data's length lying, never decodes.
  for (size_t n : {size_t{0}, size_t{3}, size_t{10}, good.size() / 2, good.size() - 5}) {
    std::vector<uint8_t> cut(good.begin(), good.begin() + static_cast<long>(n));
    EXPECT_EQ(DecodeImage(cut).status().code(), Code::kInvalidArgument) << n << " bytes";
  }
  std::vector<uint8_t> lying = good;
  // The data sequence's length is the 4 bytes before its 96 bytes at the end.
  const uint32_t huge = 0x7FFFFFF0;
  std::memcpy(lying.data() + lying.size() - 96 - 4, &huge, 4);
  EXPECT_EQ(DecodeImage(lying).status().code(), Code::kInvalidArgument);
  EXPECT_FALSE(DecodeTfMessage(good).ok()) << "an image is no TF message";
}

sensor_msgs::msg::CompressedImage Compressed(const std::string& format, std::vector<uint8_t> data) {
  sensor_msgs::msg::CompressedImage m;
  m.header(Header(1800000001, 5, "camera_color_optical_frame"));
  m.format(format);
  m.data(std::move(data));
  return m;
}

std::vector<uint8_t> Encode(const std::string& ext, const cv::Mat& image) {
  std::vector<uint8_t> out;
  EXPECT_TRUE(cv::imencode(ext, image, out));
  return out;
}

TEST(RosMessagesTest, CompressedColourKeepsItsBytesAndMustBeWhatItSays) {
  const cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(10, 120, 230));
  const std::vector<uint8_t> jpeg = Encode(".jpg", bgr);
  for (const std::string format : {"jpeg", "rgb8; jpeg compressed bgr8"}) {
    auto got = DecodeCompressedImage(
        Serialize<sensor_msgs::msg::CompressedImagePubSubType>(Compressed(format, jpeg)));
    ASSERT_TRUE(got.ok()) << format << ": " << got.status().ToString();
    EXPECT_EQ(got->image.encoding, ImageEncoding::kJpeg);
    EXPECT_EQ(got->image.data, jpeg) << "stored as sent";
    EXPECT_EQ(got->width, 64u);
    EXPECT_EQ(got->height, 48u);
  }
  auto png = DecodeCompressedImage(Serialize<sensor_msgs::msg::CompressedImagePubSubType>(
      Compressed("png", Encode(".png", bgr))));
  ASSERT_TRUE(png.ok());
  EXPECT_EQ(png->image.encoding, ImageEncoding::kPng);
  auto lie = DecodeCompressedImage(
      Serialize<sensor_msgs::msg::CompressedImagePubSubType>(Compressed("png", jpeg)));
  EXPECT_NE(lie.status().message().find("not a PNG"), std::string::npos);
  auto unknown = DecodeCompressedImage(
      Serialize<sensor_msgs::msg::CompressedImagePubSubType>(Compressed("theora", jpeg)));
  EXPECT_EQ(unknown.status().code(), Code::kInvalidArgument);
}

std::vector<uint8_t> WithDepthConfig(int32_t format, float a, float b,
                                     const std::vector<uint8_t>& png) {
  std::vector<uint8_t> out(12 + png.size());
  std::memcpy(out.data(), &format, 4);
  std::memcpy(out.data() + 4, &a, 4);
  std::memcpy(out.data() + 8, &b, 4);
  if (!png.empty()) std::memcpy(out.data() + 12, png.data(), png.size());
  return out;
}

TEST(RosMessagesTest, CompressedDepthOfBothKindsComesBackInMetres) {
  // 16UC1: millimetres in a 16-bit PNG after the 12-byte configuration.
  cv::Mat mm(2, 3, CV_16UC1);
  const uint16_t values[6] = {0, 500, 1000, 2500, 4000, 12345};
  std::memcpy(mm.data, values, sizeof values);
  auto raw = DecodeCompressedImage(Serialize<sensor_msgs::msg::CompressedImagePubSubType>(
      Compressed("16UC1; compressedDepth png", WithDepthConfig(0, 0, 0, Encode(".png", mm)))));
  ASSERT_TRUE(raw.ok()) << raw.status().ToString();
  EXPECT_TRUE(raw->depth);
  auto metres = DecodeDepth(raw->image, 3, 2);
  ASSERT_TRUE(metres.ok());
  for (int i = 0; i < 6; ++i) EXPECT_FLOAT_EQ(metres->at<float>(i / 3, i % 3), values[i] / 1000.0f);

  // 32FC1: inverse depth quantised as image_transport does it (depth_quantization 100,
  // depth_max 10): v = A / d + B, A = z0 (z0 + 1), B = 1 - A / max.
  const float z0 = 100, max_depth = 10, a = z0 * (z0 + 1), b = 1 - a / max_depth;
  const float depths[4] = {0.5f, 1.0f, 3.0f, 20.0f};  // the last is past max: no reading
  cv::Mat inv(1, 4, CV_16UC1);
  for (int i = 0; i < 4; ++i) {
    inv.at<uint16_t>(0, i) = depths[i] < max_depth ? static_cast<uint16_t>(a / depths[i] + b) : 0;
  }
  ImageOptions exact;
  exact.depth = ImageEncoding::kFloat32M;
  auto quantised = DecodeCompressedImage(
      Serialize<sensor_msgs::msg::CompressedImagePubSubType>(
          Compressed("32FC1; compressedDepth png", WithDepthConfig(0, a, b, Encode(".png", inv)))),
      exact);
  ASSERT_TRUE(quantised.ok()) << quantised.status().ToString();
  auto back = DecodeDepth(quantised->image, 4, 1);
  ASSERT_TRUE(back.ok());
  for (int i = 0; i < 3; ++i) {
    // One step of the quantisation at d is about d^2 / A.
    EXPECT_NEAR(back->at<float>(0, i), depths[i], depths[i] * depths[i] / a * 1.01f) << i;
  }
  EXPECT_EQ(back->at<float>(0, 3), 0.0f);

  auto rvl = DecodeCompressedImage(Serialize<sensor_msgs::msg::CompressedImagePubSubType>(
      Compressed("16UC1; compressedDepth rvl", WithDepthConfig(0, 0, 0, {1, 2, 3, 4}))));
  EXPECT_NE(rvl.status().message().find("RVL"), std::string::npos);
  auto short_data = DecodeCompressedImage(Serialize<sensor_msgs::msg::CompressedImagePubSubType>(
      Compressed("16UC1; compressedDepth png", {1, 2, 3})));
  EXPECT_NE(short_data.status().message().find("12-byte"), std::string::npos);
}

TEST(RosMessagesTest, AHeaderOnlyReadLeavesThePixelsForLaterAndTheyComeOutTheSame) {
  ImageOptions headers;
  headers.header_only = true;
  const auto depth =
      Serialize<sensor_msgs::msg::ImagePubSubType>(DepthMm({1, 2, 3, 4, 5, 6}, 3, true, 2));
  auto later = DecodeImage(depth, headers);
  ASSERT_TRUE(later.ok()) << later.status().ToString();
  EXPECT_TRUE(later->image.empty());
  EXPECT_EQ(later->width, 3u);
  EXPECT_TRUE(later->depth);
  ASSERT_TRUE(CompleteImage(*later).ok());
  EXPECT_EQ(later->image, DecodeImage(depth)->image);
  EXPECT_TRUE(later->deferred.empty());
  // The checks do not wait: a short step is refused by the header-only read.
  auto bad = Pixels("rgb8", 3, 8, 4, 24);
  bad.step(20);
  EXPECT_EQ(DecodeImage(Serialize<sensor_msgs::msg::ImagePubSubType>(bad), headers).status().code(),
            Code::kInvalidArgument);
  // compressedDepth: its PNG's header is read now, the inflate later.
  cv::Mat mm(2, 3, CV_16UC1, cv::Scalar(1234));
  const auto compressed = Serialize<sensor_msgs::msg::CompressedImagePubSubType>(
      Compressed("16UC1; compressedDepth png", WithDepthConfig(0, 0, 0, Encode(".png", mm))));
  auto deferred = DecodeCompressedImage(compressed, headers);
  ASSERT_TRUE(deferred.ok()) << deferred.status().ToString();
  EXPECT_EQ(deferred->width, 3u);
  ASSERT_TRUE(CompleteImage(*deferred).ok());
  EXPECT_EQ(deferred->image, DecodeCompressedImage(compressed)->image);
}

sensor_msgs::msg::CameraInfo Info() {
  sensor_msgs::msg::CameraInfo m;
  m.header(Header(1800000000, 0, "camera_color_optical_frame"));
  m.width(640);
  m.height(480);
  m.distortion_model("plumb_bob");
  m.d({0.1, -0.2, 0, 0, 0.05});
  m.k({615.0, 0, 320.5, 0, 616.0, 240.5, 0, 0, 1});
  return m;
}

TEST(RosMessagesTest, CameraInfoGivesThePinholeIntrinsicsOfTheImage) {
  auto got = DecodeCameraInfo(Serialize<sensor_msgs::msg::CameraInfoPubSubType>(Info()));
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->intrinsics, (Intrinsics{640, 480, 615.0, 616.0, 320.5, 240.5}));
  EXPECT_EQ(got->distortion_model, "plumb_bob");
  EXPECT_EQ(got->distortion.size(), 5u);
  // Binned by 2 and cut to a region of interest: the image is the ROI, halved.
  auto binned = Info();
  binned.binning_x(2);
  binned.binning_y(2);
  binned.roi().x_offset(100);
  binned.roi().y_offset(40);
  binned.roi().width(400);
  binned.roi().height(300);
  auto roi = DecodeCameraInfo(Serialize<sensor_msgs::msg::CameraInfoPubSubType>(binned));
  ASSERT_TRUE(roi.ok());
  EXPECT_EQ(roi->intrinsics, (Intrinsics{200, 150, 307.5, 308.0, 110.25, 100.25}));
  auto uncalibrated = Info();
  uncalibrated.k({0, 0, 0, 0, 0, 0, 0, 0, 0});
  EXPECT_NE(DecodeCameraInfo(Serialize<sensor_msgs::msg::CameraInfoPubSubType>(uncalibrated))
                .status()
                .message()
                .find("uncalibrated"),
            std::string::npos);
  auto skewed = Info();
  skewed.k({615.0, 3, 320.5, 0, 616.0, 240.5, 0, 0, 1});
  EXPECT_EQ(
      DecodeCameraInfo(Serialize<sensor_msgs::msg::CameraInfoPubSubType>(skewed)).status().code(),
      Code::kInvalidArgument);
}

geometry_msgs::msg::TransformStamped Stamped(const std::string& parent, const std::string& child,
                                             double x, double yaw) {
  geometry_msgs::msg::TransformStamped t;
  t.header(Header(1800000000, 100, parent));
  t.child_frame_id(child);
  t.transform().translation().x(x);
  t.transform().rotation().z(std::sin(yaw / 2));
  t.transform().rotation().w(std::cos(yaw / 2));
  return t;
}

TEST(RosMessagesTest, TfMessagesFeedTheBufferAndNanTransformsNameTheirIndex) {
  tf2_msgs::msg::TFMessage m;
  m.transforms().push_back(Stamped("map", "odom", 1.0, 0));
  m.transforms().push_back(Stamped("odom", "base_link", 2.0, M_PI / 2));
  auto got = DecodeTfMessage(Serialize<tf2_msgs::msg::TFMessagePubSubType>(m));
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  ASSERT_EQ(got->size(), 2u);
  TransformBuffer buffer;
  for (const auto& t : *got) ASSERT_TRUE(buffer.Add(t, false).ok());
  auto base = buffer.Lookup("map", "base_link", 1800000000000000100);
  ASSERT_TRUE(base.ok()) << base.status().ToString();
  EXPECT_NEAR(base->translation.x(), 3.0, 1e-12);
  EXPECT_NEAR((base->rotation * Eigen::Vector3d::UnitX()).y(), 1.0, 1e-12);

  m.transforms().push_back(Stamped("base_link", "camera", std::nan(""), 0));
  auto bad = DecodeTfMessage(Serialize<tf2_msgs::msg::TFMessagePubSubType>(m));
  EXPECT_NE(bad.status().message().find("transforms[2] (base_link -> camera)"), std::string::npos)
      << bad.status().ToString();
}

TEST(RosMessagesTest, OdometryGivesTheChildsPoseInItsFrame) {
  nav_msgs::msg::Odometry m;
  m.header(Header(1800000002, 0, "odom"));
  m.child_frame_id("base_link");
  m.pose().pose().position().x(4.0);
  m.pose().pose().position().y(-1.0);
  m.pose().pose().orientation().w(1.0);
  auto got = DecodeOdometry(Serialize<nav_msgs::msg::OdometryPubSubType>(m));
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->header.frame_id, "odom");
  EXPECT_EQ(got->child_frame_id, "base_link");
  EXPECT_EQ(got->pose.translation, Eigen::Vector3d(4.0, -1.0, 0));
}

vision_msgs::msg::Detection2D Detection(
    const std::vector<std::pair<std::string, double>>& hypotheses, double cx, double cy, double w,
    double h, double theta = 0) {
  vision_msgs::msg::Detection2D d;
  for (const auto& [label, score] : hypotheses) {
    vision_msgs::msg::ObjectHypothesisWithPose o;
    o.hypothesis().class_id(label);
    o.hypothesis().score(score);
    d.results().push_back(o);
  }
  d.bbox().center().position().x(cx);
  d.bbox().center().position().y(cy);
  d.bbox().center().theta(theta);
  d.bbox().size_x(w);
  d.bbox().size_y(h);
  return d;
}

TEST(RosMessagesTest, DetectionsBecomeRegionsOfTheirMostLikelyClass) {
  vision_msgs::msg::Detection2DArray m;
  m.header(Header(1800000003, 0, "camera_color_optical_frame"));
  m.detections().push_back(Detection({{"chair", 0.4}, {"sofa", 0.9}}, 100, 50, 40, 20));
  m.detections().push_back(Detection({}, 10, 10, 5, 5));  // no hypothesis: left out
  m.detections().push_back(Detection({{"lamp", 0.7}}, 200, 100, 20, 10, M_PI / 2));
  auto got = DecodeDetection2DArray(Serialize<vision_msgs::msg::Detection2DArrayPubSubType>(m));
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->header.frame_id, "camera_color_optical_frame");
  EXPECT_EQ(got->header.stamp_ns, 1800000003'000'000'000);
  ASSERT_EQ(got->regions.size(), 2u);
  EXPECT_EQ(got->regions[0].label, "sofa");
  EXPECT_FLOAT_EQ(got->regions[0].score, 0.9f);
  EXPECT_EQ(got->regions[0].box, (Box2D{80, 40, 40, 20}));
  // Turned a quarter: the box around it stands upright.
  EXPECT_EQ(got->regions[1].label, "lamp");
  EXPECT_NEAR(got->regions[1].box.width, 10, 1e-4);
  EXPECT_NEAR(got->regions[1].box.height, 20, 1e-4);
  EXPECT_NEAR(got->regions[1].box.x, 195, 1e-4);

  m.detections()[0].bbox().size_x(std::numeric_limits<double>::quiet_NaN());
  auto nan = DecodeDetection2DArray(Serialize<vision_msgs::msg::Detection2DArrayPubSubType>(m));
  EXPECT_EQ(nan.status().code(), Code::kInvalidArgument);
  EXPECT_NE(nan.status().message().find("detections[0] (sofa)"), std::string::npos);
  m.detections().resize(3);
  auto many = DecodeDetection2DArray(Serialize<vision_msgs::msg::Detection2DArrayPubSubType>(m), 2);
  EXPECT_NE(many.status().message().find("over the 2 regions"), std::string::npos);
}

}  // namespace
}  // namespace ros_messages_test
}  // namespace himm::bridge
