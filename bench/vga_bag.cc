#include "vga_bag.h"

#include <sqlite3.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "himm/bridge/ros_cdr.h"
#include "ros2/sensor_msgsPubSubTypes.h"

namespace himm::bench {
namespace {

constexpr int64_t kT0 = 1'800'000'000'000'000'000;
constexpr int64_t kMs = 1'000'000;

using bridge::RosHeaderAt;

std::vector<uint8_t> Tf(int64_t ns, const std::string& parent, const std::string& child,
                        const Eigen::Vector3d& t, const Eigen::Quaterniond& q) {
  return bridge::EncodeTfMessage({{parent, child, ns, {t, q}}});
}

class McapSink final : public BagSink {
 public:
  McapSink(const std::string& file, bridge::mcap::Compression compression) {
    auto writer = bridge::mcap::Writer::Create(file, {.compression = compression});
    if (!writer.ok()) {
      std::fprintf(stderr, "%s\n", writer.status().ToString().c_str());
      std::exit(1);
    }
    writer_ = std::move(*writer);
  }
  ~McapSink() override { (void)writer_->Close(); }
  void Topic(int id, const std::string& name, const std::string& type) override {
    channels_[id] = writer_->AddChannel(name, "cdr", writer_->AddSchema(type, "ros2msg", ""));
  }
  void Write(int topic, int64_t stamp, const std::vector<uint8_t>& data) override {
    (void)writer_->Write(channels_.at(topic), static_cast<uint64_t>(stamp), data);
    bytes_ += data.size();
  }

 private:
  std::unique_ptr<bridge::mcap::Writer> writer_;
  std::map<int, uint16_t> channels_;
};

class Db3Sink final : public BagSink {
 public:
  explicit Db3Sink(const std::string& file) {
    sqlite3_open(file.c_str(), &db_);
    Exec(
        "PRAGMA journal_mode=OFF; PRAGMA synchronous=OFF;"
        "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);"
        "INSERT INTO schema VALUES(3, 'humble');"
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
        "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);"
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, "
        "timestamp INTEGER NOT NULL, data BLOB NOT NULL);"
        "CREATE INDEX timestamp_idx ON messages (timestamp ASC); BEGIN");
    sqlite3_prepare_v2(db_, "INSERT INTO messages(topic_id, timestamp, data) VALUES(?, ?, ?)", -1,
                       &insert_, nullptr);
  }
  ~Db3Sink() override {
    Exec("COMMIT");
    sqlite3_finalize(insert_);
    sqlite3_close(db_);
  }
  void Topic(int id, const std::string& name, const std::string& type) override {
    Exec("INSERT INTO topics VALUES(" + std::to_string(id) + ", '" + name + "', '" + type +
         "', 'cdr', '')");
  }
  void Write(int topic, int64_t stamp, const std::vector<uint8_t>& data) override {
    sqlite3_bind_int64(insert_, 1, topic);
    sqlite3_bind_int64(insert_, 2, stamp);
    sqlite3_bind_blob(insert_, 3, data.data(), static_cast<int>(data.size()), SQLITE_STATIC);
    sqlite3_step(insert_);
    sqlite3_reset(insert_);
    bytes_ += data.size();
  }

 private:
  void Exec(const std::string& sql) { sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr); }
  sqlite3* db_ = nullptr;
  sqlite3_stmt* insert_ = nullptr;
};

}  // namespace

std::unique_ptr<BagSink> McapBag(const std::string& file, bridge::mcap::Compression compression) {
  return std::make_unique<McapSink>(file, compression);
}

std::unique_ptr<BagSink> Db3Bag(const std::string& file) { return std::make_unique<Db3Sink>(file); }

