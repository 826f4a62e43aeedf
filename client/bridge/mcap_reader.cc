#include <fcntl.h>
#include <libdeflate.h>
#include <lz4frame.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <map>
#include <optional>

#include "himm/bridge/mcap.h"
#include "himm/bridge/mcap_records.h"

namespace himm::bridge::mcap {

namespace {

constexpr size_t kFooterRecord = kRecordPrefix + 20;
// What a chunk record holds besides its records: times, sizes, CRC, a compression name.
constexpr uint64_t kChunkFields = 8 + 8 + 8 + 4 + 4 + 64 + 8;
constexpr uint64_t kMessageFields = 2 + 4 + 8 + 8;

struct ChannelDecl {
  uint16_t schema = 0;
  std::string topic, encoding;
  bool operator==(const ChannelDecl&) const = default;
};

struct SchemaDecl {
  std::string name, encoding, data;
  bool operator==(const SchemaDecl&) const = default;
};

// One message as the file holds it; `data` is valid until the next call to Next.
struct RawMessage {
  uint16_t channel = 0;
  uint64_t log_time = 0;
  std::span<const uint8_t> data;
  uint64_t offset = 0;  // of its record in the file, or of its chunk
};

// One MCAP file, read front to back.
class McapFile {
 public:
  McapFile(std::string path, const BagOptions& options)
      : path_(std::move(path)), options_(options) {}
  McapFile(const McapFile&) = delete;
  McapFile& operator=(const McapFile&) = delete;
  ~McapFile() {
    if (fd_ >= 0) ::close(fd_);
  }

  // Checks the magic and finds the footer, if the file was finished.
  Status Open() {
    fd_ = ::open(path_.c_str(), O_RDONLY | O_CLOEXEC);
    struct stat st {};
    if (fd_ < 0 || ::fstat(fd_, &st) != 0) {
      return Status::InvalidArgument("bag file " + path_ +
                                     " cannot be read: " + std::strerror(errno));
    }
    size_ = static_cast<uint64_t>(st.st_size);
    std::array<uint8_t, kMagic.size()> magic{};
    if (size_ < magic.size() || !ReadAt(0, magic.size(), magic.data()).ok() || magic != kMagic) {
      return Status::InvalidArgument("bag file " + path_ +
                                     " does not start with MCAP's magic: not an MCAP file");
    }
    pos_ = magic.size();
    crc_ = static_cast<uint32_t>(libdeflate_crc32(0, magic.data(), magic.size()));
    if (size_ >= 2 * magic.size() + kFooterRecord) {
      std::array<uint8_t, kFooterRecord + kMagic.size()> tail{};
      HIMM_RETURN_IF_ERROR(ReadAt(size_ - tail.size(), tail.size(), tail.data()));
      RecordReader r(tail);
      uint8_t op = 0;
      uint64_t length = 0;
      r.U8(&op);
      r.U64(&length);
      finished_ = op == static_cast<uint8_t>(Op::kFooter) && length == 20 &&
                  std::equal(kMagic.begin(), kMagic.end(), tail.end() - kMagic.size());
      if (finished_) {
        r.U64(&summary_start_);
        r.U64(&summary_offset_start_);
        r.U32(&summary_crc_);
        footer_at_ = size_ - tail.size();
      }
    }
    return Status::Ok();
  }

