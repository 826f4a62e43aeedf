// The /tf buffer: lookups along chains of frames at any time within their history, against
// transforms composed by hand; and every refusal with its reason.

#include "himm/bridge/transform_buffer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace himm::bridge {
namespace transform_buffer_test {
namespace {

constexpr int64_t kSecond = 1'000'000'000;
constexpr int64_t kT0 = 1'800'000'000 * kSecond;

Rigid Make(double x, double y, double z, double yaw) {
  return {{x, y, z}, Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))};
}

StampedTransform Tf(const std::string& parent, const std::string& child, int64_t stamp,
                    const Rigid& r) {
  return {parent, child, stamp, r};
}

void ExpectNear(const Rigid& a, const Rigid& b, double tol = 1e-9) {
  EXPECT_LT((a.translation - b.translation).norm(), tol)
      << a.translation.transpose() << " vs " << b.translation.transpose();
  EXPECT_LT(a.rotation.angularDistance(b.rotation), tol);
}

// map -> odom (dynamic) -> base_link (dynamic) -> camera_link (static) -> optical (static).
class TransformBufferTest : public ::testing::Test {
 protected:
  void SetUp() override {
    mount_ = Make(0.1, 0, 1.2, 0);
    optical_ = {Eigen::Vector3d::Zero(),
                Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5)};  // REP 103: z forward, x right
    ASSERT_TRUE(buffer_.Add(Tf("base_link", "camera_link", 0, mount_), true).ok());
    ASSERT_TRUE(buffer_.Add(Tf("camera_link", "camera_optical", 0, optical_), true).ok());
    for (int i = 0; i <= 10; ++i) {
      const int64_t t = kT0 + i * kSecond / 10;
      ASSERT_TRUE(buffer_.Add(Tf("map", "odom", t, Make(0.01 * i, 0, 0, 0)), false).ok());
      ASSERT_TRUE(
          buffer_.Add(Tf("odom", "base_link", t, Make(0.2 * i, 0.1 * i, 0, 0.05 * i)), false).ok());
    }
  }
  TransformBuffer buffer_;
  Rigid mount_, optical_;
};

TEST_F(TransformBufferTest, TheCameraInTheMapIsTheChainComposedAtItsStamp) {
  const int64_t t = kT0 + 5 * kSecond / 10;
  auto got = buffer_.Lookup("map", "camera_optical", t);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  ExpectNear(*got, Make(0.05, 0, 0, 0) * Make(1.0, 0.5, 0, 0.25) * mount_ * optical_);
  // The inverse lookup is the inverse transform.
  auto back = buffer_.Lookup("camera_optical", "map", t);
  ASSERT_TRUE(back.ok());
  ExpectNear(*back, got->Inverse());
  // A point one metre in front of the optical frame lies in the camera's forward direction.
  const Eigen::Vector3d ahead = *got * Eigen::Vector3d(0, 0, 1);
  const Eigen::Vector3d centre = *got * Eigen::Vector3d::Zero();
  EXPECT_NEAR((ahead - centre).z(), 0, 1e-9) << "optical z is level";
  EXPECT_NEAR(std::atan2((ahead - centre).y(), (ahead - centre).x()), 0.25, 1e-9);
}

TEST_F(TransformBufferTest, BetweenSamplesTranslationIsLinearAndRotationSlerped) {
  const int64_t t = kT0 + 25 * kSecond / 100;  // between samples 2 and 3
  auto got = buffer_.Lookup("odom", "base_link", t);
  ASSERT_TRUE(got.ok());
  ExpectNear(*got, Make(0.5, 0.25, 0, 0.125));
  // Siblings under a common ancestor: base_link seen from map and odom agree.
  auto from_map = buffer_.Lookup("map", "base_link", t);
  ASSERT_TRUE(from_map.ok());
  ExpectNear(*from_map, Make(0.025, 0, 0, 0) * *got);
}

TEST_F(TransformBufferTest, StampZeroIsTheLatestTimeTheWholeChainHas) {
  ASSERT_TRUE(
      buffer_.Add(Tf("odom", "base_link", kT0 + 2 * kSecond, Make(9, 9, 0, 0)), false).ok());
  auto latest = buffer_.Lookup("map", "base_link", 0);
  ASSERT_TRUE(latest.ok()) << latest.status().ToString();
  // map -> odom ends at kT0 + 1 s: the chain's latest common time; base_link is
  // interpolated there between its samples at 1 s and 2 s.
  const Rigid at_1s = Make(2.0, 1.0, 0, 0.5);
  auto expected = Make(0.1, 0, 0, 0) * at_1s;
  ExpectNear(*latest, expected);
}

