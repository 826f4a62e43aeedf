#include "himm/common/validation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "himm/common/text.h"
#include "test_util.h"

namespace himm {
namespace validation_test {
namespace {

using testing::SampleObservation;

const SpaceDimension kSpaces = [](std::string_view s) -> std::optional<uint32_t> {
  if (s == "clip") return 4;
  return std::nullopt;
};

Status Check(const Observation& o, ValidationLimits limits = {}) {
  return ValidateObservation(o, limits, kSpaces);
}

void ExpectInvalid(const Observation& o, const std::string& fragment) {
  const Status st = Check(o);
  EXPECT_EQ(st.code(), Code::kInvalidArgument) << st.ToString();
  EXPECT_NE(st.message().find(fragment), std::string::npos) << st.message();
}

TEST(ResultTest, AnOkStatusWithoutAValueIsAnError) {
  const Result<int> r = Status::Ok();
  EXPECT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Code::kInternal);
  const Result<int> nope = Status::NotFound("no episode 'ep-1'");
  try {
    (void)nope.value();
    ADD_FAILURE() << "value() of an error returned";
  } catch (const BadResultAccess& e) {
    EXPECT_NE(std::string(e.what()).find("NOT_FOUND: no episode 'ep-1'"), std::string::npos);
  }
  EXPECT_THROW((void)*nope, BadResultAccess);
  const Result<int> seven = 7;
  EXPECT_EQ(seven.value(), 7);
}

TEST(ValidationTest, AcceptsAValidObservation) {
  EXPECT_TRUE(Check(SampleObservation("ep-1", 0)).ok())
      << Check(SampleObservation("ep-1", 0)).ToString();
}

TEST(ValidationTest, RejectsNanAndInfinitePositions) {
  auto o = SampleObservation("ep-1", 0);
  o.pose.position.y() = std::numeric_limits<double>::quiet_NaN();
  ExpectInvalid(o, "pose.position.y is NaN");
  o = SampleObservation("ep-1", 0);
  o.pose.position.z() = std::numeric_limits<double>::infinity();
  ExpectInvalid(o, "pose.position.z is infinite");
}

TEST(ValidationTest, RejectsNonUnitQuaternion) {
  auto o = SampleObservation("ep-1", 0);
  o.pose.orientation = Eigen::Quaterniond(1, 1, 0, 0);
  ExpectInvalid(o, "not a unit quaternion");
  o.pose.orientation = Eigen::Quaterniond(std::nan(""), 0, 0, 0);
  ExpectInvalid(o, "pose.orientation.w is NaN");
}

TEST(ValidationTest, RejectsIntrinsicsInconsistentWithImage) {
  auto o = SampleObservation("ep-1", 0, 64, 48);
  o.intrinsics.width = 640;
  o.intrinsics.cx = 320;
  ExpectInvalid(o, "rgb image is 64x48 but intrinsics say 640x48");
  o = SampleObservation("ep-1", 0);
  o.intrinsics.fx = 0;
  ExpectInvalid(o, "must be positive");
  o = SampleObservation("ep-1", 0);
  o.intrinsics.cx = 1000;
  ExpectInvalid(o, "principal point");
}

TEST(ValidationTest, RejectsUndecodableImages) {
  auto o = SampleObservation("ep-1", 0);
  o.rgb.data.resize(40);  // a truncated JPEG keeps its magic bytes
  ExpectInvalid(o, "rgb image cannot be decoded");
  o = SampleObservation("ep-1", 0);
  o.rgb.data = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  ExpectInvalid(o, "rgb bytes are not a jpeg image");
  o = SampleObservation("ep-1", 0);
  o.depth = o.rgb;
  o.depth.encoding = ImageEncoding::kPng16Mm;
  ExpectInvalid(o, "depth bytes are not a PNG image");
  o = SampleObservation("ep-1", 0);
  o.depth.encoding = ImageEncoding::kFloat32M;
  ExpectInvalid(o, "expected width*height*4");
}

TEST(ValidationTest, RejectsEightBitDepth) {
  auto o = SampleObservation("ep-1", 0);
  cv::Mat grey(48, 64, CV_8UC1, cv::Scalar(7));
  o.depth = *EncodeRgb(grey, ImageEncoding::kPng);
  o.depth.encoding = ImageEncoding::kPng16Mm;
  ExpectInvalid(o, "16-bit single-channel");
}

TEST(ValidationTest, RejectsEmbeddingOfWrongSizeOrUnknownSpace) {
  auto o = SampleObservation("ep-1", 0);
  o.global_embedding = {"clip", {1, 2, 3}};
  ExpectInvalid(o, "has 3 values but space 'clip' is 4-dimensional");
  o.global_embedding = {"nope", {1, 2, 3, 4}};
  ExpectInvalid(o, "'nope' is not a declared embedding space");
  o.global_embedding = {"clip", {1, 2, 3, 4}};
  EXPECT_TRUE(Check(o).ok());
  o.regions[0].embedding = {"clip", {1, std::nanf(""), 3, 4}};
  ExpectInvalid(o, "regions[0].embedding.values[1] is not finite");
}

TEST(ValidationTest, RejectsPayloadOverTheLimit) {
  auto o = SampleObservation("ep-1", 0);
  ValidationLimits limits;
  limits.max_observation_bytes = 100;
  const Status st = Check(o, limits);
  EXPECT_EQ(st.code(), Code::kResourceExhausted);
  EXPECT_NE(st.message().find("over the configured limit of 100"), std::string::npos);
}

TEST(ValidationTest, RejectsRegionsOutsideTheImage) {
  auto o = SampleObservation("ep-1", 0);
  o.regions[0].box = {60, 0, 10, 10};
  ExpectInvalid(o, "regions[0].box");
  o = SampleObservation("ep-1", 0);
  o.regions[0].box_3d->max.x() = -1;
  ExpectInvalid(o, "max below min");
  o = SampleObservation("ep-1", 0);
  o.regions[0].mask_png = {1, 2, 3};
  ExpectInvalid(o, "mask_png");
}

TEST(ValidationTest, ChecksIds) {
  ValidationLimits limits;
  EXPECT_TRUE(ValidateId("ep-1:a_b.c", "id", limits).ok());
  EXPECT_TRUE(ValidateId("7", "id", limits).ok());
  EXPECT_FALSE(ValidateId("", "id", limits).ok());
  EXPECT_FALSE(ValidateId("has space", "id", limits).ok());
  EXPECT_FALSE(ValidateId(std::string(200, 'a'), "id", limits).ok());
  // Ids are names, never paths, options or control characters.
  for (const std::string& bad :
       std::vector<std::string>{"..", ".", "/etc/passwd", "../../x", "a/b", "a..b", ".hidden",
                                "-rf", std::string("ep\0hidden", 9), "tab\there", "\x7f"}) {
    const Status st = ValidateId(bad, "episode_id", limits);
    EXPECT_EQ(st.code(), Code::kInvalidArgument) << bad;
    EXPECT_NE(st.message().find("episode_id"), std::string::npos) << st.message();
    EXPECT_EQ(st.message().find('\0'), std::string::npos) << "the message quotes it escaped";
  }
  EXPECT_NE(ValidateId(std::string("ep\0hidden", 9), "episode_id", limits)
                .message()
                .find("'ep\\x00hidden'"),
            std::string::npos);
  // What was stored before ids were names can still be named to delete it.
  EXPECT_TRUE(ValidateStoredId("old/name", "episode_id", limits).ok());
  EXPECT_FALSE(ValidateStoredId("bad\nname", "episode_id", limits).ok());
  // Client ids keep the slash of ROS 2 node paths.
  EXPECT_TRUE(ValidateClientId("robot1/himm_client", "client_id", limits).ok());
}

TEST(ValidationTest, FreeTextMustBeUtf8WithoutNul) {
  ValidationLimits limits;
  auto e = testing::SampleEpisode("ep-1");
  e.instruction = "What \xff\xfe color?";
  EXPECT_NE(ValidateNewEpisode(e, limits).message().find(
                "instruction is not UTF-8: byte 0xff at offset 5"),
            std::string::npos)
      << ValidateNewEpisode(e, limits).message();
  e.instruction = std::string("find\0it", 7);
  EXPECT_NE(ValidateNewEpisode(e, limits).message().find("instruction holds a NUL character at "
                                                         "byte 4"),
            std::string::npos);
  e.instruction = "Où est le café ? 冰箱在哪里";
  EXPECT_TRUE(ValidateNewEpisode(e, limits).ok());
}

TEST(TextTest, RepairReplacesEachMaximalBadPartWithOneReplacementCharacter) {
  EXPECT_EQ(RepairUtf8("a\xff\xfe"
                       "b"),
            "a\uFFFD\uFFFD"
            "b");
  // A three-byte form cut after two bytes is one maximal subpart: one U+FFFD.
  EXPECT_EQ(RepairUtf8("x\xe2\x82y"), "x\uFFFDy");
  EXPECT_EQ(RepairUtf8(std::string("a\0b", 3), true),
            "a\uFFFD"
            "b");
  EXPECT_EQ(RepairUtf8(std::string("a\0b", 3), false), std::string("a\0b", 3));
  EXPECT_EQ(RepairUtf8("caf\xc3\xa9"), "caf\xc3\xa9");
  EXPECT_FALSE(FirstInvalidUtf8(RepairUtf8("\xed\xa0\x80\xc0\xaf\xf8")).has_value());
  EXPECT_EQ(FirstInvalidUtf8("0123456789abcdef\xff"), 16u);  // past the 8-byte ASCII steps
  EXPECT_EQ(Printable("a'b\n\xff"), "'a\\x27b\\x0a\\xff'");
  EXPECT_EQ(Printable(std::string(100, 'x'), 4), "'xxxx...'");
}

TEST(ValidationTest, ChecksNewEpisodes) {
  ValidationLimits limits;
  auto e = testing::SampleEpisode("ep-1");
  EXPECT_TRUE(ValidateNewEpisode(e, limits).ok());
  e.environment_id.clear();
  EXPECT_NE(ValidateNewEpisode(e, limits).message().find("environment_id is empty"),
            std::string::npos);
  e = testing::SampleEpisode("ep-1");
  e.ground_truth_trajectory[1].x() = std::nan("");
  EXPECT_NE(ValidateNewEpisode(e, limits).message().find("ground_truth_trajectory[1].x is NaN"),
            std::string::npos);
  Outcome bad{Success::kYes, true, "x", -1};
  EXPECT_FALSE(ValidateOutcome(bad, limits).ok());
}

}  // namespace
}  // namespace validation_test
}  // namespace himm