  // Each channel's message count from the summary's Statistics record: false when the file
  // has no summary that lists them (then the caller counts by reading the file).
  Result<bool> ReadSummary(std::map<uint16_t, uint64_t>* counts) {
    if (!finished_ || summary_start_ == 0) return false;
    if (summary_start_ < kMagic.size() || summary_start_ > footer_at_ ||
        footer_at_ - summary_start_ > options_.max_chunk_bytes) {
      return Bad(footer_at_, "the footer puts the summary at byte " +
                                 std::to_string(summary_start_) + ", outside the file's bounds");
    }
    // The CRC covers the summary, the summary offsets and the footer up to the CRC itself.
    std::vector<uint8_t> bytes(footer_at_ - summary_start_ + kRecordPrefix + 16);
    HIMM_RETURN_IF_ERROR(ReadAt(summary_start_, bytes.size(), bytes.data()));
    const auto crc = static_cast<uint32_t>(libdeflate_crc32(0, bytes.data(), bytes.size()));
    if (summary_crc_ != 0 && crc != summary_crc_) {
      return Bad(summary_start_, "the summary's CRC is " + std::to_string(crc) +
                                     ", the footer says " + std::to_string(summary_crc_));
    }
    const uint64_t end = summary_offset_start_ >= summary_start_ &&
                                 summary_offset_start_ <= footer_at_ && summary_offset_start_ != 0
                             ? summary_offset_start_
                             : footer_at_;
    RecordReader all(std::span<const uint8_t>(bytes).first(end - summary_start_));
    bool have_counts = false;
    while (!all.empty()) {
      const uint64_t at = summary_start_ + all.offset();
      uint8_t op = 0;
      std::span<const uint8_t> content;
      if (!all.Record(&op, &content)) return Bad(at, "a summary record runs past the summary");
      if (op == static_cast<uint8_t>(Op::kSchema) || op == static_cast<uint8_t>(Op::kChannel)) {
        HIMM_RETURN_IF_ERROR(Declare(op, content, at));
      } else if (op == static_cast<uint8_t>(Op::kStatistics)) {
        HIMM_ASSIGN_OR_RETURN(have_counts, Statistics(content, at, counts));
      }
    }
    for (const auto& [channel, n] : *counts) {
      if (!channels_.contains(channel)) {
        return Bad(summary_start_, "the statistics count channel " + std::to_string(channel) +
                                       ", which the summary does not declare");
      }
    }
    return have_counts;
  }

  // The next message in the file's order (a chunk's messages by log time): true and `*out`
  // filled; false at the data section's end, or where an unfinished file stops.
  Result<bool> Next(RawMessage* out) {
    while (true) {
      if (next_entry_ < entries_.size()) {
        const Entry& e = entries_[next_entry_++];
        *out = {e.channel, e.log_time,
                std::span<const uint8_t>(chunk_).subspan(e.data_at, e.data_size), e.chunk_at};
        return true;
      }
      if (done_) return false;
      HIMM_ASSIGN_OR_RETURN(bool message, Step(out));
      if (message) return true;
    }
  }

  const std::map<uint16_t, ChannelDecl>& channels() const { return channels_; }
  const std::map<uint16_t, SchemaDecl>& schemas() const { return schemas_; }
  const std::string& cut_short() const { return cut_short_; }
  const std::string& path() const { return path_; }

  Status Bad(uint64_t at, const std::string& what) const {
    return Status::InvalidArgument("bag file " + path_ + ": " + what + " (record at byte " +
                                   std::to_string(at) + ")");
  }

 private:
  struct Entry {
    uint64_t log_time;
    uint16_t channel;
    size_t data_at, data_size;
    uint64_t chunk_at;
  };

  Status ReadAt(uint64_t at, size_t n, uint8_t* out) const {
    size_t done = 0;
    while (done < n) {
      const ssize_t got = ::pread(fd_, out + done, n - done, static_cast<off_t>(at + done));
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) {
        return Status::InvalidArgument("bag file " + path_ + " cannot be read at byte " +
                                       std::to_string(at + done) + ": " +
                                       (got < 0 ? std::strerror(errno) : "end of file"));
      }
      done += static_cast<size_t>(got);
    }
    return Status::Ok();
  }

  // Reads `n` bytes at the read position into `buf`, adding them to the data section's CRC.
  Status Consume(uint64_t n, std::vector<uint8_t>* buf) {
    buf->resize(static_cast<size_t>(n));
    HIMM_RETURN_IF_ERROR(ReadAt(pos_, buf->size(), buf->data()));
    crc_ = static_cast<uint32_t>(libdeflate_crc32(crc_, buf->data(), buf->size()));
    pos_ += n;
    return Status::Ok();
  }

  // Where the records stop short of the file's end: an error in a finished file; in an
  // unfinished one, the end of what can be read.
  Result<bool> StopShort(uint64_t at, const std::string& what) {
    if (finished_) return Bad(at, what);
    done_ = true;
    cut_short_ = path_ + " was never finished (no footer): read up to byte " + std::to_string(at) +
                 " of " + std::to_string(size_) + ", then " + what;
    return false;
  }

