// rosbag2 SQLite bags written by the test itself, as rosbag2 lays them out (schema 3 with
// its schema, metadata, topics and messages tables; schema 1 with topics and messages
// alone), read back in recording order; and every broken bag refused with its reason.

#include "himm/bridge/bag.h"

#include <opencv2/imgcodecs.hpp>

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <fstream>

#include "cdr_samples.h"
#include "himm/bridge/bag_import.h"
#include "himm/bridge/ros_messages.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "ros2/tf2_msgsPubSubTypes.h"
#include "test_util.h"

namespace himm::bridge {
namespace bag_test {
namespace {

namespace fs = std::filesystem;

struct Record {
  int64_t topic_id;
  int64_t stamp_ns;
  std::vector<uint8_t> data;
};

void Exec(sqlite3* db, const std::string& sql) {
  char* err = nullptr;
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err), SQLITE_OK) << err;
}

// A .db3 with `topics` (id, name, type) and `records`; schema 3 unless `old`.
void WriteDb3(const fs::path& file,
              const std::vector<std::tuple<int, std::string, std::string>>& topics,
              const std::vector<Record>& records, bool old = false) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(file.c_str(), &db), SQLITE_OK);
  if (old) {
    Exec(db,
         "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
         "serialization_format TEXT NOT NULL)");
  } else {
    Exec(db,
         "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);"
         "INSERT INTO schema VALUES(3, 'humble');"
         "CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, "
         "metadata TEXT NOT NULL);"
         "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
         "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL)");
  }
  Exec(db,
       "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, "
       "timestamp INTEGER NOT NULL, data BLOB NOT NULL);"
       "CREATE INDEX timestamp_idx ON messages (timestamp ASC)");
  for (const auto& [id, name, type] : topics) {
    Exec(db, "INSERT INTO topics VALUES(" + std::to_string(id) + ", '" + name + "', '" + type +
                 "', 'cdr'" + (old ? "" : ", ''") + ")");
  }
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(
      sqlite3_prepare_v2(db, "INSERT INTO messages(topic_id, timestamp, data) VALUES(?, ?, ?)", -1,
                         &st, nullptr),
      SQLITE_OK);
  for (const Record& r : records) {
    sqlite3_bind_int64(st, 1, r.topic_id);
    sqlite3_bind_int64(st, 2, r.stamp_ns);
    sqlite3_bind_blob(st, 3, r.data.data(), static_cast<int>(r.data.size()), SQLITE_TRANSIENT);
    ASSERT_EQ(sqlite3_step(st), SQLITE_DONE);
    sqlite3_reset(st);
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
}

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
  WriteDb3(file,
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
  WriteDb3(dir / "split_0.db3", {{1, "/tf", "tf2_msgs/msg/TFMessage"}},
           {{1, 10, {1}}, {1, 20, {2}}});
  WriteDb3(dir / "split_1.db3",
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
  WriteDb3(file, {{1, "/camera/color/image_raw", "sensor_msgs/msg/Image"}},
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
  WriteDb3(big, {{1, "/camera/depth", "sensor_msgs/msg/Image"}},
           {{1, 1, std::vector<uint8_t>(100, 1)}});
  auto bag = OpenBag(big.string(), {.max_message_bytes = 50});
  ASSERT_TRUE(bag.ok());
  BagMessage m;
  auto over = (*bag)->Next(&m);
  EXPECT_EQ(over.status().code(), Code::kInvalidArgument);
  EXPECT_NE(over.status().message().find("/camera/depth is 100 bytes, over 50"), std::string::npos)
      << over.status().ToString();

  const fs::path orphan = tmp_.file("orphan.db3");
  WriteDb3(orphan, {{1, "/tf", "tf2_msgs/msg/TFMessage"}}, {{7, 1, {1}}});
  auto orphaned = OpenBag(orphan.string());
  ASSERT_TRUE(orphaned.ok());
  EXPECT_NE((*orphaned)->Next(&m).status().message().find("topic id 7"), std::string::npos);

  const fs::path mcap = tmp_.file("bag.mcap");
  std::ofstream(mcap) << "\x89MCAP0\r\n";
  EXPECT_EQ(OpenBag(mcap.string()).status().code(), Code::kUnimplemented);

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

// A recording as a RealSense driver and a localisation stack make it: /tf_static for the
// camera mount, /tf at 50 Hz from a base moving along x at 0.5 m/s, camera_info, JPEG colour
// and aligned 16-bit depth at 10 Hz, over 2 s.
class BagImportTest : public BagTest {
 protected:
  static constexpr int64_t kT0 = 1'800'000'000'000'000'000;
  static constexpr int64_t kMs = 1'000'000;

  static std_msgs::msg::Header Header(int64_t ns, const std::string& frame) {
    std_msgs::msg::Header h;
    h.stamp().sec(static_cast<int32_t>(ns / 1'000'000'000));
    h.stamp().nanosec(static_cast<uint32_t>(ns % 1'000'000'000));
    h.frame_id(frame);
    return h;
  }
  static std::vector<uint8_t> Tf(int64_t ns, const std::string& parent, const std::string& child,
                                 double x, double z, bool optical) {
    tf2_msgs::msg::TFMessage m;
    geometry_msgs::msg::TransformStamped t;
    t.header(Header(ns, parent));
    t.child_frame_id(child);
    t.transform().translation().x(x);
    t.transform().translation().z(z);
    if (optical) {
      t.transform().rotation().w(0.5);
      t.transform().rotation().x(-0.5);
      t.transform().rotation().y(0.5);
      t.transform().rotation().z(-0.5);
    } else {
      t.transform().rotation().w(1);
    }
    m.transforms().push_back(t);
    tf2_msgs::msg::TFMessagePubSubType type;
    return himm::testing::EncodeSample(type, m);
  }
  std::string WriteRecording(const std::string& colour_topic = "/camera/color/image_raw") {
    std::vector<Record> records;
    records.push_back({5, kT0, Tf(kT0, "base_link", "camera_optical", 0.1, 1.0, true)});
    for (int i = 0; i <= 100; ++i) {
      const int64_t t = kT0 + i * 20 * kMs;
      records.push_back({4, t, Tf(t, "map", "base_link", 0.5 * i * 0.02, 0, false)});
    }
    sensor_msgs::msg::CameraInfo info;
    info.header(Header(kT0, "camera_optical"));
    info.width(64);
    info.height(48);
    info.k({50, 0, 32, 0, 50, 24, 0, 0, 1});
    sensor_msgs::msg::CameraInfoPubSubType info_type;
    records.push_back({3, kT0, himm::testing::EncodeSample(info_type, info)});
    std::vector<uint8_t> jpeg;
    cv::imencode(".jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar(40, 90, 200)), jpeg);
    for (int i = 0; i < 20; ++i) {
      const int64_t t = kT0 + i * 100 * kMs + 5 * kMs;
      sensor_msgs::msg::CompressedImage colour;
      colour.header(Header(t, "camera_optical"));
      colour.format("jpeg");
      colour.data(jpeg);
      sensor_msgs::msg::CompressedImagePubSubType colour_type;
      records.push_back({1, t + kMs, himm::testing::EncodeSample(colour_type, colour)});
      sensor_msgs::msg::Image depth;
      depth.header(Header(t, "camera_optical"));
      depth.width(64);
      depth.height(48);
      depth.encoding("16UC1");
      depth.step(128);
      depth.data(std::vector<uint8_t>(128 * 48, 0x08));
      sensor_msgs::msg::ImagePubSubType depth_type;
      records.push_back({2, t + 2 * kMs, himm::testing::EncodeSample(depth_type, depth)});
    }
    const std::string file = tmp_.file("recording.db3");
    WriteDb3(file,
             {{1, colour_topic, "sensor_msgs/msg/CompressedImage"},
              {2, "/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image"},
              {3, "/camera/color/camera_info", "sensor_msgs/msg/CameraInfo"},
              {4, "/tf", "tf2_msgs/msg/TFMessage"},
              {5, "/tf_static", "tf2_msgs/msg/TFMessage"}},
             records);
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

TEST_F(BagImportTest, AMissingOrMistypedTopicListsWhatTheBagHas) {
  const std::string bag = WriteRecording("/camera/rgb");
  auto missing = ImportBag(bag, {}, [](Observation) { return Status::Ok(); });
  EXPECT_EQ(missing.status().code(), Code::kFailedPrecondition);
  EXPECT_NE(missing.status().message().find("no topic /camera/color/image_raw"), std::string::npos);
  EXPECT_NE(missing.status().message().find("/camera/rgb (sensor_msgs/msg/CompressedImage)"),
            std::string::npos)
      << missing.status().message();
  BagImportOptions wrong;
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
