// From camera frames to observations: approximate-time pairing, keyframes by motion and
// time, the camera's pose from /tf, and every dropped frame counted by its reason.

#include "himm/bridge/keyframes.h"

#include <gtest/gtest.h>

#include <cmath>

namespace himm::bridge {
namespace keyframes_test {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kT0 = 1'800'000'000'000'000'000;

CameraImage Frame(bool depth, int64_t stamp_ns, const std::string& frame = "camera_optical",
                  uint32_t w = 64, uint32_t h = 48) {
  CameraImage f;
  f.header = {stamp_ns, frame};
  f.depth = depth;
  f.width = w;
  f.height = h;
  f.image.encoding = depth ? ImageEncoding::kPng16Mm : ImageEncoding::kJpeg;
  f.image.data = {static_cast<uint8_t>(stamp_ns / kMs % 251)};
  return f;
}

TEST(FramePairerTest, ColourAndDepthPairWithinTheSkewWhicheverComesFirst) {
  FramePairer pairer;
  EXPECT_FALSE(pairer.Add(Frame(false, kT0)));
  auto first = pairer.Add(Frame(true, kT0 + 5 * kMs));
  ASSERT_TRUE(first);
  EXPECT_EQ(first->colour.header.stamp_ns, kT0);
  EXPECT_EQ(first->depth.header.stamp_ns, kT0 + 5 * kMs);
  // Depth first this time; the nearer of two depth frames is taken.
  EXPECT_FALSE(pairer.Add(Frame(true, kT0 + 30 * kMs)));
  EXPECT_FALSE(pairer.Add(Frame(true, kT0 + 36 * kMs)));
  auto second = pairer.Add(Frame(false, kT0 + 34 * kMs));
  ASSERT_TRUE(second);
  EXPECT_EQ(second->depth.header.stamp_ns, kT0 + 36 * kMs);
  EXPECT_EQ(pairer.unpaired(), 1u) << "the depth frame at 30 ms lost its chance";
  // A colour frame whose depth never comes is dropped once a later depth frame is past it.
  EXPECT_FALSE(pairer.Add(Frame(false, kT0 + 66 * kMs)));
  EXPECT_FALSE(pairer.Add(Frame(false, kT0 + 100 * kMs)));
  auto third = pairer.Add(Frame(true, kT0 + 101 * kMs));
  ASSERT_TRUE(third);
  EXPECT_EQ(third->colour.header.stamp_ns, kT0 + 100 * kMs);
  EXPECT_EQ(pairer.unpaired(), 2u);
}

TEST(FramePairerTest, AStreamWithoutItsPartnerIsBoundedAndCounted) {
  KeyframeOptions o;
  o.max_waiting = 5;
  FramePairer pairer(o);
  for (int i = 0; i < 50; ++i) EXPECT_FALSE(pairer.Add(Frame(false, kT0 + i * 33 * kMs)));
  EXPECT_EQ(pairer.unpaired(), 45u);
}

Pose At(double x, double yaw) {
  return {{x, 0, 1.2}, Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()))};
}

TEST(KeyframeSelectorTest, MotionMakesKeyframesAndStandingStillMakesNone) {
  KeyframeSelector select;
  EXPECT_FALSE(select.Consider(kT0, At(0, 0))) << "the first frame";
  EXPECT_EQ(select.Consider(kT0 + 100 * kMs, At(1, 0)), DropReason::kTooSoon);
  EXPECT_EQ(select.Consider(kT0 + 500 * kMs, At(0.1, 0)), DropReason::kNotMoved);
  EXPECT_FALSE(select.Consider(kT0 + 600 * kMs, At(0.3, 0))) << "moved 0.3 m";
  EXPECT_FALSE(select.Consider(kT0 + 900 * kMs, At(0.3, 0.3))) << "turned 17 degrees";
  // Standing still for a minute: nothing, past max_interval too.
  for (int s = 1; s <= 60; ++s) {
    EXPECT_EQ(select.Consider(kT0 + 900 * kMs + s * 1000 * kMs, At(0.3, 0.3)),
              DropReason::kNotMoved);
  }
  // Creeping: below min_translation, but past max_interval with more than the noise floor.
  EXPECT_FALSE(select.Consider(kT0 + 63 * 1000 * kMs, At(0.35, 0.3)));
}

// map -> base_link moving along x at 0.5 m/s; base_link -> camera_optical static.
class PipelineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(tf_.Add({"base_link", "camera_optical", 0, {{0.1, 0, 1.0}, Optical()}}, true).ok());
  }
  static Eigen::Quaterniond Optical() { return Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5); }
  void Move(int64_t from_ns, int64_t to_ns, double speed) {
    for (int64_t t = from_ns; t <= to_ns; t += 50 * kMs) {
      const double x = speed * static_cast<double>(t - kT0) * 1e-9;
      ASSERT_TRUE(
          tf_.Add({"map", "base_link", t, {{x, 0, 0}, Eigen::Quaterniond::Identity()}}, false)
              .ok());
    }
  }
  CameraCalibration Calibration(uint32_t w = 64, uint32_t h = 48) {
    CameraCalibration c;
    c.intrinsics = {w, h, 50, 50, w / 2.0, h / 2.0};
    return c;
  }
  TransformBuffer tf_;
};