  // Reads one record of the data section; true when it was a message outside any chunk.
  Result<bool> Step(RawMessage* out) {
    const uint64_t at = pos_;
    if (size_ - pos_ < kRecordPrefix) {
      return StopShort(
          at, size_ == pos_ ? "after its last whole record" : "a record whose header is cut off");
    }
    crc_before_record_ = crc_;
    std::vector<uint8_t> prefix;
    HIMM_RETURN_IF_ERROR(Consume(kRecordPrefix, &prefix));
    RecordReader p(prefix);
    uint8_t op = 0;
    uint64_t length = 0;
    p.U8(&op);
    p.U64(&length);
    if (op == 0 && !finished_) return StopShort(at, "zeros where records should be");
    if (length > size_ - pos_) {
      return StopShort(
          at, "a record of " + std::to_string(length) + " bytes that runs past the file's end");
    }
    if (at == kMagic.size() && op != static_cast<uint8_t>(Op::kHeader)) {
      return Bad(at, "the first record is not a Header");
    }
    switch (static_cast<Op>(op)) {
      case Op::kDataEnd:
      case Op::kFooter:
        return EndOfData(op, length, at);
      case Op::kChunk:
        HIMM_RETURN_IF_ERROR(ReadChunk(length, at));
        return false;
      case Op::kMessage:
      case Op::kSchema:
      case Op::kChannel: {
        if (length > options_.max_message_bytes + kMessageFields) {
          return Bad(at, "a record of " + std::to_string(length) + " bytes, over the bound of " +
                             std::to_string(options_.max_message_bytes));
        }
        HIMM_RETURN_IF_ERROR(Consume(length, &record_));
        if (op != static_cast<uint8_t>(Op::kMessage)) {
          HIMM_RETURN_IF_ERROR(Declare(op, record_, at));
          return false;
        }
        HIMM_RETURN_IF_ERROR(ParseMessage(record_, at, std::nullopt, out));
        out->offset = at;
        return true;
      }
      default:
        // Indexes, attachments, metadata and records of later versions or extensions are
        // not needed to read the messages: skipped, still counted in the CRC.
        while (length > 0) {
          const uint64_t piece = std::min<uint64_t>(length, 1u << 20);
          HIMM_RETURN_IF_ERROR(Consume(piece, &record_));
          length -= piece;
        }
        return false;
    }
  }

  Result<bool> EndOfData(uint8_t op, uint64_t length, uint64_t at) {
    done_ = true;
    if (op != static_cast<uint8_t>(Op::kDataEnd)) return false;
    if (length < 4) return Bad(at, "a Data End record of " + std::to_string(length) + " bytes");
    std::vector<uint8_t> content;
    HIMM_RETURN_IF_ERROR(Consume(length, &content));
    RecordReader r(content);
    uint32_t declared = 0;
    r.U32(&declared);
    // The data section's CRC covers every byte before the Data End record, the magic on.
    if (declared != 0 && declared != crc_before_record_) {
      return Bad(at, "the data section's CRC is " + std::to_string(crc_before_record_) +
                         ", its Data End record says " + std::to_string(declared));
    }
    return false;
  }

  Status ReadChunk(uint64_t length, uint64_t at) {
    if (length > options_.max_chunk_bytes + kChunkFields) {
      return Bad(at, "a chunk of " + std::to_string(length) + " bytes, over the bound of " +
                         std::to_string(options_.max_chunk_bytes));
    }
    HIMM_RETURN_IF_ERROR(Consume(length, &record_));
    RecordReader r(record_);
    uint64_t start = 0, end = 0, size = 0, packed_size = 0;
    uint32_t crc = 0;
    std::string compression;
    std::span<const uint8_t> packed;
    if (!r.U64(&start) || !r.U64(&end) || !r.U64(&size) || !r.U32(&crc) ||
        !r.String(&compression) || !r.U64(&packed_size) || !r.Take(packed_size, &packed)) {
      return Bad(at, "a chunk whose fields run past its record");
    }
    if (size > options_.max_chunk_bytes) {
      return Bad(at, "a chunk that declares " + std::to_string(size) +
                         " bytes uncompressed, over the bound of " +
                         std::to_string(options_.max_chunk_bytes));
    }
    HIMM_RETURN_IF_ERROR(Decompress(compression, packed, size, at));
    if (crc != 0) {
      const auto got = static_cast<uint32_t>(libdeflate_crc32(0, chunk_.data(), chunk_.size()));
      if (got != crc) {
        return Bad(at, "the chunk's records have CRC " + std::to_string(got) + ", the chunk says " +
                           std::to_string(crc));
      }
    }
    return IndexChunk(at);
  }