TEST_F(TransformBufferTest, ALookupPastTheSamplesSaysHowFarAndWhichTransform) {
  auto future = buffer_.Lookup("map", "camera_optical", kT0 + 2 * kSecond);
  ASSERT_EQ(future.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(future.status().message().find("future"), std::string::npos);
  EXPECT_NE(future.status().message().find("1.000 s older"), std::string::npos)
      << future.status().message();
  auto past = buffer_.Lookup("map", "base_link", kT0 - kSecond);
  ASSERT_EQ(past.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(past.status().message().find("past"), std::string::npos);

  // With a tolerance the nearest sample answers within it, and not beyond.
  TransformBuffer lenient({.max_extrapolation_ns = kSecond / 10});
  ASSERT_TRUE(lenient.Add(Tf("map", "base_link", kT0, Make(1, 2, 3, 0)), false).ok());
  auto near = lenient.Lookup("map", "base_link", kT0 + kSecond / 20);
  ASSERT_TRUE(near.ok());
  ExpectNear(*near, Make(1, 2, 3, 0));
  EXPECT_FALSE(lenient.Lookup("map", "base_link", kT0 + kSecond / 5).ok());
}

TEST_F(TransformBufferTest, UnknownAndUnconnectedFramesAreNamed) {
  auto unknown = buffer_.Lookup("map", "lidar", kT0);
  EXPECT_EQ(unknown.status().code(), Code::kNotFound);
  EXPECT_NE(unknown.status().message().find("lidar"), std::string::npos);
  ASSERT_TRUE(buffer_.Add(Tf("world", "other_robot", 0, Make(1, 0, 0, 0)), true).ok());
  auto apart = buffer_.Lookup("map", "other_robot", kT0);
  EXPECT_EQ(apart.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(apart.status().message().find("not connected"), std::string::npos);
  EXPECT_NE(apart.status().message().find("'world'"), std::string::npos);
}

TEST_F(TransformBufferTest, BadTransformsAreRefusedWithTheirReason) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Rigid bad = Make(nan, 0, 0, 0);
  auto refused = buffer_.Add(Tf("map", "x", kT0, bad), false);
  EXPECT_EQ(refused.code(), Code::kInvalidArgument);
  EXPECT_NE(refused.message().find("not finite"), std::string::npos);
  Rigid zero;
  zero.rotation = Eigen::Quaterniond(0, 0, 0, 0);
  EXPECT_NE(buffer_.Add(Tf("map", "x", kT0, zero), false).message().find("zero"),
            std::string::npos);
  EXPECT_NE(buffer_.Add(Tf("a", "a", kT0, Rigid{}), false).message().find("own parent"),
            std::string::npos);
  // odom is above camera_optical: making it camera_optical's child would close a loop.
  auto loop = buffer_.Add(Tf("camera_optical", "odom", kT0, Rigid{}), false);
  EXPECT_EQ(loop.code(), Code::kInvalidArgument);
  EXPECT_NE(loop.message().find("loop"), std::string::npos) << loop.message();
  EXPECT_EQ(buffer_.Add(Tf("map", "y", 0, Rigid{}), false).code(), Code::kInvalidArgument)
      << "a dynamic transform needs a stamp";
  // None of it changed what was there.
  EXPECT_TRUE(buffer_.Lookup("map", "camera_optical", kT0).ok());
  EXPECT_FALSE(buffer_.Knows("x"));
}

TEST(TransformBufferBoundsTest, HistoryAndFramesAreBounded) {
  TransformBuffer buffer({.history_ns = kSecond, .max_frames = 3});
  for (int i = 0; i <= 30; ++i) {
    ASSERT_TRUE(
        buffer.Add(Tf("map", "base", kT0 + i * kSecond / 10, Make(i, 0, 0, 0)), false).ok());
  }
  EXPECT_TRUE(buffer.Lookup("map", "base", kT0 + 25 * kSecond / 10).ok());
  EXPECT_FALSE(buffer.Lookup("map", "base", kT0 + kSecond).ok()) << "older than the history";
  ASSERT_TRUE(buffer.Add(Tf("map", "base", kT0, Make(0, 0, 0, 0)), false).ok());
  EXPECT_EQ(buffer.dropped_old(), 1u) << "a sample older than the history is dropped";
  // Out of order within the history goes to its place.
  ASSERT_TRUE(
      buffer.Add(Tf("map", "base", kT0 + 255 * kSecond / 100, Make(100, 0, 0, 0)), false).ok());
  auto between = buffer.Lookup("map", "base", kT0 + 255 * kSecond / 100);
  ASSERT_TRUE(between.ok());
  EXPECT_NEAR(between->translation.x(), 100, 1e-9);
  ASSERT_TRUE(buffer.Add(Tf("map", "cam", 0, Rigid{}), true).ok());
  EXPECT_EQ(buffer.Add(Tf("map", "fourth", 0, Rigid{}), true).code(), Code::kResourceExhausted);
}

TEST(TransformBufferBoundsTest, AFrameGivenAnotherParentStartsAnewHistory) {
  TransformBuffer buffer;
  ASSERT_TRUE(buffer.Add(Tf("odom", "base", kT0, Make(1, 0, 0, 0)), false).ok());
  ASSERT_TRUE(buffer.Add(Tf("map", "base", kT0 + kSecond, Make(5, 0, 0, 0)), false).ok());
  EXPECT_FALSE(buffer.Lookup("odom", "base", kT0).ok()) << "base is no longer under odom";
  auto now = buffer.Lookup("map", "base", kT0 + kSecond);
  ASSERT_TRUE(now.ok());
  EXPECT_NEAR(now->translation.x(), 5, 1e-12);
}

}  // namespace
}  // namespace transform_buffer_test
}  // namespace himm::bridge