TEST_F(PipelineTest, AMovingCameraBecomesObservationsPosedInTheMap) {
  Move(kT0, kT0 + 4000 * kMs, 0.5);
  ObservationPipeline pipeline(tf_, {});
  pipeline.SetCalibration(Calibration());
  std::vector<Observation> stored;
  for (int i = 0; i < 120; ++i) {  // 30 fps for 4 s, depth 3 ms after colour
    const int64_t t = kT0 + i * 33 * kMs;
    EXPECT_FALSE(pipeline.Add(Frame(false, t)));
    if (auto obs = pipeline.Add(Frame(true, t + 3 * kMs))) stored.push_back(std::move(*obs));
  }
  // 0.5 m/s with a keyframe every 0.25 m: one at the start and about every 0.5 s.
  ASSERT_GE(stored.size(), 7u);
  ASSERT_LE(stored.size(), 9u);
  EXPECT_EQ(pipeline.observations(), stored.size());
  EXPECT_EQ(pipeline.dropped(DropReason::kNotMoved) + pipeline.dropped(DropReason::kTooSoon),
            120 - stored.size());
  for (const Observation& o : stored) {
    const double x = 0.5 * static_cast<double>(o.stamp_ns - kT0) * 1e-9;
    EXPECT_NEAR(o.pose.position.x(), x + 0.1, 1e-9);
    EXPECT_NEAR(o.pose.position.z(), 1.0, 1e-12);
    EXPECT_LT(o.pose.orientation.angularDistance(Optical()), 1e-9);
    EXPECT_EQ(o.intrinsics, Calibration().intrinsics);
    EXPECT_EQ(o.rgb.encoding, ImageEncoding::kJpeg);
    EXPECT_EQ(o.depth.encoding, ImageEncoding::kPng16Mm);
  }
}

TEST_F(PipelineTest, FramesThatCannotBecomeObservationsAreCountedByReason) {
  Move(kT0, kT0 + 1000 * kMs, 0.5);
  ObservationPipeline pipeline(tf_, {});
  EXPECT_FALSE(pipeline.Add(Frame(false, kT0)));
  EXPECT_FALSE(pipeline.Add(Frame(true, kT0)));
  EXPECT_EQ(pipeline.dropped(DropReason::kNoCameraInfo), 1u);
  pipeline.SetCalibration(Calibration(640, 480));
  EXPECT_FALSE(pipeline.Add(Frame(false, kT0 + 100 * kMs)));
  EXPECT_FALSE(pipeline.Add(Frame(true, kT0 + 100 * kMs)));
  EXPECT_EQ(pipeline.dropped(DropReason::kSizeMismatch), 1u);
  EXPECT_NE(pipeline.last_problem().find("camera_info 640x480"), std::string::npos);
  pipeline.SetCalibration(Calibration());
  EXPECT_FALSE(pipeline.Add(Frame(false, kT0 + 200 * kMs)));
  EXPECT_FALSE(pipeline.Add(Frame(true, kT0 + 200 * kMs, "camera_depth_optical")));
  EXPECT_EQ(pipeline.dropped(DropReason::kUnregistered), 1u);
  // Past the last /tf sample: no pose, and the reason says so.
  EXPECT_FALSE(pipeline.Add(Frame(false, kT0 + 3000 * kMs)));
  EXPECT_FALSE(pipeline.Add(Frame(true, kT0 + 3000 * kMs)));
  EXPECT_EQ(pipeline.dropped(DropReason::kNoTransform), 1u);
  EXPECT_NE(pipeline.last_problem().find("future"), std::string::npos) << pipeline.last_problem();
  EXPECT_EQ(pipeline.observations(), 0u);
  pipeline.CountUndecodable();
  EXPECT_EQ(pipeline.dropped(DropReason::kUndecodable), 1u);
  EXPECT_EQ(ToString(DropReason::kUnregistered), "unregistered_depth");
}

TEST_F(PipelineTest, ARobotStandingStillStoresOneObservation) {
  Move(kT0, kT0 + 10000 * kMs, 0.0);
  ObservationPipeline pipeline(tf_, {});
  pipeline.SetCalibration(Calibration());
  int stored = 0;
  for (int i = 0; i < 300; ++i) {
    const int64_t t = kT0 + i * 33 * kMs;
    pipeline.Add(Frame(false, t));
    if (pipeline.Add(Frame(true, t))) ++stored;
  }
  EXPECT_EQ(stored, 1);
  EXPECT_EQ(pipeline.dropped(DropReason::kNotMoved) + pipeline.dropped(DropReason::kTooSoon), 299u);
}

}  // namespace
}  // namespace keyframes_test
}  // namespace himm::bridge
