#include "bag_fixtures.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <fstream>
#include <iterator>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "cdr_samples.h"
#include "himm/bridge/mcap_records.h"
#include "himm/bridge/ros_cdr.h"
#include "himm/wire/ros_definition.h"
#include "ros2/sensor_msgsPubSubTypes.h"
#include "ros2/vision_msgsPubSubTypes.h"

namespace himm::testing {

namespace {

void Exec(sqlite3* db, const std::string& sql) {
  char* err = nullptr;
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err), SQLITE_OK) << err;
}

constexpr int64_t kMs = 1'000'000;

using bridge::RosHeaderAt;

std::vector<uint8_t> Tf(int64_t ns, const std::string& parent, const std::string& child, double x,
                        double z, bool optical) {
  // The REP 103 optical axes (z ahead, x right, y down) of a camera looking along x.
  const Eigen::Quaterniond rotation =
      optical ? Eigen::Quaterniond(0.5, -0.5, 0.5, -0.5) : Eigen::Quaterniond::Identity();
  return bridge::EncodeTfMessage({{parent, child, ns, {{x, 0, z}, rotation}}});
}

}  // namespace

void WriteDb3(const std::string& file, const BagTopics& topics,
              const std::vector<BagRecord>& records, bool old, const BagDefinitions& definitions) {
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
  if (!definitions.empty()) {
    Exec(db,
         "CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL, "
         "encoding TEXT NOT NULL, encoded_message_definition TEXT NOT NULL, "
         "type_description_hash TEXT NOT NULL)");
    for (const auto& [type, text] : definitions) {
      sqlite3_stmt* def = nullptr;
      ASSERT_EQ(sqlite3_prepare_v2(db,
                                   "INSERT INTO message_definitions(topic_type, encoding, "
                                   "encoded_message_definition, type_description_hash) "
                                   "VALUES(?, 'ros2msg', ?, '')",
                                   -1, &def, nullptr),
                SQLITE_OK);
      sqlite3_bind_text(def, 1, type.c_str(), -1, SQLITE_TRANSIENT);
      sqlite3_bind_text(def, 2, text.c_str(), -1, SQLITE_TRANSIENT);
      ASSERT_EQ(sqlite3_step(def), SQLITE_DONE);
      sqlite3_finalize(def);
    }
  }
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(
      sqlite3_prepare_v2(db, "INSERT INTO messages(topic_id, timestamp, data) VALUES(?, ?, ?)", -1,
                         &st, nullptr),
      SQLITE_OK);
  for (const BagRecord& r : records) {
    sqlite3_bind_int64(st, 1, r.topic_id);
    sqlite3_bind_int64(st, 2, r.stamp_ns);
    sqlite3_bind_blob(st, 3, r.data.data(), static_cast<int>(r.data.size()), SQLITE_TRANSIENT);
    ASSERT_EQ(sqlite3_step(st), SQLITE_DONE);
    sqlite3_reset(st);
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
}

void WriteMcap(const std::string& file, const BagTopics& topics,
               const std::vector<BagRecord>& records, const bridge::mcap::WriterOptions& options,
               bool close, const BagDefinitions& definitions) {
  auto writer = bridge::mcap::Writer::Create(file, options);
  ASSERT_TRUE(writer.ok()) << writer.status().ToString();
  std::map<int, uint16_t> channels;
  for (const auto& [id, name, type] : topics) {
    // The type's definition from the IDL, as rosbag2 stores it; none for a type the IDL
    // lacks.
    auto definition = definitions.contains(type) ? Result<std::string>(definitions.at(type))
                                                 : wire::RosMessageDefinition(type);
    const uint16_t schema = (*writer)->AddSchema(type, definition.ok() ? "ros2msg" : "",
                                                 definition.ok() ? *definition : "");
    channels[id] = (*writer)->AddChannel(name, "cdr", schema, {{"offered_qos_profiles", ""}});
  }
  for (const BagRecord& r : records) {
    ASSERT_TRUE((*writer)
                    ->Write(channels.at(static_cast<int>(r.topic_id)),
                            static_cast<uint64_t>(r.stamp_ns), r.data)
                    .ok());
  }
  if (close) {
    ASSERT_TRUE((*writer)->Close().ok());
  }
}

Recording MovingCamera(const std::string& colour_topic, double speed_mps) {
  const int64_t t0 = kRecordingStart;
  std::vector<BagRecord> records;
  records.push_back({5, t0, Tf(t0, "base_link", "camera_optical", 0.1, 1.0, true)});
  for (int i = 0; i <= 100; ++i) {
    const int64_t t = t0 + i * 20 * kMs;
    records.push_back({4, t, Tf(t, "map", "base_link", speed_mps * i * 0.02, 0, false)});
  }
  sensor_msgs::msg::CameraInfo info;
  info.header(RosHeaderAt(t0, "camera_optical"));
  info.width(64);
  info.height(48);
  info.k({50, 0, 32, 0, 50, 24, 0, 0, 1});
  sensor_msgs::msg::CameraInfoPubSubType info_type;
  records.push_back({3, t0, EncodeSample(info_type, info)});
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", cv::Mat(48, 64, CV_8UC3, cv::Scalar(40, 90, 200)), jpeg);
  for (int i = 0; i < 20; ++i) {
    const int64_t t = t0 + i * 100 * kMs + 5 * kMs;
    sensor_msgs::msg::CompressedImage colour;
    colour.header(RosHeaderAt(t, "camera_optical"));
    colour.format("jpeg");
    colour.data(jpeg);
    sensor_msgs::msg::CompressedImagePubSubType colour_type;
    records.push_back({1, t + kMs, EncodeSample(colour_type, colour)});
    sensor_msgs::msg::Image depth;
    depth.header(RosHeaderAt(t, "camera_optical"));
    depth.width(64);
    depth.height(48);
    depth.encoding("16UC1");
    depth.step(128);
    depth.data(std::vector<uint8_t>(128 * 48, 0x08));
    sensor_msgs::msg::ImagePubSubType depth_type;
    records.push_back({2, t + 2 * kMs, EncodeSample(depth_type, depth)});
    // A detector's result for the colour image, logged after it.
    vision_msgs::msg::Detection2DArray found;
    found.header(RosHeaderAt(t, "camera_optical"));
    vision_msgs::msg::Detection2D chair;
    vision_msgs::msg::ObjectHypothesisWithPose h;
    h.hypothesis().class_id("chair");
    h.hypothesis().score(0.8);
    chair.results().push_back(h);
    chair.bbox().center().position().x(20);
    chair.bbox().center().position().y(30);
    chair.bbox().size_x(16);
    chair.bbox().size_y(12);
    found.detections().push_back(chair);
    vision_msgs::msg::Detection2DArrayPubSubType found_type;
    records.push_back({6, t + 40 * kMs, EncodeSample(found_type, found)});
  }
  return {{{1, colour_topic, "sensor_msgs/msg/CompressedImage"},
           {2, "/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image"},
           {3, "/camera/color/camera_info", "sensor_msgs/msg/CameraInfo"},
           {4, "/tf", "tf2_msgs/msg/TFMessage"},
           {5, "/tf_static", "tf2_msgs/msg/TFMessage"},
           {6, "/detections", "vision_msgs/msg/Detection2DArray"}},
          std::move(records)};
}

void WriteRecordingDb3(const std::string& file, const std::string& colour_topic,
                       const BagDefinitions& definitions) {
  const Recording r = MovingCamera(colour_topic);
  WriteDb3(file, r.topics, r.records, false, definitions);
}

void WriteRecordingMcap(const std::string& file, const bridge::mcap::WriterOptions& options,
                        const BagDefinitions& definitions) {
  const Recording r = MovingCamera();
  WriteMcap(file, r.topics, r.records, options, true, definitions);
}

// The top-level records of a file, walked by the format's rules: magic at both ends, each
// record's length within the file.
std::vector<std::pair<uint8_t, uint64_t>> McapRecords(const std::vector<uint8_t>& file) {
  std::vector<std::pair<uint8_t, uint64_t>> out;
  EXPECT_GE(file.size(), 16u);
  EXPECT_TRUE(std::equal(bridge::mcap::kMagic.begin(), bridge::mcap::kMagic.end(), file.begin()));
  EXPECT_TRUE(std::equal(bridge::mcap::kMagic.begin(), bridge::mcap::kMagic.end(), file.end() - 8));
  bridge::mcap::RecordReader r(std::span<const uint8_t>(file).subspan(8, file.size() - 16));
  while (!r.empty()) {
    uint8_t op = 0;
    std::span<const uint8_t> content;
    const uint64_t at = 8 + r.offset();
    if (!r.Record(&op, &content)) {
      ADD_FAILURE() << "record at " << at << " runs past the file";
      break;
    }
    out.emplace_back(op, at);
  }
  return out;
}

std::vector<uint8_t> ReadBytes(const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

}  // namespace himm::testing
