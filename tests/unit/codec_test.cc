#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "himm/common/digest.h"
#include "himm/common/image_codec.h"
#include "test_util.h"

namespace himm {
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
}  // namespace himm