  Status Decompress(const std::string& compression, std::span<const uint8_t> in, uint64_t size,
                    uint64_t at) {
    chunk_.resize(static_cast<size_t>(size));
    if (compression.empty()) {
      if (in.size() != size) {
        return Bad(at, "an uncompressed chunk of " + std::to_string(in.size()) +
                           " bytes that declares " + std::to_string(size));
      }
      std::copy(in.begin(), in.end(), chunk_.begin());
      return Status::Ok();
    }
    if (compression == "zstd") {
      const size_t n = ZSTD_decompress(chunk_.data(), chunk_.size(), in.data(), in.size());
      if (ZSTD_isError(n)) {
        return Bad(at, std::string("a zstd chunk that does not decompress into the ") +
                           std::to_string(size) + " bytes it declares: " + ZSTD_getErrorName(n));
      }
      if (n != size) {
        return Bad(at, "a zstd chunk of " + std::to_string(n) + " bytes that declares " +
                           std::to_string(size));
      }
      return Status::Ok();
    }
    if (compression == "lz4") return DecompressLz4(in, size, at);
    return Bad(at, "a chunk compressed with '" + compression +
                       "', which himm does not read (lz4, zstd or none)");
  }

  Status DecompressLz4(std::span<const uint8_t> in, uint64_t size, uint64_t at) {
    LZ4F_dctx* ctx = nullptr;
    if (LZ4F_isError(LZ4F_createDecompressionContext(&ctx, LZ4F_VERSION))) {
      return Status::Internal("lz4: no decompression context");
    }
    size_t in_at = 0, out_at = 0;
    std::string error;
    // Until every frame of the input has ended; a step that neither takes input nor gives
    // output means the output is full (a frame decompressing past the declared size) or
    // the input ends inside a frame.
    size_t hint = 1;
    while (in_at < in.size() || hint != 0) {
      size_t in_n = in.size() - in_at, out_n = chunk_.size() - out_at;
      hint =
          LZ4F_decompress(ctx, chunk_.data() + out_at, &out_n, in.data() + in_at, &in_n, nullptr);
      if (LZ4F_isError(hint)) {
        error = std::string("an lz4 chunk that does not decompress: ") + LZ4F_getErrorName(hint);
        break;
      }
      in_at += in_n;
      out_at += out_n;
      if (in_n == 0 && out_n == 0 && hint != 0) {
        error = out_at == chunk_.size() ? "an lz4 chunk that decompresses to more than the " +
                                              std::to_string(size) + " bytes it declares"
                                        : "an lz4 chunk whose last frame is cut off";
        break;
      }
    }
    LZ4F_freeDecompressionContext(ctx);
    if (error.empty() && out_at != size) {
      error = "an lz4 chunk of " + std::to_string(out_at) + " bytes that declares " +
              std::to_string(size);
    }
    return error.empty() ? Status::Ok() : Bad(at, error);
  }

  // Takes the decompressed chunk's records: declarations now, messages into entries_ in
  // log-time order (stable, so equal times keep the file's order).
  Status IndexChunk(uint64_t at) {
    entries_.clear();
    next_entry_ = 0;
    RecordReader r(chunk_);
    while (!r.empty()) {
      const size_t inner = r.offset();
      uint8_t op = 0;
      std::span<const uint8_t> content;
      if (!r.Record(&op, &content)) {
        return Bad(
            at, "the chunk's record at its byte " + std::to_string(inner) + " runs past the chunk");
      }
      if (op == static_cast<uint8_t>(Op::kSchema) || op == static_cast<uint8_t>(Op::kChannel)) {
        HIMM_RETURN_IF_ERROR(Declare(op, content, at));
      } else if (op == static_cast<uint8_t>(Op::kMessage)) {
        RawMessage m;
        HIMM_RETURN_IF_ERROR(ParseMessage(content, at, inner, &m));
        entries_.push_back({m.log_time, m.channel,
                            static_cast<size_t>(m.data.data() - chunk_.data()), m.data.size(), at});
      } else if (op == static_cast<uint8_t>(Op::kChunk)) {
        return Bad(at, "a chunk inside a chunk");
      }
    }
    std::stable_sort(entries_.begin(), entries_.end(),
                     [](const Entry& a, const Entry& b) { return a.log_time < b.log_time; });
    return Status::Ok();
  }

