#pragma once

// The benchmarks' ROS 2 recording: a robot moving at 0.5 m/s for `seconds`, its camera at
// 30 fps VGA — colour as JPEG (CompressedImage, image_transport's compressed topic) or raw
// rgb8 (Image, what a driver publishes on image_raw) — with aligned 16-bit depth, /tf at
// 100 Hz, /tf_static and camera_info; written to a rosbag2 bag (SQLite or MCAP).

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "himm/bridge/mcap.h"

namespace himm::bench {

// Where the recording goes: a topic declared by id, then its messages.
class BagSink {
 public:
  virtual ~BagSink() = default;
  virtual void Topic(int id, const std::string& name, const std::string& type) = 0;
  virtual void Write(int topic, int64_t stamp, const std::vector<uint8_t>& data) = 0;
  uint64_t bytes() const { return bytes_; }

 protected:
  uint64_t bytes_ = 0;
};

// An MCAP file (exits on failure: a bench has nothing to measure without it).
std::unique_ptr<BagSink> McapBag(const std::string& file, bridge::mcap::Compression compression);
// A SQLite bag file as rosbag2's schema 3 lays it out.
std::unique_ptr<BagSink> Db3Bag(const std::string& file);

// What a recording holds.
struct VgaRecording {
  int frames = 0;  // colour (and as many depth) frames
  uint64_t bytes = 0;
  std::string colour_topic;
};

VgaRecording WriteVgaRecording(BagSink& bag, double seconds, bool raw_colour = false);

}  // namespace himm::bench
