#include <libdeflate.h>
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <set>
#include <utility>

#include "himm/bridge/mcap.h"
#include "himm/bridge/mcap_records.h"

namespace himm::bridge::mcap {

std::string_view CompressionName(Compression c) {
  switch (c) {
    case Compression::kLz4:
      return "lz4";
    case Compression::kZstd:
      return "zstd";
    case Compression::kNone:
      break;
  }
  return "";
}

Result<Compression> ParseCompression(std::string_view name) {
  if (name == "none") return Compression::kNone;
  if (name == "lz4") return Compression::kLz4;
  if (name == "zstd") return Compression::kZstd;
  return Status::InvalidArgument("compression '" + std::string(name) +
                                 "' is none of none, lz4, zstd");
}

namespace {

struct SchemaInfo {
  uint16_t id;
  std::string name, encoding, data;
};

struct ChannelInfo {
  uint16_t id, schema;
  std::string topic, encoding;
  std::map<std::string, std::string> metadata;
  uint64_t messages = 0;
};

struct ChunkIndex {
  uint64_t start_time, end_time, offset, length;
  std::map<uint16_t, uint64_t> index_offsets;
  uint64_t index_length, compressed, uncompressed;
  Compression compression;
};

void PutSchema(RecordWriter& w, const SchemaInfo& s) {
  w.Record(Op::kSchema, [&] {
    w.U16(s.id);
    w.String(s.name);
    w.String(s.encoding);
    w.String(s.data);
  });
}

void PutChannel(RecordWriter& w, const ChannelInfo& c) {
  w.Record(Op::kChannel, [&] {
    w.U16(c.id);
    w.U16(c.schema);
    w.String(c.topic);
    w.String(c.encoding);
    w.Prefixed([&] {
      for (const auto& [k, v] : c.metadata) {
        w.String(k);
        w.String(v);
      }
    });
  });
}

Result<std::vector<uint8_t>> Compress(Compression c, const std::vector<uint8_t>& in) {
  std::vector<uint8_t> out;
  if (c == Compression::kZstd) {
    out.resize(ZSTD_compressBound(in.size()));
    const size_t n = ZSTD_compress(out.data(), out.size(), in.data(), in.size(), 3);
    if (ZSTD_isError(n)) return Status::Internal(std::string("zstd: ") + ZSTD_getErrorName(n));
    out.resize(n);
  } else if (c == Compression::kLz4) {
    LZ4F_preferences_t prefs{};
    prefs.frameInfo.contentSize = in.size();
    out.resize(LZ4F_compressFrameBound(in.size(), &prefs));
    const size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), &prefs);
    if (LZ4F_isError(n)) return Status::Internal(std::string("lz4: ") + LZ4F_getErrorName(n));
    out.resize(n);
  } else {
    out = in;
  }
  return out;
}

class FileWriter final : public Writer {
 public:
  FileWriter(std::FILE* f, std::string path, WriterOptions options)
      : file_(f), path_(std::move(path)), options_(std::move(options)) {}
  ~FileWriter() override {
    if (file_ != nullptr) std::fclose(file_);
  }

  Status Start() {
    std::vector<uint8_t> head(kMagic.begin(), kMagic.end());
    RecordWriter w(&head);
    w.Record(Op::kHeader, [&] {
      w.String(options_.profile);
      w.String(options_.library);
    });
    return Put(head);
  }

  uint16_t AddSchema(const std::string& name, const std::string& encoding,
                     const std::string& data) override {
    schemas_.push_back({static_cast<uint16_t>(schemas_.size() + 1), name, encoding, data});
    return schemas_.back().id;
  }

  uint16_t AddChannel(const std::string& topic, const std::string& message_encoding,
                      uint16_t schema,
                      const std::map<std::string, std::string>& metadata) override {
    channels_.push_back(
        {static_cast<uint16_t>(channels_.size() + 1), schema, topic, message_encoding, metadata});
    return channels_.back().id;
  }

