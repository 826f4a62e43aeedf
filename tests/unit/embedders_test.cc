#include "himm/server/embedders.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "himm/common/image_codec.h"
#include "synthetic_room.h"

namespace himm::server {
namespace embedders_test {
namespace {

const Intrinsics kCamera = testing::PinholeIntrinsics(160, 120, 90);

std::vector<float> View(const Eigen::Vector3d& at, double yaw, double noise = 0) {
  cv::Mat bgr = testing::RenderRoom(testing::LevelCamera(at, yaw), kCamera).bgr;
  if (noise > 0) {
    cv::Mat n(bgr.size(), CV_16SC3), noisy;
    cv::RNG rng(static_cast<uint64_t>(1000 * (at.x() + at.y() + yaw)) + 7);
    rng.fill(n, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(noise));
    bgr.convertTo(noisy, CV_16SC3);
    noisy += n;
    noisy.convertTo(bgr, CV_8UC3);
  }
  // Through JPEG, as a robot would send it.
  auto jpeg = EncodeRgb(bgr, ImageEncoding::kJpeg);
  auto decoded = DecodeRgb(*jpeg);
  auto e = EmbedImage(*decoded);
  EXPECT_TRUE(e.ok());
  return e->values;
}

TEST(ImageEmbedderTest, IsAUnitVectorOfTheDeclaredSizeAndDeterministic) {
  const auto a = View({3, 2, 1.2}, 0);
  ASSERT_EQ(a.size(), kBuiltinImageDimension);
  double n = 0;
  for (float x : a) n += static_cast<double>(x) * x;
  EXPECT_NEAR(n, 1.0, 1e-5);
  EXPECT_EQ(a, View({3, 2, 1.2}, 0));
  EXPECT_FALSE(EmbedImage(cv::Mat()).ok());
  EXPECT_FALSE(EmbedImage(cv::Mat(10, 10, CV_32FC3)).ok());
}

TEST(ImageEmbedderTest, AJpegDecodedAtItsInputSizeEmbedsAsTheFullImage) {
  // What himmd does with a 640 x 480 JPEG (decoded at 1/4, DecodeRgbAtLeast) against the full
  // decode: the embedding resizes both to 128 x 96.
  const Intrinsics vga = testing::PinholeIntrinsics(640, 480, 90);
  for (double yaw : {0.0, 1.0, 2.5}) {
    auto jpeg = EncodeRgb(testing::RenderRoom(testing::LevelCamera({3, 2, 1.2}, yaw), vga).bgr,
                          ImageEncoding::kJpeg);
    auto scaled = DecodeRgbAtLeast(*jpeg, {kBuiltinImageInputWidth, kBuiltinImageInputHeight});
    ASSERT_EQ(scaled->size(), cv::Size(160, 120));
    const auto a = EmbedImage(*DecodeRgb(*jpeg))->values, b = EmbedImage(*scaled)->values;
    double dot = 0;
    for (size_t i = 0; i < a.size(); ++i) dot += static_cast<double>(a[i]) * b[i];
    EXPECT_GT(dot, 0.995) << yaw;
  }
}

TEST(ImageEmbedderTest, TwoViewsOfOnePlaceScoreHigherThanViewsOfOtherPlaces) {
  // Eight places: the room's centre looking in eight directions. A second view of each place,
  // from 0.25 m away, 6 degrees turned and with sensor noise, must be most similar to its own.
  const int places = 8;
  std::vector<std::vector<float>> first, second;
  for (int i = 0; i < places; ++i) {
    const double yaw = 2 * M_PI * i / places;
    first.push_back(View({3, 2, 1.2}, yaw));
    const Eigen::Vector3d moved(3 + 0.25 * std::cos(yaw + 1), 2 + 0.25 * std::sin(yaw + 1), 1.2);
    second.push_back(View(moved, yaw + 6 * M_PI / 180, 5));
  }
  int right = 0;
  double same = 0, different = 0;
  for (int i = 0; i < places; ++i) {
    int best = -1;
    float best_sim = -2;
    for (int j = 0; j < places; ++j) {
      const float s = Cosine(second[static_cast<size_t>(i)], first[static_cast<size_t>(j)]);
      if (s > best_sim) {
        best_sim = s;
        best = j;
      }
      (i == j ? same : different) += s;
    }
    right += best == i;
  }
  same /= places;
  different /= places * (places - 1);
  EXPECT_EQ(right, places) << "nearest place found for " << right << " of " << places;
  EXPECT_GT(same, different + 0.1) << "same place " << same << ", other places " << different;
}

TEST(RegionBoxTest, BackProjectsTheMaskedDepthToTheObjectsBox) {
  // Looking west at the sofa (x 0..0.9, y 0.8..2.6, z 0..0.8) from 2 m in front of it.
  const Pose pose = testing::LevelCamera({2.4, 1.7, 1.2}, M_PI);
  const auto view = testing::RenderRoom(pose, kCamera);
  const cv::Mat& mask = view.masks[1];
  const cv::Rect r = cv::boundingRect(mask);
  ASSERT_GT(r.area(), 100);
  const Box2D box{static_cast<float>(r.x), static_cast<float>(r.y), static_cast<float>(r.width),
                  static_cast<float>(r.height)};
  auto b = RegionBox3D(view.depth, kCamera, pose, box, mask);
  ASSERT_TRUE(b.has_value());
  // The visible faces (front at x = 0.9, top at z = 0.8) bound the box; the hidden back does
  // not, so only its front and extent along the sofa are checked.
  EXPECT_NEAR(b->max.x(), 0.9, 0.1);
  EXPECT_NEAR(b->max.z(), 0.8, 0.1);
  EXPECT_NEAR(b->min.y(), 0.8, 0.25);
  EXPECT_NEAR(b->max.y(), 2.6, 0.25);
  EXPECT_GT(b->min.z(), -0.05);
  // The 2D box alone takes in the wall behind as well: the box grows past the sofa's back.
  auto loose = RegionBox3D(view.depth, kCamera, pose, box, cv::Mat());
  ASSERT_TRUE(loose.has_value());
  EXPECT_LT(loose->min.x(), b->min.x() + 1e-9);
  EXPECT_FALSE(RegionBox3D(cv::Mat(), kCamera, pose, box, mask).has_value());
}

TEST(RegionBoxTest, ALargeBoxReadOnAGridIsTheBoxOfAllItsPixels) {
  // The sofa from 2 m at 640 x 480: about 60,000 pixels, read on a grid of about 20,000.
  const Intrinsics vga = testing::PinholeIntrinsics(640, 480, 90);
  const Pose pose = testing::LevelCamera({2.4, 1.7, 1.2}, M_PI);
  const auto view = testing::RenderRoom(pose, vga);
  const cv::Rect r = cv::boundingRect(view.masks[1]);
  ASSERT_GT(r.area(), 3 * static_cast<int>(kRegionBoxMaxSamples) / 2);
  const Box2D box{static_cast<float>(r.x), static_cast<float>(r.y), static_cast<float>(r.width),
                  static_cast<float>(r.height)};
  for (const cv::Mat& mask : {view.masks[1], cv::Mat()}) {
    auto grid = RegionBox3D(view.depth, vga, pose, box, mask);
    auto all = RegionBox3D(view.depth, vga, pose, box, mask, SIZE_MAX);
    ASSERT_TRUE(grid && all);
    EXPECT_LT((grid->min - all->min).cwiseAbs().maxCoeff(), 0.01);
    EXPECT_LT((grid->max - all->max).cwiseAbs().maxCoeff(), 0.01);
  }
}

TEST(TextEmbedderTest, SharedWordsAndMorphologyScoreHigher) {
  const auto q = EmbedText("Is the fridge in the kitchen?").values;
  ASSERT_EQ(q.size(), kBuiltinTextDimension);
  const float related = Cosine(q, EmbedText("where is the kitchen fridge").values);
  const float plural = Cosine(q, EmbedText("two fridges, one kitchen").values);
  const float unrelated = Cosine(q, EmbedText("what colour is the sofa in the bedroom").values);
  EXPECT_GT(related, unrelated);
  EXPECT_GT(plural, unrelated);
  EXPECT_NEAR(Cosine(q, EmbedText("IS THE FRIDGE IN THE KITCHEN").values), 1.0f, 1e-5);
  const auto empty = EmbedText("").values;
  EXPECT_EQ(Cosine(q, empty), 0.0f);
}

TEST(TextEmbedderTest, EverydaySynonymsOfObjectNamesMatchTheirCanonicalWord) {
  auto sim = [](std::string_view a, std::string_view b) {
    return Cosine(EmbedText(a).values, EmbedText(b).values);
  };
  const float min_similarity = 0.5f;  // SemanticOptions::min_region_similarity
  EXPECT_GT(sim("fridge", "refrigerator"), 0.9f);
  EXPECT_GT(sim("couch", "sofa"), 0.9f);
  EXPECT_GT(sim("tv", "television"), 0.9f);
  EXPECT_GT(sim("fridges", "refrigerator"), 0.9f) << "plural synonyms too";
  // Still distinct from other objects, and the spelling keeps a trace.
  EXPECT_LT(sim("fridge", "sofa"), min_similarity);
  EXPECT_LT(sim("couch", "television"), min_similarity);
  EXPECT_LT(sim("fridge", "refrigerator"), sim("refrigerator", "refrigerator"));
}

}  // namespace
}  // namespace embedders_test
}  // namespace himm::server
