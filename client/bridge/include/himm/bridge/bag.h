#pragma once

// Reading a rosbag2 recording: a bag directory (its metadata.yaml names the storage and the
// files, read in order) or a single storage file. SQLite storage (.db3, every schema version
// rosbag2 has written: the topics and messages tables are read by column name) is read with
// SQLite, read-only; MCAP storage (.mcap) by himm's own reader (mcap.h).
//
// Every byte of a bag is untrusted: a message over the size bound, a message of a topic the
// file does not declare, or a file that is no bag is an error naming the file, the topic and
// the message, and nothing is read past it.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "himm/common/status.h"

namespace himm::bridge {

struct BagTopic {
  std::string name;                  // "/camera/color/image_raw"
  std::string type;                  // "sensor_msgs/msg/Image"
  std::string serialization_format;  // "cdr"
  uint64_t message_count = 0;        // in the files read so far (all of them once at the end)
  // The type's ROS 2 definition (ros2msg text) when the bag stores it: MCAP schemas, and
  // SQLite bags from schema 4 (Iron) on.
  std::string definition;
};

struct BagMessage {
  size_t topic = 0;           // index into BagReader::topics()
  int64_t stamp_ns = 0;       // the recording time rosbag2 gave it
  std::vector<uint8_t> data;  // the serialized message, encapsulation header first
};

struct BagOptions {
  size_t max_message_bytes = 64u << 20;  // larger messages are refused
  size_t max_chunk_bytes = 256u << 20;   // MCAP: larger chunks (either size) and summaries too
};

class BagReader {
 public:
  virtual ~BagReader() = default;
  // The topics of every file, in the order first seen.
  virtual const std::vector<BagTopic>& topics() const = 0;
  // The next message in recording order (each file's messages by timestamp, the files in
  // the metadata's order): true and `*out` filled, false at the end, or why it cannot go on.
  virtual Result<bool> Next(BagMessage* out) = 0;
  // Starts the messages over from the first file's first; the topics stay as read.
  virtual void Rewind() = 0;
  // The files the bag consists of, in reading order.
  virtual const std::vector<std::string>& files() const = 0;
  // Once Next said false: empty when every file was read whole, else where a file that was
  // never finished (its recorder killed) stopped being readable and what was left unread.
  virtual std::string cut_short() const { return {}; }
};

// The index in `topics` of the topic `name` of `type`, if the bag has it.
std::optional<size_t> FindTopic(const std::vector<BagTopic>& topics, const std::string& name,
                                const std::string& type);

// Opens a bag directory, a .db3 or a .mcap file. NOT_FOUND when there is nothing at `path`;
// INVALID_ARGUMENT for a metadata.yaml or a file that is not a rosbag2 bag, with the reason.
Result<std::unique_ptr<BagReader>> OpenBag(const std::string& path, const BagOptions& options = {});

}  // namespace himm::bridge