  // A Message record at `at`, or at the chunk's byte `inner` of the chunk at `at`.
  Status ParseMessage(std::span<const uint8_t> content, uint64_t at, std::optional<size_t> inner,
                      RawMessage* out) const {
    RecordReader r(content);
    uint32_t sequence = 0;
    uint64_t publish = 0;
    const std::string where =
        inner ? " (the chunk's byte " + std::to_string(*inner) + ")" : std::string();
    if (!r.U16(&out->channel) || !r.U32(&sequence) || !r.U64(&out->log_time) || !r.U64(&publish)) {
      return Bad(at, "a message record too short for its fields" + where);
    }
    if (!channels_.contains(out->channel)) {
      return Bad(at, "a message" + where + " on channel " + std::to_string(out->channel) +
                         ", which no Channel record before it declares");
    }
    if (out->log_time > static_cast<uint64_t>(std::numeric_limits<int64_t>::max())) {
      return Bad(at, "a message" + where + " logged at " + std::to_string(out->log_time) +
                         " ns, past 2262");
    }
    out->data = r.Rest();
    if (out->data.size() > options_.max_message_bytes) {
      return Bad(at, "a message" + where + " of " + std::to_string(out->data.size()) +
                         " bytes on " + channels_.at(out->channel).topic + ", over the bound of " +
                         std::to_string(options_.max_message_bytes));
    }
    return Status::Ok();
  }

  // A Schema or Channel record: the first declaration of an id holds; another must match it.
  Status Declare(uint8_t op, std::span<const uint8_t> content, uint64_t at) {
    RecordReader r(content);
    uint16_t id = 0;
    if (op == static_cast<uint8_t>(Op::kSchema)) {
      SchemaDecl s;
      if (!r.U16(&id) || !r.String(&s.name) || !r.String(&s.encoding) || !r.String(&s.data)) {
        return Bad(at, "a Schema record too short for its fields");
      }
      if (id == 0) return Status::Ok();  // invalid by the format; readers ignore it
      auto [it, added] = schemas_.emplace(id, s);
      if (!added && it->second != s) {
        return Bad(at, "schema " + std::to_string(id) + " declared again as " + s.name +
                           ", first as " + it->second.name);
      }
      return Status::Ok();
    }
    ChannelDecl c;
    std::span<const uint8_t> metadata;
    if (!r.U16(&id) || !r.U16(&c.schema) || !r.String(&c.topic) || !r.String(&c.encoding) ||
        !r.Prefixed(&metadata)) {
      return Bad(at, "a Channel record too short for its fields");
    }
    if (c.schema != 0 && !schemas_.contains(c.schema)) {
      return Bad(at, "channel " + c.topic + " names schema " + std::to_string(c.schema) +
                         ", which no Schema record before it declares");
    }
    auto [it, added] = channels_.emplace(id, c);
    if (!added && it->second != c) {
      return Bad(at, "channel " + std::to_string(id) + " declared again as " + c.topic +
                         ", first as " + it->second.topic);
    }
    return Status::Ok();
  }

  Result<bool> Statistics(std::span<const uint8_t> content, uint64_t at,
                          std::map<uint16_t, uint64_t>* counts) const {
    RecordReader r(content);
    uint64_t skip64 = 0;
    uint32_t skip32 = 0;
    uint16_t skip16 = 0;
    std::span<const uint8_t> map;
    if (!r.U64(&skip64) || !r.U16(&skip16) || !r.U32(&skip32) || !r.U32(&skip32) ||
        !r.U32(&skip32) || !r.U32(&skip32) || !r.U64(&skip64) || !r.U64(&skip64) ||
        !r.Prefixed(&map)) {
      return Bad(at, "a Statistics record too short for its fields");
    }
    RecordReader m(map);
    while (!m.empty()) {
      uint16_t channel = 0;
      uint64_t n = 0;
      if (!m.U16(&channel) || !m.U64(&n)) return Bad(at, "a Statistics record's counts are cut");
      (*counts)[channel] = n;
    }
    return !counts->empty();
  }

