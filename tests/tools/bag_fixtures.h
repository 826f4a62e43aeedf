#pragma once

// rosbag2 recordings the tests write themselves: SQLite bags laid out as rosbag2 writes
// them, and a recording of a moving RGB-D camera with its transforms.

#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "himm/bridge/mcap.h"

namespace himm::testing {

struct BagRecord {
  int64_t topic_id;
  int64_t stamp_ns;
  std::vector<uint8_t> data;
};

using BagTopics = std::vector<std::tuple<int, std::string, std::string>>;  // id, name, type

// Message definitions by type (ros2msg text), as a bag stores them.
using BagDefinitions = std::map<std::string, std::string>;

// A .db3 with `topics` (id, name, type; all cdr) and `records`: rosbag2's schema 3 (its
// schema, metadata, topics with QoS profiles, messages) unless `old`, schema 1; with
// `definitions`, schema 4's message_definitions table holding them.
void WriteDb3(const std::string& file, const BagTopics& topics,
              const std::vector<BagRecord>& records, bool old = false,
              const BagDefinitions& definitions = {});

// An .mcap as rosbag2's MCAP storage writes it (profile ros2, a ros2msg schema per type:
// `definitions`' or else the IDL's, cdr messages), through himm's writer; unless `close`,
// left as a killed recorder leaves it.
void WriteMcap(const std::string& file, const BagTopics& topics,
               const std::vector<BagRecord>& records, const bridge::mcap::WriterOptions& options,
               bool close = true, const BagDefinitions& definitions = {});

inline constexpr int64_t kRecordingStart = 1'800'000'000'000'000'000;

// 2 s as a RealSense driver and a localisation stack record them: /tf_static for the camera
// mount (base_link -> camera_optical, 0.1 m ahead and 1 m up, REP 103 optical axes), /tf at
// 50 Hz from a base moving along x at 0.5 m/s (map -> base_link), camera_info (64 x 48,
// f 50), JPEG colour on `colour_topic` and aligned 16-bit depth at 10 Hz, and on /detections
// a detector's chair (a 16x12 box centred at 20, 30) on each colour image, 40 ms after it.
// With `speed_mps` 0 the base stands still.
struct Recording {
  BagTopics topics;
  std::vector<BagRecord> records;
};
Recording MovingCamera(const std::string& colour_topic = "/camera/color/image_raw",
                       double speed_mps = 0.5);

void WriteRecordingDb3(const std::string& file,
                       const std::string& colour_topic = "/camera/color/image_raw",
                       const BagDefinitions& definitions = {});
void WriteRecordingMcap(const std::string& file, const bridge::mcap::WriterOptions& options = {},
                        const BagDefinitions& definitions = {});

// The top-level records of an MCAP file (opcode, offset), walked by the format's rules:
// magic at both ends, each record's length within the file; a failure of the test when not.
std::vector<std::pair<uint8_t, uint64_t>> McapRecords(const std::vector<uint8_t>& file);
std::vector<uint8_t> ReadBytes(const std::string& file);

}  // namespace himm::testing
