#include <gtest/gtest.h>

#include <limits>
#include <opencv2/imgcodecs.hpp>

#include "himm/common/digest.h"
#include "himm/common/image_codec.h"
#include "test_util.h"

namespace himm {
namespace codec_test {
namespace {

TEST(ImageCodecTest, DepthRoundTripsThroughMillimetrePng) {
  cv::Mat metres(4, 5, CV_32FC1);
  for (int i = 0; i < 20; ++i) metres.at<float>(i / 5, i % 5) = 0.25f * static_cast<float>(i);
  metres.at<float>(0, 0) = std::nanf("");
  auto png = EncodeDepth(metres, ImageEncoding::kPng16Mm);
  ASSERT_TRUE(png.ok());
  auto back = DecodeDepth(*png, 5, 4);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->at<float>(0, 0), 0.0f);  // NaN is stored as "no reading"
  for (int i = 1; i < 20; ++i) {
    EXPECT_NEAR(back->at<float>(i / 5, i % 5), 0.25f * static_cast<float>(i), 0.0006f);
  }
}

TEST(ImageCodecTest, DepthRoundTripsExactlyAsFloat32) {
  cv::Mat metres(3, 3, CV_32FC1, cv::Scalar(1.2345678f));
  auto raw = EncodeDepth(metres, ImageEncoding::kFloat32M);
  ASSERT_TRUE(raw.ok());
  EXPECT_EQ(raw->data.size(), 36u);
  auto back = DecodeDepth(*raw, 3, 3);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->at<float>(2, 2), 1.2345678f);
  EXPECT_FALSE(DecodeDepth(*raw, 4, 3).ok());
}

TEST(ImageCodecTest, SniffsAndDecodesColour) {
  cv::Mat bgr(8, 8, CV_8UC3, cv::Scalar(10, 20, 30));
  auto jpg = EncodeRgb(bgr, ImageEncoding::kJpeg);
  auto png = EncodeRgb(bgr, ImageEncoding::kPng);
  EXPECT_EQ(SniffRgbEncoding(jpg->data), ImageEncoding::kJpeg);
  EXPECT_EQ(SniffRgbEncoding(png->data), ImageEncoding::kPng);
  auto decoded = DecodeRgb(*png);
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(decoded->at<cv::Vec3b>(3, 3), cv::Vec3b(10, 20, 30));
  Image mislabelled = *png;
  mislabelled.encoding = ImageEncoding::kJpeg;
  EXPECT_FALSE(DecodeRgb(mislabelled).ok());
}

// A 640 x 480 camera-like JPEG: gradients and sensor noise.
Image CameraJpeg() {
  cv::Mat bgr(480, 640, CV_8UC3);
  cv::RNG rng(3);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uint8_t>(x / 3), static_cast<uint8_t>(y / 2),
                                          static_cast<uint8_t>(rng.uniform(0, 60) + 100));
    }
  }
  return *EncodeRgb(bgr, ImageEncoding::kJpeg);
}

TEST(ImageCodecTest, AJpegDecodesAtTheSmallestScaleThatKeepsTheSizeAsked) {
  const Image jpeg = CameraJpeg();
  auto size = [&](cv::Size at_least) {
    auto m = DecodeRgbAtLeast(jpeg, at_least);
    EXPECT_TRUE(m.ok()) << m.status().ToString();
    return m.ok() ? m->size() : cv::Size();
  };
  EXPECT_EQ(size({128, 96}), cv::Size(160, 120));
  EXPECT_EQ(size({161, 96}), cv::Size(320, 240));
  EXPECT_EQ(size({0, 0}), cv::Size(80, 60));
  EXPECT_EQ(size({640, 1}), cv::Size(640, 480));
  EXPECT_EQ(size({641, 1}), cv::Size(640, 480));
  EXPECT_EQ(DecodeRgb(jpeg)->size(), cv::Size(640, 480));
  // A PNG has no cheaper scale: it decodes in full.
  auto png = EncodeRgb(*DecodeRgb(jpeg), ImageEncoding::kPng);
  EXPECT_EQ(DecodeRgbAtLeast(*png, {0, 0})->size(), cv::Size(640, 480));
  // 33 x 17 at 1/8 is 5 x 3 (ceil), as libjpeg scales.
  auto odd = EncodeRgb(cv::Mat(17, 33, CV_8UC3, cv::Scalar(9, 99, 199)), ImageEncoding::kJpeg);
  EXPECT_EQ(DecodeRgbAtLeast(*odd, {0, 0})->size(), cv::Size(5, 3));
}