  Status Write(uint16_t channel, uint64_t log_time_ns, std::span<const uint8_t> data) override {
    if (file_ == nullptr) return Closed();
    if (channel == 0 || channel > channels_.size()) {
      return Status::InvalidArgument("MCAP writer: no channel " + std::to_string(channel));
    }
    ChannelInfo& c = channels_[channel - 1];
    RecordWriter w(&chunk_);
    if (!written_channel_.contains(channel)) {
      if (c.schema != 0 && !written_schema_.contains(c.schema)) {
        PutSchema(w, schemas_[c.schema - 1]);
        written_schema_.insert(c.schema);
      }
      PutChannel(w, c);
      written_channel_.insert(channel);
    }
    index_[channel].emplace_back(log_time_ns, chunk_.size());
    w.Record(Op::kMessage, [&] {
      w.U16(channel);
      w.U32(static_cast<uint32_t>(c.messages));
      w.U64(log_time_ns);
      w.U64(log_time_ns);
      w.Bytes(data);
    });
    ++c.messages;
    ++messages_;
    chunk_start_ = chunk_messages_ == 0 ? log_time_ns : std::min(chunk_start_, log_time_ns);
    chunk_end_ = chunk_messages_ == 0 ? log_time_ns : std::max(chunk_end_, log_time_ns);
    ++chunk_messages_;
    start_ = messages_ == 1 ? log_time_ns : std::min(start_, log_time_ns);
    end_ = std::max(end_, log_time_ns);
    if (chunk_.size() >= options_.chunk_bytes) return FlushChunk();
    return Status::Ok();
  }

  Status Close() override {
    if (file_ == nullptr) return Closed();
    HIMM_RETURN_IF_ERROR(FlushChunk());
    std::vector<uint8_t> out;
    RecordWriter w(&out);
    w.Record(Op::kDataEnd, [&] { w.U32(data_crc_); });
    const uint64_t summary_start = offset_ + out.size();
    struct Group {
      Op op;
      uint64_t start, length;
    };
    std::vector<Group> groups;
    auto group = [&](Op op, auto&& put) {
      const size_t begin = out.size();
      put();
      if (out.size() > begin) {
        groups.push_back({op, offset_ + begin, static_cast<uint64_t>(out.size() - begin)});
      }
    };
    group(Op::kSchema, [&] {
      for (const SchemaInfo& s : schemas_) PutSchema(w, s);
    });
    group(Op::kChannel, [&] {
      for (const ChannelInfo& c : channels_) PutChannel(w, c);
    });
    group(Op::kStatistics, [&] { PutStatistics(w); });
    group(Op::kChunkIndex, [&] {
      for (const ChunkIndex& c : chunks_) PutChunkIndex(w, c);
    });
    const uint64_t summary_offset_start = offset_ + out.size();
    for (const Group& g : groups) {
      w.Record(Op::kSummaryOffset, [&] {
        w.U8(static_cast<uint8_t>(g.op));
        w.U64(g.start);
        w.U64(g.length);
      });
    }
    w.U8(static_cast<uint8_t>(Op::kFooter));
    w.U64(20);
    w.U64(summary_start);
    w.U64(summary_offset_start);
    // The summary's CRC covers it, the summary offsets and the footer up to this field.
    const size_t summary_in_out = summary_start - offset_;
    const uint32_t summary_crc = static_cast<uint32_t>(
        libdeflate_crc32(0, out.data() + summary_in_out, out.size() - summary_in_out));
    w.U32(summary_crc);
    w.Bytes(kMagic);
    HIMM_RETURN_IF_ERROR(Put(out));
    const bool flushed = std::fflush(file_) == 0;
    const bool closed = std::fclose(file_) == 0;
    file_ = nullptr;
    return flushed && closed ? Status::Ok()
                             : Status::Internal("MCAP file " + path_ + " could not be written");
  }

  Stats stats() const override {
    Stats s{messages_, start_, end_, {}};
    for (const ChannelInfo& c : channels_) s.channel_messages.push_back(c.messages);
    return s;
  }

 private:
  Status Closed() const {
    return Status::FailedPrecondition("MCAP file " + path_ + " is closed already");
  }

