// rosbag2 SQLite bags written by the test itself, as rosbag2 lays them out (schema 3 with
// its schema, metadata, topics and messages tables; schema 1 with topics and messages
// alone), read back in recording order; and every broken bag refused with its reason.

#include "himm/bridge/bag.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "bag_fixtures.h"
#include "cdr_samples.h"
#include "himm/bridge/bag_import.h"
#include "himm/bridge/ros_messages.h"
#include "himm/wire/ros_definition.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "test_util.h"

namespace himm::bridge {
namespace bag_test {
namespace {

namespace fs = std::filesystem;

std::vector<BagMessage> ReadAll(BagReader& bag) {
  std::vector<BagMessage> out;
  BagMessage m;
  while (true) {
    auto more = bag.Next(&m);
    EXPECT_TRUE(more.ok()) << more.status().ToString();
    if (!more.ok() || !*more) break;
    out.push_back(m);
  }
  return out;
}

class BagTest : public ::testing::Test {
 protected:
  himm::testing::TempDir tmp_;
};

TEST_F(BagTest, ASqliteBagIsReadInRecordingOrderWithItsTopicsAndCounts) {
  const fs::path file = tmp_.file("bag.db3");
  himm::testing::WriteDb3(
      file,
      {{1, "/camera/color/image_raw", "sensor_msgs/msg/Image"},
       {2, "/tf", "tf2_msgs/msg/TFMessage"}},
      {{1, 300, {3}}, {2, 100, {1}}, {1, 200, {2}}, {2, 400, {4}}, {2, 500, {5}}});
  auto bag = OpenBag(file.string());
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  const auto& topics = (*bag)->topics();
  ASSERT_EQ(topics.size(), 2u);
  EXPECT_EQ(topics[0].name, "/camera/color/image_raw");
  EXPECT_EQ(topics[0].type, "sensor_msgs/msg/Image");
  EXPECT_EQ(topics[0].serialization_format, "cdr");
  EXPECT_EQ(topics[0].message_count, 2u);
  EXPECT_EQ(topics[1].message_count, 3u);
  const auto messages = ReadAll(**bag);
  ASSERT_EQ(messages.size(), 5u);
  for (size_t i = 0; i < messages.size(); ++i) {
    EXPECT_EQ(messages[i].stamp_ns, static_cast<int64_t>(100 * (i + 1)));
    EXPECT_EQ(messages[i].data, std::vector<uint8_t>{static_cast<uint8_t>(i + 1)});
  }
  EXPECT_EQ(messages[0].topic, 1u);
  EXPECT_EQ(messages[1].topic, 0u);
}

TEST_F(BagTest, ASplitBagDirectoryIsReadFileByFileAsItsMetadataNamesThem) {
  const fs::path dir = tmp_.file("split");
  fs::create_directories(dir);
  // The second file numbers its topics otherwise, as a new file of a split bag may.
  himm::testing::WriteDb3(dir / "split_0.db3", {{1, "/tf", "tf2_msgs/msg/TFMessage"}},
                          {{1, 10, {1}}, {1, 20, {2}}});
  himm::testing::WriteDb3(
      dir / "split_1.db3",
      {{1, "/odom", "nav_msgs/msg/Odometry"}, {2, "/tf", "tf2_msgs/msg/TFMessage"}},
      {{2, 30, {3}}, {1, 40, {4}}}, /*old=*/true);
  std::ofstream(dir / "metadata.yaml") << "rosbag2_bagfile_information:\n"
                                          "  version: 5\n"
                                          "  storage_identifier: sqlite3\n"
                                          "  relative_file_paths:\n"
                                          "    - split_0.db3\n"
                                          "    - split_1.db3\n";
  auto bag = OpenBag(dir.string());
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  ASSERT_EQ((*bag)->files().size(), 2u);
  ASSERT_EQ((*bag)->topics().size(), 2u);
  EXPECT_EQ((*bag)->topics()[0].name, "/tf");
  EXPECT_EQ((*bag)->topics()[0].message_count, 3u);
  const auto messages = ReadAll(**bag);
  ASSERT_EQ(messages.size(), 4u);
  EXPECT_EQ(messages[2].topic, 0u) << "/tf in the second file is the same topic";
  EXPECT_EQ(messages[3].topic, 1u);
  EXPECT_EQ(messages[3].stamp_ns, 40);
}

TEST_F(BagTest, ARecordedImageDecodesAsOnTheTopic) {
  sensor_msgs::msg::Image image;
  image.header().stamp().sec(1800000000);
  image.header().frame_id("camera_color_optical_frame");
  image.width(8);
  image.height(6);
  image.encoding("rgb8");
  image.step(24);
  image.data(std::vector<uint8_t>(144, 128));
  sensor_msgs::msg::ImagePubSubType type;
  const fs::path file = tmp_.file("image.db3");
  himm::testing::WriteDb3(file, {{1, "/camera/color/image_raw", "sensor_msgs/msg/Image"}},
                          {{1, 1800000000000000000, himm::testing::EncodeSample(type, image)}});
  auto bag = OpenBag(file.string());
  ASSERT_TRUE(bag.ok());
  BagMessage m;
  ASSERT_TRUE(*(*bag)->Next(&m));
  auto decoded = DecodeImage(m.data);
  ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
  EXPECT_EQ(decoded->width, 8u);
  EXPECT_EQ(decoded->header.frame_id, "camera_color_optical_frame");
}

TEST_F(BagTest, BrokenBagsAreRefusedWithTheFileTopicAndMessage) {
  EXPECT_EQ(OpenBag(tmp_.file("nothing")).status().code(), Code::kNotFound);

  const fs::path junk = tmp_.file("junk.db3");
  std::ofstream(junk) << std::string(4096, 'x');
  auto not_bag = OpenBag(junk.string());
  EXPECT_EQ(not_bag.status().code(), Code::kInvalidArgument);
  EXPECT_NE(not_bag.status().message().find("junk.db3"), std::string::npos);

  const fs::path big = tmp_.file("big.db3");
  himm::testing::WriteDb3(big, {{1, "/camera/depth", "sensor_msgs/msg/Image"}},
                          {{1, 1, std::vector<uint8_t>(100, 1)}});
  auto bag = OpenBag(big.string(), {.max_message_bytes = 50});
  ASSERT_TRUE(bag.ok());
  BagMessage m;
  auto over = (*bag)->Next(&m);
  EXPECT_EQ(over.status().code(), Code::kInvalidArgument);
  EXPECT_NE(over.status().message().find("/camera/depth is 100 bytes, over 50"), std::string::npos)
      << over.status().ToString();

  const fs::path orphan = tmp_.file("orphan.db3");
  himm::testing::WriteDb3(orphan, {{1, "/tf", "tf2_msgs/msg/TFMessage"}}, {{7, 1, {1}}});
  auto orphaned = OpenBag(orphan.string());
  ASSERT_TRUE(orphaned.ok());
  EXPECT_NE((*orphaned)->Next(&m).status().message().find("topic id 7"), std::string::npos);

  const fs::path escape = tmp_.file("escape");
  fs::create_directories(escape);
  std::ofstream(escape / "metadata.yaml") << "rosbag2_bagfile_information:\n"
                                             "  storage_identifier: sqlite3\n"
                                             "  relative_file_paths: [../../etc/passwd]\n";
  EXPECT_NE(OpenBag(escape.string()).status().message().find("outside the bag"), std::string::npos);
  std::ofstream(escape / "metadata.yaml") << "rosbag2_bagfile_information:\n"
                                             "  storage_identifier: sqlite3\n"
                                             "  relative_file_paths: [gone.db3]\n";
  EXPECT_EQ(OpenBag(escape.string()).status().code(), Code::kNotFound);
  std::ofstream(escape / "metadata.yaml") << "just: [a, list\n";
  EXPECT_EQ(OpenBag(escape.string()).status().code(), Code::kInvalidArgument);
}

class BagImportTest : public BagTest {
 protected:
  static constexpr int64_t kT0 = himm::testing::kRecordingStart;
  std::string WriteRecording(const std::string& colour_topic = "/camera/color/image_raw") {
    const std::string file = tmp_.file("recording.db3");
    himm::testing::WriteRecordingDb3(file, colour_topic);
    return file;
  }
};

TEST_F(BagImportTest, ARecordingBecomesKeyframesPosedByItsTransforms) {
  const std::string bag = WriteRecording();
  std::vector<Observation> stored;
  uint64_t last_done = 0, total = 0;
  auto report = ImportBag(
      bag, {},
      [&](Observation o) {
        stored.push_back(std::move(o));
        return Status::Ok();
      },
      [&](uint64_t done, uint64_t all) {
        last_done = done;
        total = all;
      });
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->frames, 40u);
  EXPECT_EQ(last_done, 40u);
  EXPECT_EQ(total, 40u);
  EXPECT_EQ(report->transforms, 102u);
  // 1 m in 2 s with a keyframe every 0.25 m: one at the start and about every 0.5 s.
  ASSERT_GE(stored.size(), 4u);
  ASSERT_LE(stored.size(), 5u);
  EXPECT_EQ(report->observations, stored.size());
  for (const Observation& o : stored) {
    const double x = 0.5 * static_cast<double>(o.stamp_ns - kT0) * 1e-9 + 0.1;
    EXPECT_NEAR(o.pose.position.x(), x, 1e-6);
    EXPECT_NEAR(o.pose.position.z(), 1.0, 1e-6);
    EXPECT_EQ(o.intrinsics, (Intrinsics{64, 48, 50, 50, 32, 24}));
    EXPECT_EQ(o.rgb.encoding, ImageEncoding::kJpeg);
    EXPECT_EQ(o.depth.encoding, ImageEncoding::kPng16Mm);
  }
  const auto kept = report->dropped[static_cast<size_t>(DropReason::kTooSoon)] +
                    report->dropped[static_cast<size_t>(DropReason::kNotMoved)];
  EXPECT_EQ(kept + stored.size(), 20u) << "every pair is an observation or was not a keyframe";