VgaRecording WriteVgaRecording(BagSink& bag, double seconds, bool raw_colour) {
  VgaRecording r;
  r.colour_topic = raw_colour ? "/camera/color/image_raw" : "/camera/color/image_raw/compressed";
  bag.Topic(1, r.colour_topic,
            raw_colour ? "sensor_msgs/msg/Image" : "sensor_msgs/msg/CompressedImage");
  bag.Topic(2, "/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image");
  bag.Topic(3, "/camera/color/camera_info", "sensor_msgs/msg/CameraInfo");
  bag.Topic(4, "/tf", "tf2_msgs/msg/TFMessage");
  bag.Topic(5, "/tf_static", "tf2_msgs/msg/TFMessage");
  const Eigen::Quaterniond optical(0.5, -0.5, 0.5, -0.5);
  bag.Write(5, kT0, Tf(kT0, "base_link", "camera_optical", {0.1, 0, 1.0}, optical));
  sensor_msgs::msg::CameraInfo info;
  info.header(RosHeaderAt(kT0, "camera_optical"));
  info.width(640);
  info.height(480);
  info.k({615, 0, 320, 0, 615, 240, 0, 0, 1});
  bag.Write(3, kT0, bridge::SerializeRos<sensor_msgs::msg::CameraInfoPubSubType>(info));
  // A textured scene with sensor noise, so that a JPEG is as large as a real camera's.
  std::mt19937 rng(7);
  cv::Mat base(480, 640, CV_8UC3);
  cv::randu(base, 0, 255);
  cv::GaussianBlur(base, base, cv::Size(0, 0), 3);
  const int64_t duration = static_cast<int64_t>(seconds * 1e9);
  // /tf at 100 Hz, written up to each frame's time: the file is in log-time order, as a
  // recorder writes what it receives.
  int64_t next_tf = 0;
  auto tf_until = [&](int64_t until) {
    for (; next_tf <= std::min(until, duration); next_tf += 10 * kMs) {
      const double x = 0.5 * static_cast<double>(next_tf) * 1e-9;
      bag.Write(4, kT0 + next_tf,
                Tf(kT0 + next_tf, "map", "base_link", {x, 0, 0}, Eigen::Quaterniond::Identity()));
    }
  };
  std::vector<uint8_t> jpeg;
  std::vector<uint8_t> depth_data(640 * 2 * 480);
  for (int64_t t = 0; t + 33 * kMs <= duration; t += 33'333'333) {
    tf_until(t + 2 * kMs);
    cv::Mat frame = base.clone();
    cv::Mat noise(480, 640, CV_8UC3);
    cv::randn(noise, 0, 6);
    frame += noise;
    if (raw_colour) {
      sensor_msgs::msg::Image colour;
      colour.header(RosHeaderAt(kT0 + t, "camera_optical"));
      colour.width(640);
      colour.height(480);
      colour.encoding("bgr8");
      colour.step(640 * 3);
      colour.data(std::vector<uint8_t>(frame.data, frame.data + frame.total() * 3));
      bag.Write(1, kT0 + t + 2 * kMs,
                bridge::SerializeRos<sensor_msgs::msg::ImagePubSubType>(colour));
    } else {
      cv::imencode(".jpg", frame, jpeg, {cv::IMWRITE_JPEG_QUALITY, 90});
      sensor_msgs::msg::CompressedImage colour;
      colour.header(RosHeaderAt(kT0 + t, "camera_optical"));
      colour.format("rgb8; jpeg compressed bgr8");
      colour.data(jpeg);
      bag.Write(1, kT0 + t + 2 * kMs,
                bridge::SerializeRos<sensor_msgs::msg::CompressedImagePubSubType>(colour));
    }
    // A floor and a wall as a depth camera sees them, with a few millimetres of noise.
    for (int y = 0; y < 480; ++y) {
      for (int x = 0; x < 640; ++x) {
        const int plane = y > 300 ? 4000 - 8 * (y - 300) : 3000 + 2 * x;
        const auto mm = static_cast<uint16_t>(plane + static_cast<int>(rng() % 7));
        const size_t i = 2 * (static_cast<size_t>(y) * 640 + static_cast<size_t>(x));
        depth_data[i] = static_cast<uint8_t>(mm & 0xFF);
        depth_data[i + 1] = static_cast<uint8_t>(mm >> 8);
      }
    }
    sensor_msgs::msg::Image depth;
    depth.header(RosHeaderAt(kT0 + t, "camera_optical"));
    depth.width(640);
    depth.height(480);
    depth.encoding("16UC1");
    depth.step(1280);
    depth.data(depth_data);
    bag.Write(2, kT0 + t + 3 * kMs, bridge::SerializeRos<sensor_msgs::msg::ImagePubSubType>(depth));
    ++r.frames;
  }
  tf_until(duration);
  r.bytes = bag.bytes();
  return r;
}

}  // namespace himm::bench
