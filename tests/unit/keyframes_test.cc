// From camera frames to observations: approximate-time pairing, keyframes by motion and
// time, the camera's pose from /tf, depth in its own frame registered to colour, and every
// dropped frame counted by its reason.

#include "himm/bridge/keyframes.h"

#include "himm/bridge/depth_registration.h"
#include "himm/common/image_codec.h"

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

TEST_F(PipelineTest, DetectionsOfAKeyframesImageBecomeItsRegionsClippedToIt) {
  Move(kT0, kT0 + 1000 * kMs, 0.5);
  ObservationPipeline pipeline(tf_, {});
  pipeline.SetCalibration(Calibration());
  Detections on_frame{{kT0, "camera_optical"}, {}};
  Region sofa;
  sofa.label = "sofa";
  sofa.score = 0.9f;
  sofa.box = {50, 40, 30, 20};  // runs past the 64x48 image: clipped to 14x8
  Region gone;
  gone.label = "off-image";
  gone.box = {70, 10, 5, 5};
  on_frame.regions = {sofa, gone};
  pipeline.AddDetections(on_frame);
  // A set for another frame, and one for this stamp in another camera's frame.
  pipeline.AddDetections({{kT0 + 500 * kMs, "camera_optical"}, {sofa}});
  EXPECT_FALSE(pipeline.Add(Frame(false, kT0)));
  auto first = pipeline.Add(Frame(true, kT0 + 3 * kMs));
  ASSERT_TRUE(first);
  ASSERT_EQ(first->regions.size(), 1u);
  EXPECT_EQ(first->regions[0].label, "sofa");
  EXPECT_EQ(first->regions[0].box, (Box2D{50, 40, 14, 8}));
  pipeline.AddDetections({{kT0 + 600 * kMs, "camera_depth_optical"}, {sofa}});
  EXPECT_FALSE(pipeline.Add(Frame(false, kT0 + 600 * kMs)));
  auto second = pipeline.Add(Frame(true, kT0 + 603 * kMs));
  ASSERT_TRUE(second);
  EXPECT_TRUE(second->regions.empty()) << "detections of another camera's image";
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

namespace himm::bridge {
namespace depth_registration_test {
namespace {

constexpr int64_t kMs = 1'000'000;
constexpr int64_t kT0 = 1'800'000'000'000'000'000;

// A wall 2 m ahead of a depth camera 5 cm to the colour camera's right (its optical x):
// seen from the colour camera it is 2 m away too, shifted by f * b / z = 1.25 pixels.
TEST(DepthRegistrationTest, AWallSeenBySideBySideCamerasIsWhereTheColourCameraSeesIt) {
  const Intrinsics k{64, 48, 50, 50, 32, 24};
  const cv::Mat wall(48, 64, CV_32FC1, cv::Scalar(2.0f));
  const Rigid colour_from_depth{{0.05, 0, 0}, Eigen::Quaterniond::Identity()};
  const cv::Mat registered = RegisterDepth(wall, k, k, colour_from_depth);
  ASSERT_EQ(registered.size(), cv::Size(64, 48));
  for (int v = 0; v < 48; ++v) {
    // Columns 0 and 1 see what the depth camera, 5 cm to the right, never saw.
    EXPECT_EQ(registered.at<float>(v, 0), 0.0f) << v;
    for (int u = 2; u < 64; ++u) EXPECT_FLOAT_EQ(registered.at<float>(v, u), 2.0f) << u;
  }
  // The nearest of two readings that land on one pixel is kept; a camera behind gives none.
  cv::Mat step = wall.clone();
  step.colRange(32, 64).setTo(1.0f);
  const cv::Mat near = RegisterDepth(step, k, k, {{0, 0, 0}, Eigen::Quaterniond::Identity()});
  EXPECT_FLOAT_EQ(near.at<float>(10, 40), 1.0f);
  EXPECT_FLOAT_EQ(near.at<float>(10, 10), 2.0f);
  const cv::Mat behind = RegisterDepth(wall, k, k, {{0, 0, -3}, Eigen::Quaterniond::Identity()});
  EXPECT_EQ(cv::countNonZero(behind), 0);
}

// A driver that publishes depth in its own optical frame, with its own camera_info and the
// mount between the two cameras on /tf_static.
TEST(DepthRegistrationTest, UnalignedDepthIsRegisteredToColourWithItsCameraInfo) {
  TransformBuffer tf;
  const Eigen::Quaterniond optical(0.5, -0.5, 0.5, -0.5);
  ASSERT_TRUE(
      tf.Add({"base_link", "camera_color_optical", 0, {{0.1, 0, 1.0}, optical}}, true).ok());
  ASSERT_TRUE(tf.Add({"camera_color_optical",
                      "camera_depth_optical",
                      0,
                      {{0.05, 0, 0}, Eigen::Quaterniond::Identity()}},
                     true)
                  .ok());
  for (int64_t t = kT0; t <= kT0 + 1000 * kMs; t += 50 * kMs) {
    ASSERT_TRUE(
        tf.Add({"map", "base_link", t, {{0, 0, 0}, Eigen::Quaterniond::Identity()}}, false).ok());
  }
  ObservationPipeline pipeline(tf, {});
  CameraCalibration colour, depth;
  colour.intrinsics = {64, 48, 50, 50, 32, 24};
  depth.intrinsics = {32, 24, 25, 25, 16, 12};  // a depth sensor of half the resolution
  pipeline.SetCalibration(colour);
  auto frame = [](bool is_depth, const std::string& id, uint32_t w, uint32_t h) {
    CameraImage f;
    f.header = {kT0 + 100 * kMs, id};
    f.depth = is_depth;
    f.width = w;
    f.height = h;
    f.image = is_depth
                  ? *EncodeDepth(cv::Mat(h, w, CV_32FC1, cv::Scalar(2.0f)), ImageEncoding::kPng16Mm)
                  : *EncodeRgb(cv::Mat(h, w, CV_8UC3, cv::Scalar(1, 2, 3)), ImageEncoding::kJpeg);
    return f;
  };
  EXPECT_FALSE(pipeline.Add(frame(false, "camera_color_optical", 64, 48)));
  EXPECT_FALSE(pipeline.Add(frame(true, "camera_depth_optical", 32, 24)));
  EXPECT_EQ(pipeline.dropped(DropReason::kUnregistered), 1u);
  EXPECT_NE(pipeline.last_problem().find("no depth camera_info"), std::string::npos);

  pipeline.SetDepthCalibration(depth);
  EXPECT_FALSE(pipeline.Add(frame(false, "camera_color_optical", 64, 48)));
  auto obs = pipeline.Add(frame(true, "camera_depth_optical", 32, 24));
  ASSERT_TRUE(obs) << pipeline.last_problem();
  auto metres = DecodeDepth(obs->depth, 64, 48);
  ASSERT_TRUE(metres.ok()) << metres.status().ToString();
  EXPECT_FLOAT_EQ(metres->at<float>(24, 41), 2.0f) << "at the colour camera's size";
  // Half the resolution: a reading on every other row and column (the odd columns, shifted
  // by the 5 cm baseline), a quarter of the pixels.
  EXPECT_EQ(cv::countNonZero(*metres), 32 * 24);
  EXPECT_FLOAT_EQ(metres->at<float>(10, 21), 2.0f);
  EXPECT_EQ(metres->at<float>(10, 20), 0.0f);
}

}  // namespace
}  // namespace depth_registration_test
}  // namespace himm::bridge