  // A dry run stores nothing and counts the same.
  size_t counted = 0;
  auto dry = ImportBag(bag, {}, [&](Observation) {
    ++counted;
    return Status::Ok();
  });
  ASSERT_TRUE(dry.ok());
  EXPECT_EQ(counted, stored.size());
  // An error while storing stops the import with it.
  auto stopped = ImportBag(bag, {}, [](Observation) { return Status::Unavailable("himmd away"); });
  EXPECT_EQ(stopped.status().code(), Code::kUnavailable);
}

TEST_F(BagImportTest, ADetectorsTopicGivesEachKeyframeItsRegions) {
  const std::string bag = WriteRecording();
  FeedOptions options;
  options.topics.detections = "/detections";
  std::vector<Observation> stored;
  auto report = ImportBag(bag, options, [&](Observation o) {
    stored.push_back(std::move(o));
    return Status::Ok();
  });
  ASSERT_TRUE(report.ok()) << report.status().ToString();
  EXPECT_EQ(report->detections, 20u);
  ASSERT_GE(stored.size(), 4u);
  for (const Observation& o : stored) {
    ASSERT_EQ(o.regions.size(), 1u) << o.stamp_ns;
    EXPECT_EQ(o.regions[0].label, "chair");
    EXPECT_EQ(o.regions[0].box, (Box2D{12, 24, 16, 12}));
  }
  // Not configured: no regions; configured and absent: the bag's topics listed.
  auto plain = ImportBag(bag, {}, [](Observation o) {
    EXPECT_TRUE(o.regions.empty());
    return Status::Ok();
  });
  ASSERT_TRUE(plain.ok());
  options.topics.detections = "/yolo/detections";
  auto absent = ImportBag(bag, options, [](Observation) { return Status::Ok(); });
  EXPECT_EQ(absent.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(absent.status().message().find("/detections (vision_msgs/msg/Detection2DArray)"),
            std::string::npos)
      << absent.status().message();
}

// vision_msgs before 2.0 named a hypothesis by an integer: a bag recorded with it says so in
// its definitions, and is refused rather than misread, from either storage.
TEST_F(BagImportTest, ATypeOfAnotherLayoutUnderTheSameNameIsRefusedNotMisread) {
  std::string old = *wire::RosMessageDefinition("vision_msgs/msg/Detection2DArray");
  const std::string now = "MSG: vision_msgs/ObjectHypothesis\nstring class_id\n";
  old.replace(old.find(now), now.size(), "MSG: vision_msgs/ObjectHypothesis\nint64 id\n");
  const himm::testing::BagDefinitions definitions = {{"vision_msgs/msg/Detection2DArray", old}};
  const std::string db3 = tmp_.file("old.db3"), mcap = tmp_.file("old.mcap");
  himm::testing::WriteRecordingDb3(db3, "/camera/color/image_raw", definitions);
  himm::testing::WriteRecordingMcap(mcap, {}, definitions);
  FeedOptions options;
  options.topics.detections = "/detections";
  for (const std::string& bag : {db3, mcap}) {
    auto refused = ImportBag(bag, options, [](Observation) { return Status::Ok(); });
    EXPECT_EQ(refused.status().code(), Code::kFailedPrecondition) << bag;
    EXPECT_NE(refused.status().message().find(
                  "/detections (vision_msgs/msg/Detection2DArray) is laid out otherwise than "
                  "himm reads it: vision_msgs/ObjectHypothesis field 1 is 'int64 id'"),
              std::string::npos)
        << refused.status().ToString();
    // The topics it does not use are not held against the bag.
    EXPECT_TRUE(ImportBag(bag, {}, [](Observation) { return Status::Ok(); }).ok()) << bag;
  }
}

TEST_F(BagImportTest, AMissingOrMistypedTopicListsWhatTheBagHas) {
  const std::string bag = WriteRecording("/camera/rgb");
  auto missing = ImportBag(bag, {}, [](Observation) { return Status::Ok(); });
  EXPECT_EQ(missing.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(missing.status().message().find("no topic /camera/color/image_raw"), std::string::npos);
  EXPECT_NE(missing.status().message().find("/camera/rgb (sensor_msgs/msg/CompressedImage)"),
            std::string::npos)
      << missing.status().message();
  FeedOptions wrong;
  wrong.topics.colour = "/camera/rgb";
  wrong.topics.camera_info = "/tf";
  auto mistyped = ImportBag(bag, wrong, [](Observation) { return Status::Ok(); });
  EXPECT_NE(mistyped.status().message().find("topic /tf is tf2_msgs/msg/TFMessage"),
            std::string::npos)
      << mistyped.status().message();
}

}  // namespace
}  // namespace bag_test
}  // namespace himm::bridge