TEST(ImageCodecTest, AScaledDecodeRefusesWhatAFullDecodeRefuses) {
  const Image jpeg = CameraJpeg();
  // Cut inside the headers.
  for (size_t n : {size_t{2}, size_t{20}, size_t{150}}) {
    Image cut = jpeg;
    cut.data.resize(n);
    EXPECT_FALSE(DecodeRgb(cut).ok()) << n;
    EXPECT_FALSE(DecodeRgbAtLeast(cut, {0, 0}).ok()) << n;
  }
  Image mislabelled = jpeg;
  mislabelled.encoding = ImageEncoding::kPng;
  EXPECT_FALSE(DecodeRgbAtLeast(mislabelled, {0, 0}).ok());
  Image huge = jpeg;
  EXPECT_NE(DecodeRgbAtLeast(huge, {0, 0}, 320).status().message().find("at most 320 a side"),
            std::string::npos);
}

// libjpeg decodes a JPEG cut anywhere in its scan data, grey where the bytes are missing;
// himm refuses it, at any scale, and still takes what encoders append after the end.
TEST(ImageCodecTest, AJpegMustBeWhole) {
  const Image jpeg = CameraJpeg();
  ASSERT_TRUE(DecodeRgbAtLeast(jpeg, {0, 0}).ok());
  for (size_t n : {jpeg.data.size() / 2, jpeg.data.size() - 2, jpeg.data.size() - 1}) {
    Image cut = jpeg;
    cut.data.resize(n);
    const auto full = DecodeRgb(cut);
    ASSERT_FALSE(full.ok()) << n;
    EXPECT_NE(full.status().message().find("not a whole JPEG"), std::string::npos)
        << full.status().message();
    EXPECT_FALSE(DecodeRgbAtLeast(cut, {0, 0}).ok()) << n;
  }
  Image padded = jpeg;
  padded.data.insert(padded.data.end(), {0, 0, 0, 0});
  EXPECT_TRUE(DecodeRgb(padded).ok());
}

TEST(ImageCodecTest, Float32DepthMustBePlausibleMetres) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                    -5.0f, 1e38f, kMaxDepthMetres * 1.01f}) {
    cv::Mat metres(3, 4, CV_32FC1, cv::Scalar(1.5f));
    metres.at<float>(2, 1) = bad;
    Image raw{ImageEncoding::kFloat32M, std::vector<uint8_t>(metres.datastart, metres.dataend)};
    const auto back = DecodeDepth(raw, 4, 3);
    ASSERT_FALSE(back.ok()) << bad;
    EXPECT_NE(back.status().message().find("pixel (1, 2)"), std::string::npos)
        << back.status().message();
    // The encoder writes what is no plausible reading as 0, which decodes.
    auto encoded = EncodeDepth(metres, ImageEncoding::kFloat32M);
    ASSERT_TRUE(encoded.ok());
    auto clean = DecodeDepth(*encoded, 4, 3);
    ASSERT_TRUE(clean.ok()) << clean.status().ToString();
    EXPECT_EQ(clean->at<float>(2, 1), 0.0f);
    EXPECT_EQ(clean->at<float>(0, 0), 1.5f);
  }
}

TEST(DigestTest, TellsContentApart) {
  auto a = testing::SampleObservation("ep", 1);
  auto b = a;
  EXPECT_EQ(ContentDigest(a), ContentDigest(b));
  b.decision_log += ".";
  EXPECT_NE(ContentDigest(a), ContentDigest(b));
  b = a;
  b.rgb.data[100] ^= 1;
  EXPECT_NE(ContentDigest(a), ContentDigest(b));
  b = a;
  b.regions[0].box_3d.reset();
  EXPECT_NE(ContentDigest(a), ContentDigest(b));
}

TEST(TypesTest, ParsesWireNamesAndNamesTheAlternatives) {
  EXPECT_EQ(*ParseTaskKind("goat"), TaskKind::kGoat);
  EXPECT_EQ(*ParseSplit("test"), Split::kTest);
  EXPECT_EQ(*ParseCognitiveState("target_approaching"), CognitiveState::kTargetApproaching);
  auto bad = ParseSplit("validation");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("train, test, live"), std::string::npos);
}

TEST(DataUrlTest, Base64MatchesTheRfcVectorsAndImagesBecomeDataUrls) {
  auto b64 = [](std::string_view s) {
    return Base64Encode(reinterpret_cast<const uint8_t*>(s.data()), s.size());
  };
  EXPECT_EQ(b64(""), "");
  EXPECT_EQ(b64("f"), "Zg==");
  EXPECT_EQ(b64("fo"), "Zm8=");
  EXPECT_EQ(b64("foo"), "Zm9v");
  EXPECT_EQ(b64("foob"), "Zm9vYg==");
  EXPECT_EQ(b64("fooba"), "Zm9vYmE=");
  EXPECT_EQ(b64("foobar"), "Zm9vYmFy");
  Image png{ImageEncoding::kPng, {0x89, 'P', 'N', 'G'}};
  EXPECT_EQ(*ImageDataUrl(png), "data:image/png;base64,iVBORw==");
  Image depth{ImageEncoding::kPng16Mm, {1, 2}};
  EXPECT_EQ(ImageDataUrl(depth).status().code(), Code::kInvalidArgument);
}

}  // namespace
}  // namespace codec_test
}  // namespace himm
