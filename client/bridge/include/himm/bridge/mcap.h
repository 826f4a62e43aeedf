#pragma once

// MCAP, the storage rosbag2 records into by default from ROS 2 Iron on: himm's writer of it
// (himmctl export, the tests' recordings) and its reader (behind OpenBag, bag.h), both from
// the format's specification.
//
// A file is the magic, a Header record, the data section (Schema, Channel and Message
// records, or Chunks of them, each chunk followed by its Message Index records), a Data End
// record, an optional summary (Schema, Channel, Statistics, Chunk Index records grouped by
// opcode, then Summary Offset records) and the Footer, then the magic again. Every record is
// an opcode byte, a little-endian uint64 content length and the content.
//
// The reader trusts no byte of a file: every length is checked against the file and against
// the bounds of BagOptions before anything is allocated, chunks decompress into exactly the
// size they declare or are refused, every CRC a file carries is checked (chunks', the data
// section's, the summary's), and a file without its footer (the recorder was killed) is read
// up to its last whole record, saying where it stopped.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "himm/bridge/bag.h"
#include "himm/common/status.h"

namespace himm::bridge::mcap {

inline constexpr std::array<uint8_t, 8> kMagic = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum class Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

// A record's opcode byte and content length.
inline constexpr size_t kRecordPrefix = 9;

enum class Compression { kNone, kLz4, kZstd };

// As a chunk names it: "", "lz4" (the LZ4 frame format) or "zstd".
std::string_view CompressionName(Compression c);
// From a command line: "none", "lz4" or "zstd".
Result<Compression> ParseCompression(std::string_view name);

struct WriterOptions {
  Compression compression = Compression::kZstd;
  size_t chunk_bytes = 1u << 20;  // a chunk is closed once its records pass this size
  std::string profile = "ros2";
  std::string library = "himm";
};

// Writes one MCAP file: chunked, each chunk with its CRC and message indexes, and on Close
// the Data End record with the data section's CRC, the summary (schemas, channels,
// statistics, chunk indexes), summary offsets and the footer with the summary's CRC. A
// writer destroyed without Close leaves the file as a recorder killed mid-recording does:
// the chunks written so far and no footer.
class Writer {
 public:
  static Result<std::unique_ptr<Writer>> Create(const std::string& path,
                                                const WriterOptions& options = {});
  virtual ~Writer() = default;

  // A schema (for ROS 2: name "sensor_msgs/msg/Image", encoding "ros2msg", the definition);
  // its id, from 1.
  virtual uint16_t AddSchema(const std::string& name, const std::string& encoding,
                             const std::string& data) = 0;
  // A channel on `topic` whose messages follow `schema` (0: none); its id, from 1.
  virtual uint16_t AddChannel(const std::string& topic, const std::string& message_encoding,
                              uint16_t schema,
                              const std::map<std::string, std::string>& metadata = {}) = 0;
  // One message; its publish time is its log time. FAILED_PRECONDITION once closed.
  virtual Status Write(uint16_t channel, uint64_t log_time_ns, std::span<const uint8_t> data) = 0;
  // Finishes the file; an error when it could not be written whole (or was closed before).
  virtual Status Close() = 0;

  // The messages written so far: in all, per channel (index: id - 1), their log times' span.
  struct Stats {
    uint64_t messages = 0;
    uint64_t first_ns = 0, last_ns = 0;
    std::vector<uint64_t> channel_messages;
  };
  virtual Stats stats() const = 0;
};

// Reads the MCAP files of one bag in order (bag.h's contract); OpenBag calls it for MCAP
// storage.
Result<std::unique_ptr<BagReader>> OpenFiles(std::vector<std::string> files,
                                             const BagOptions& options);

}  // namespace himm::bridge::mcap