  void PutStatistics(RecordWriter& w) const {
    w.Record(Op::kStatistics, [&] {
      w.U64(messages_);
      w.U16(static_cast<uint16_t>(schemas_.size()));
      w.U32(static_cast<uint32_t>(channels_.size()));
      w.U32(0);  // attachments
      w.U32(0);  // metadata
      w.U32(static_cast<uint32_t>(chunks_.size()));
      w.U64(start_);
      w.U64(end_);
      w.Prefixed([&] {
        for (const ChannelInfo& c : channels_) {
          w.U16(c.id);
          w.U64(c.messages);
        }
      });
    });
  }

  static void PutChunkIndex(RecordWriter& w, const ChunkIndex& c) {
    w.Record(Op::kChunkIndex, [&] {
      w.U64(c.start_time);
      w.U64(c.end_time);
      w.U64(c.offset);
      w.U64(c.length);
      w.Prefixed([&] {
        for (const auto& [channel, at] : c.index_offsets) {
          w.U16(channel);
          w.U64(at);
        }
      });
      w.U64(c.index_length);
      w.String(CompressionName(c.compression));
      w.U64(c.compressed);
      w.U64(c.uncompressed);
    });
  }

  // Writes the open chunk and its message indexes.
  Status FlushChunk() {
    if (chunk_.empty()) return Status::Ok();
    HIMM_ASSIGN_OR_RETURN(std::vector<uint8_t> packed, Compress(options_.compression, chunk_));
    std::vector<uint8_t> out;
    RecordWriter w(&out);
    w.Record(Op::kChunk, [&] {
      w.U64(chunk_start_);
      w.U64(chunk_end_);
      w.U64(chunk_.size());
      w.U32(static_cast<uint32_t>(libdeflate_crc32(0, chunk_.data(), chunk_.size())));
      w.String(CompressionName(options_.compression));
      w.U64(packed.size());
      w.Bytes(packed);
    });
    ChunkIndex index{chunk_start_,  chunk_end_,          offset_, out.size(), {}, 0, packed.size(),
                     chunk_.size(), options_.compression};
    for (const auto& channel_entries : index_) {
      const uint16_t channel = channel_entries.first;
      const auto& entries = channel_entries.second;
      index.index_offsets[channel] = offset_ + out.size();
      w.Record(Op::kMessageIndex, [&] {
        w.U16(channel);
        w.Prefixed([&] {
          for (const auto& [time, at] : entries) {
            w.U64(time);
            w.U64(at);
          }
        });
      });
    }
    index.index_length = offset_ + out.size() - index.offset - index.length;
    chunks_.push_back(std::move(index));
    chunk_.clear();
    index_.clear();
    chunk_messages_ = 0;
    return Put(out);
  }

  Status Put(const std::vector<uint8_t>& bytes) {
    if (std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size()) {
      return Status::Internal("MCAP file " + path_ + " could not be written");
    }
    data_crc_ = static_cast<uint32_t>(libdeflate_crc32(data_crc_, bytes.data(), bytes.size()));
    offset_ += bytes.size();
    return Status::Ok();
  }

  std::FILE* file_;
  std::string path_;
  WriterOptions options_;
  std::vector<SchemaInfo> schemas_;
  std::vector<ChannelInfo> channels_;
  std::set<uint16_t> written_schema_, written_channel_;
  std::vector<uint8_t> chunk_;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> index_;
  uint64_t chunk_start_ = 0, chunk_end_ = 0, chunk_messages_ = 0;
  std::vector<ChunkIndex> chunks_;
  uint64_t messages_ = 0, start_ = 0, end_ = 0;
  uint64_t offset_ = 0;
  uint32_t data_crc_ = 0;
};

}  // namespace

Result<std::unique_ptr<Writer>> Writer::Create(const std::string& path,
                                               const WriterOptions& options) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) {
    return Status::InvalidArgument("MCAP file " + path +
                                   " cannot be created: " + std::strerror(errno));
  }
  auto writer = std::make_unique<FileWriter>(f, path, options);
  HIMM_RETURN_IF_ERROR(writer->Start());
  return std::unique_ptr<Writer>(std::move(writer));
}

}  // namespace himm::bridge::mcap