  std::string path_;
  BagOptions options_;
  int fd_ = -1;
  uint64_t size_ = 0, pos_ = 0;
  bool finished_ = false, done_ = false;
  uint64_t footer_at_ = 0, summary_start_ = 0, summary_offset_start_ = 0;
  uint32_t summary_crc_ = 0;
  uint32_t crc_ = 0;  // of the data section read so far
  uint32_t crc_before_record_ = 0;
  std::map<uint16_t, SchemaDecl> schemas_;
  std::map<uint16_t, ChannelDecl> channels_;
  std::vector<uint8_t> record_, chunk_;
  std::vector<Entry> entries_;
  size_t next_entry_ = 0;
  std::string cut_short_;
};

// A bag of MCAP files, read in order: the topics of every file (from each summary, or by
// reading the file when it has none) before the first message.
class McapBag final : public BagReader {
 public:
  McapBag(std::vector<std::string> files, BagOptions options)
      : files_(std::move(files)), options_(options) {}

  Status Open() {
    for (const std::string& path : files_) {
      McapFile file(path, options_);
      HIMM_RETURN_IF_ERROR(file.Open());
      std::map<uint16_t, uint64_t> counts;
      HIMM_ASSIGN_OR_RETURN(bool summarised, file.ReadSummary(&counts));
      if (!summarised) {
        counts.clear();
        RawMessage m;
        while (true) {
          HIMM_ASSIGN_OR_RETURN(bool more, file.Next(&m));
          if (!more) break;
          ++counts[m.channel];
        }
      }
      for (const auto& [id, channel] : file.channels()) {
        const size_t topic = TopicOf(file, channel);
        topics_[topic].message_count += counts.contains(id) ? counts.at(id) : 0;
      }
    }
    return Status::Ok();
  }

  const std::vector<BagTopic>& topics() const override { return topics_; }
  const std::vector<std::string>& files() const override { return files_; }
  std::string cut_short() const override { return cut_short_; }
  void Rewind() override {
    current_.reset();
    next_file_ = 0;
    cut_short_.clear();
  }

  Result<bool> Next(BagMessage* out) override {
    while (true) {
      if (!current_) {
        if (next_file_ == files_.size()) return false;
        current_ = std::make_unique<McapFile>(files_[next_file_++], options_);
        HIMM_RETURN_IF_ERROR(current_->Open());
        ids_.clear();
      }
      RawMessage m;
      HIMM_ASSIGN_OR_RETURN(bool more, current_->Next(&m));
      if (!more) {
        if (!current_->cut_short().empty()) {
          cut_short_ += (cut_short_.empty() ? "" : "; ") + current_->cut_short();
        }
        current_.reset();
        continue;
      }
      auto id = ids_.find(m.channel);
      if (id == ids_.end()) {
        const ChannelDecl& channel = current_->channels().at(m.channel);
        const size_t before = topics_.size();
        const size_t topic = TopicOf(*current_, channel);
        if (topics_.size() != before) {
          return current_->Bad(m.offset,
                               "channel " + channel.topic + " is missing from the file's summary");
        }
        id = ids_.emplace(m.channel, topic).first;
      }
      out->topic = id->second;
      out->stamp_ns = static_cast<int64_t>(m.log_time);
      out->data.assign(m.data.begin(), m.data.end());
      return true;
    }
  }

 private:
  // The bag's topic for a channel of `file`, added when new; rosbag2 names the type by the
  // schema (sensor_msgs/msg/Image) and the serialization by the message encoding (cdr).
  size_t TopicOf(const McapFile& file, const ChannelDecl& channel) {
    std::string type, definition;
    if (auto s = file.schemas().find(channel.schema); s != file.schemas().end()) {
      type = s->second.name;
      if (s->second.encoding == "ros2msg") definition = s->second.data;
    }
    if (auto known = FindTopic(topics_, channel.topic, type)) return *known;
    topics_.push_back({channel.topic, type, channel.encoding, 0, std::move(definition)});
    return topics_.size() - 1;
  }

  std::vector<std::string> files_;
  BagOptions options_;
  std::vector<BagTopic> topics_;
  size_t next_file_ = 0;
  std::unique_ptr<McapFile> current_;
  std::map<uint16_t, size_t> ids_;  // the current file's channels
  std::string cut_short_;
};

}  // namespace

Result<std::unique_ptr<BagReader>> OpenFiles(std::vector<std::string> files,
                                             const BagOptions& options) {
  auto bag = std::make_unique<McapBag>(std::move(files), options);
  HIMM_RETURN_IF_ERROR(bag->Open());
  return std::unique_ptr<BagReader>(std::move(bag));
}

}  // namespace himm::bridge::mcap
