// MCAP bags written by himm's writer (uncompressed, LZ4 and Zstandard chunks) read back in
// recording order with their topics and counts; the file's layout walked record by record
// against the format's rules; a summary-less file counted by reading it; a file cut short by
// a crash read up to its last whole record; and every hostile file refused with the file and
// the byte it went wrong at, nothing allocated past the bounds.

#include "himm/bridge/mcap.h"

#include <gtest/gtest.h>
#include <libdeflate.h>
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>

#include "bag_fixtures.h"
#include "himm/bridge/bag.h"
#include "himm/bridge/bag_import.h"
#include "himm/bridge/mcap_records.h"
#include "test_util.h"

namespace himm::bridge {
namespace mcap {
// The tests' names say the compression.
void PrintTo(Compression c, std::ostream* os) {
  *os << (c == Compression::kNone ? "none" : CompressionName(c));
}
}  // namespace mcap

namespace mcap_test {
namespace {

namespace fs = std::filesystem;
using mcap::Compression;
using mcap::Op;
using mcap::RecordReader;
using mcap::RecordWriter;

void Spit(const fs::path& p, const std::vector<uint8_t>& bytes) {
  std::ofstream(p, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
}

struct Read {
  Status status;
  std::vector<BagMessage> messages;
  std::string cut_short;
};

Read ReadAll(const fs::path& file, const BagOptions& options = {}) {
  Read out;
  auto bag = OpenBag(file.string(), options);
  if (!bag.ok()) {
    out.status = bag.status();
    return out;
  }
  BagMessage m;
  while (true) {
    auto more = (*bag)->Next(&m);
    if (!more.ok()) {
      out.status = more.status();
      break;
    }
    if (!*more) break;
    out.messages.push_back(m);
  }
  out.cut_short = (*bag)->cut_short();
  return out;
}

// Two topics, five messages logged out of order, as a recorder's threads may. Their types
// are none the IDL holds, so the schemas are small and the chunking below is as described.
const himm::testing::BagTopics kTopics = {{1, "/camera/color/image_raw", "himm_test/msg/Blob"},
                                          {2, "/tf", "himm_test/msg/Stamp"}};
const std::vector<himm::testing::BagRecord> kRecords = {
    {1, 300, {3, 3, 3}}, {2, 100, {1}}, {1, 200, {2, 2}}, {2, 400, {4}}, {2, 500, {5}}};
// Chunks closed past 200 bytes: the first holds both declarations and the first two
// messages (300, then 100), the second the other three.
constexpr size_t kChunk = 200;

using himm::testing::McapRecords;

class McapTest : public ::testing::TestWithParam<Compression> {
 protected:
  himm::testing::TempDir tmp_;
};

TEST_P(McapTest, ABagIsReadInRecordingOrderWithItsTopicsAndCounts) {
  const fs::path file = tmp_.file("bag.mcap");
  himm::testing::WriteMcap(file, kTopics, kRecords,
                           {.compression = GetParam(), .chunk_bytes = kChunk});
  auto bag = OpenBag(file.string());
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  const auto& topics = (*bag)->topics();
  ASSERT_EQ(topics.size(), 2u);
  EXPECT_EQ(topics[0].name, "/camera/color/image_raw");
  EXPECT_EQ(topics[0].type, "himm_test/msg/Blob");
  EXPECT_EQ(topics[0].definition, "") << "a schema without encoding carries no definition";
  EXPECT_EQ(topics[0].serialization_format, "cdr");
  EXPECT_EQ(topics[0].message_count, 2u);
  EXPECT_EQ(topics[1].message_count, 3u);
  const Read read = ReadAll(file);
  ASSERT_TRUE(read.status.ok()) << read.status.ToString();
  EXPECT_EQ(read.cut_short, "");
  ASSERT_EQ(read.messages.size(), 5u);
  // Each chunk's messages by log time (the first chunk holds 300 before 100), the chunks
  // in the file's order.
  const int64_t order[] = {100, 300, 200, 400, 500};
  for (size_t i = 0; i < 5; ++i) {
    const auto& expected = std::find_if(kRecords.begin(), kRecords.end(),
                                        [&](const auto& r) { return r.stamp_ns == order[i]; });
    EXPECT_EQ(read.messages[i].stamp_ns, expected->stamp_ns) << i;
    EXPECT_EQ(read.messages[i].data, expected->data) << i;
    EXPECT_EQ(read.messages[i].topic, static_cast<size_t>(expected->topic_id - 1)) << i;
  }
}

TEST_P(McapTest, TheFileIsLaidOutAsTheFormatSays) {
  const fs::path file = tmp_.file("layout.mcap");
  himm::testing::WriteMcap(file, kTopics, kRecords,
                           {.compression = GetParam(), .chunk_bytes = kChunk});
  const std::vector<uint8_t> bytes = himm::testing::ReadBytes(file);
  const auto records = McapRecords(bytes);
  ASSERT_GE(records.size(), 4u);
  EXPECT_EQ(records.front().first, static_cast<uint8_t>(Op::kHeader));
  EXPECT_EQ(records.back().first, static_cast<uint8_t>(Op::kFooter));
  size_t chunks = 0, data_end = 0;
  for (size_t i = 0; i < records.size(); ++i) {
    const uint8_t op = records[i].first;
    if (op == static_cast<uint8_t>(Op::kChunk)) {
      ++chunks;
      EXPECT_EQ(records[i + 1].first, static_cast<uint8_t>(Op::kMessageIndex))
          << "message indexes follow each chunk";
    }
    if (op == static_cast<uint8_t>(Op::kDataEnd)) data_end = i;
  }
  EXPECT_EQ(chunks, 2u);
  ASSERT_GT(data_end, 0u);
  // The summary: schemas, channels, statistics, chunk indexes, each group once, in that
  // order, then a summary offset per group, then the footer.
  std::vector<uint8_t> summary;
  for (size_t i = data_end + 1; i + 1 < records.size(); ++i) {
    if (summary.empty() || summary.back() != records[i].first) summary.push_back(records[i].first);
  }
  EXPECT_EQ(summary, (std::vector<uint8_t>{0x03, 0x04, 0x0B, 0x08, 0x0E}));
  // The footer names where the summary starts, and its CRC covers the summary on.
  RecordReader footer(std::span<const uint8_t>(bytes).subspan(records.back().second + 9, 20));
  uint64_t summary_start = 0, offsets_start = 0;
  uint32_t crc = 0;
  footer.U64(&summary_start);
  footer.U64(&offsets_start);
  footer.U32(&crc);
  EXPECT_EQ(summary_start, records[data_end + 1].second);
  EXPECT_EQ(crc, libdeflate_crc32(0, bytes.data() + summary_start,
                                  records.back().second + 9 + 16 - summary_start));
  // The first chunk says its compression and its records' CRC.
  RecordReader chunk(std::span<const uint8_t>(bytes).subspan(records[1].second + 9));
  uint64_t skip = 0, size = 0;
  uint32_t records_crc = 0;
  std::string compression;
  chunk.U64(&skip);
  chunk.U64(&skip);
  chunk.U64(&size);
  chunk.U32(&records_crc);
  chunk.String(&compression);
  EXPECT_EQ(compression, mcap::CompressionName(GetParam()));
  EXPECT_NE(records_crc, 0u);
}

INSTANTIATE_TEST_SUITE_P(Compressions, McapTest,
                         ::testing::Values(Compression::kNone, Compression::kLz4,
                                           Compression::kZstd),
                         [](const auto& info) {
                           const auto name = mcap::CompressionName(info.param);
                           return name.empty() ? std::string("none") : std::string(name);
                         });

class McapFileTest : public ::testing::Test {
 protected:
  fs::path Written(const std::string& name, bool close = true) {
    const fs::path file = tmp_.file(name);
    himm::testing::WriteMcap(file, kTopics, kRecords,
                             {.compression = Compression::kZstd, .chunk_bytes = kChunk}, close);
    return file;
  }
  himm::testing::TempDir tmp_;
};

TEST_F(McapFileTest, TheWriterCountsWhatItWroteAndRefusesToWriteOnceClosed) {
  auto writer = mcap::Writer::Create(tmp_.file("closed.mcap"));
  ASSERT_TRUE(writer.ok());
  const uint16_t a = (*writer)->AddChannel("/a", "cdr", 0),
                 b = (*writer)->AddChannel("/b", "cdr", 0);
  ASSERT_TRUE((*writer)->Write(b, 300, std::vector<uint8_t>{1}).ok());
  ASSERT_TRUE((*writer)->Write(a, 100, std::vector<uint8_t>{2}).ok());
  ASSERT_TRUE((*writer)->Write(b, 200, std::vector<uint8_t>{3}).ok());
  const mcap::Writer::Stats stats = (*writer)->stats();
  EXPECT_EQ(stats.messages, 3u);
  EXPECT_EQ(stats.first_ns, 100u);
  EXPECT_EQ(stats.last_ns, 300u);
  EXPECT_EQ(stats.channel_messages, (std::vector<uint64_t>{1, 2}));
  EXPECT_EQ((*writer)->Write(9, 1, std::vector<uint8_t>{}).code(), Code::kInvalidArgument);
  ASSERT_TRUE((*writer)->Close().ok());
  EXPECT_EQ((*writer)->Write(a, 400, std::vector<uint8_t>{4}).code(), Code::kFailedPrecondition);
  EXPECT_EQ((*writer)->Close().code(), Code::kFailedPrecondition);
}

TEST_F(McapFileTest, AnUnfinishedFileIsCountedByReadingItAndSaysSo) {
  const fs::path file = Written("unfinished.mcap", /*close=*/false);
  auto bag = OpenBag(file.string());
  ASSERT_TRUE(bag.ok()) << bag.status().ToString();
  ASSERT_EQ((*bag)->topics().size(), 2u);
  EXPECT_EQ((*bag)->topics()[1].message_count, 1u) << "the open chunk was never written";
  const Read read = ReadAll(file);
  ASSERT_TRUE(read.status.ok()) << read.status.ToString();
  EXPECT_EQ(read.messages.size(), 2u);
  EXPECT_NE(read.cut_short.find("never finished"), std::string::npos) << read.cut_short;
}

TEST_F(McapFileTest, AFileCutShortByACrashIsReadUpToItsLastWholeRecord) {
  const fs::path whole = Written("whole.mcap");
  std::vector<uint8_t> bytes = himm::testing::ReadBytes(whole);
  const auto records = McapRecords(bytes);
  uint64_t second_chunk = 0;
  int chunks = 0;
  for (const auto& [op, at] : records) {
    if (op == static_cast<uint8_t>(Op::kChunk) && ++chunks == 2) second_chunk = at;
  }
  ASSERT_GT(second_chunk, 0u);
  bytes.resize(second_chunk + 20);  // the recorder died writing the second chunk
  const fs::path cut = tmp_.file("cut.mcap");
  Spit(cut, bytes);
  const Read read = ReadAll(cut);
  ASSERT_TRUE(read.status.ok()) << read.status.ToString();
  ASSERT_EQ(read.messages.size(), 2u);
  EXPECT_EQ(read.messages.back().stamp_ns, 300);
  EXPECT_NE(read.cut_short.find("read up to byte " + std::to_string(second_chunk)),
            std::string::npos)
      << read.cut_short;

  // Zeros where the last records should be (a file system's view after power loss).
  std::fill(bytes.begin() + static_cast<std::ptrdiff_t>(second_chunk), bytes.end(), 0);
  Spit(cut, bytes);
  const Read zeros = ReadAll(cut);
  ASSERT_TRUE(zeros.status.ok()) << zeros.status.ToString();
  EXPECT_EQ(zeros.messages.size(), 2u);
  EXPECT_NE(zeros.cut_short.find("zeros"), std::string::npos) << zeros.cut_short;
}

// A file of hand-made records: the magic, a header, `body`, a Data End and a footer without
// a summary.
std::vector<uint8_t> HandMade(const std::function<void(RecordWriter&)>& body) {
  std::vector<uint8_t> out(mcap::kMagic.begin(), mcap::kMagic.end());
  RecordWriter w(&out);
  size_t r = w.Begin(Op::kHeader);
  w.String("ros2");
  w.String("test");
  w.End(r);
  r = w.Begin(Op::kSchema);
  w.U16(1);
  w.String("sensor_msgs/msg/Image");
  w.String("ros2msg");
  w.String("");
  w.End(r);
  r = w.Begin(Op::kChannel);
  w.U16(1);
  w.U16(1);
  w.String("/camera");
  w.String("cdr");
  w.U32(0);
  w.End(r);
  body(w);
  r = w.Begin(Op::kDataEnd);
  w.U32(0);
  w.End(r);
  w.U8(static_cast<uint8_t>(Op::kFooter));
  w.U64(20);
  w.U64(0);
  w.U64(0);
  w.U32(0);
  w.Bytes(mcap::kMagic);
  return out;
}

void PutMessage(RecordWriter& w, uint16_t channel, uint64_t time, size_t bytes) {
  const size_t r = w.Begin(Op::kMessage);
  w.U16(channel);
  w.U32(0);
  w.U64(time);
  w.U64(time);
  w.Bytes(std::vector<uint8_t>(bytes, 7));
  w.End(r);
}

// A chunk record declaring `size` uncompressed bytes around `packed`.
void PutChunk(RecordWriter& w, const std::string& compression, uint64_t size,
              const std::vector<uint8_t>& packed, uint32_t crc = 0) {
  const size_t r = w.Begin(Op::kChunk);
  w.U64(1);
  w.U64(1);
  w.U64(size);
  w.U32(crc);
  w.String(compression);
  w.U64(packed.size());
  w.Bytes(packed);
  w.End(r);
}

std::vector<uint8_t> MessageRecords(size_t messages, size_t bytes) {
  std::vector<uint8_t> out;
  RecordWriter w(&out);
  for (size_t i = 0; i < messages; ++i) PutMessage(w, 1, i + 1, bytes);
  return out;
}

TEST_F(McapFileTest, HandMadeFilesAreReadAsTheirRecordsSay) {
  const fs::path file = tmp_.file("plain.mcap");
  const std::vector<uint8_t> inner = MessageRecords(2, 5);
  Spit(file, HandMade([&](RecordWriter& w) {
         PutMessage(w, 1, 9, 3);  // outside any chunk
         PutChunk(w, "", inner.size(), inner,
                  static_cast<uint32_t>(libdeflate_crc32(0, inner.data(), inner.size())));
         const size_t r = w.Begin(static_cast<Op>(0x80));  // an extension's record: skipped
         w.U64(42);
         w.End(r);
       }));
  const Read read = ReadAll(file);
  ASSERT_TRUE(read.status.ok()) << read.status.ToString();
  ASSERT_EQ(read.messages.size(), 3u);
  EXPECT_EQ(read.messages[0].data.size(), 3u);
  EXPECT_EQ(read.messages[2].data.size(), 5u);
}

// Each hostile file is refused, naming the file and what is wrong with it.
void ExpectRefused(const fs::path& file, const std::string& what, const BagOptions& options = {}) {
  const Read read = ReadAll(file, options);
  EXPECT_EQ(read.status.code(), Code::kInvalidArgument) << what << ": " << read.status.ToString();
  EXPECT_NE(read.status.message().find(what), std::string::npos) << read.status.ToString();
  EXPECT_NE(read.status.message().find(file.filename().string()), std::string::npos);
}

TEST_F(McapFileTest, HostileFilesAreRefusedWithTheFileAndTheByte) {
  const fs::path file = tmp_.file("hostile.mcap");
  const std::vector<uint8_t> inner = MessageRecords(4, 1000);

  // A chunk that declares 10 GB uncompressed: refused before anything is allocated.
  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "", 10'000'000'000, inner); }));
  ExpectRefused(file, "declares 10000000000 bytes uncompressed, over the bound");

  // Decompression bombs: 64 MiB of zeros packed small, declaring 4 KiB.
  const std::vector<uint8_t> zeros(64u << 20, 0);
  std::vector<uint8_t> zstd(ZSTD_compressBound(zeros.size()));
  zstd.resize(ZSTD_compress(zstd.data(), zstd.size(), zeros.data(), zeros.size(), 1));
  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "zstd", 4096, zstd); }));
  ExpectRefused(file, "does not decompress into the 4096 bytes it declares");
  std::vector<uint8_t> lz4(LZ4F_compressFrameBound(zeros.size(), nullptr));
  lz4.resize(LZ4F_compressFrame(lz4.data(), lz4.size(), zeros.data(), zeros.size(), nullptr));
  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "lz4", 4096, lz4); }));
  ExpectRefused(file, "decompresses to more than the 4096 bytes it declares");
  // And the other way: less than declared.
  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "zstd", zeros.size() + 1, zstd); }));
  ExpectRefused(file, "bytes that declares 67108865");

  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "brotli", inner.size(), inner); }));
  ExpectRefused(file, "compressed with 'brotli', which himm does not read");

  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "", inner.size(), inner, 12345); }));
  ExpectRefused(file, "the chunk says 12345");

  // A chunk's record that runs past the chunk, a message on an undeclared channel, a message
  // over the bound, a record longer than the finished file.
  std::vector<uint8_t> lying = inner;
  lying[8] = 0x01;  // the first record's length, high byte
  Spit(file, HandMade([&](RecordWriter& w) { PutChunk(w, "", lying.size(), lying); }));
  ExpectRefused(file, "runs past the chunk");
  Spit(file, HandMade([&](RecordWriter& w) { PutMessage(w, 9, 1, 4); }));
  ExpectRefused(file, "on channel 9, which no Channel record before it declares");
  Spit(file, HandMade([&](RecordWriter& w) { PutMessage(w, 1, 1, 4096); }));
  ExpectRefused(file, "over the bound of 1024", {.max_message_bytes = 1024});
  std::vector<uint8_t> bytes = HandMade([&](RecordWriter& w) { PutMessage(w, 1, 1, 4); });
  for (const auto& [op, at] : McapRecords(bytes)) {
    if (op == static_cast<uint8_t>(Op::kMessage)) bytes[at + 8] = 0x7F;  // its length, high byte
  }
  Spit(file, bytes);
  ExpectRefused(file, "runs past the file's end");

  // A message logged past what a signed nanosecond count holds.
  Spit(file, HandMade([&](RecordWriter& w) { PutMessage(w, 1, uint64_t{1} << 63, 4); }));
  ExpectRefused(file, "past 2262");
}

TEST_F(McapFileTest, CorruptCrcsAreCaught) {
  const fs::path file = Written("crc.mcap");
  const std::vector<uint8_t> good = himm::testing::ReadBytes(file);
  const auto records = McapRecords(good);
  // A byte of a message index: no chunk CRC covers it, the data section's does.
  std::vector<uint8_t> bytes = good;
  for (const auto& [op, at] : records) {
    if (op == static_cast<uint8_t>(Op::kMessageIndex)) {
      bytes[at + 9] ^= 0x01;
      break;
    }
  }
  Spit(file, bytes);
  ExpectRefused(file, "the data section's CRC is");
  // A byte of the summary: its CRC, in the footer, catches it when the bag is opened.
  bytes = good;
  bytes[records[records.size() - 2].second + 9] ^= 0x01;
  Spit(file, bytes);
  ExpectRefused(file, "the summary's CRC is");
}

TEST_F(McapFileTest, ATruncatedMagicOrAFileOfNothingIsNoBag) {
  const fs::path file = tmp_.file("short.mcap");
  Spit(file, {0x89, 'M', 'C'});
  EXPECT_EQ(OpenBag(file.string()).status().code(), Code::kInvalidArgument);
  Spit(file, std::vector<uint8_t>(mcap::kMagic.begin(), mcap::kMagic.end()));
  const Read read = ReadAll(file);
  ASSERT_TRUE(read.status.ok()) << read.status.ToString();
  EXPECT_TRUE(read.messages.empty());
  EXPECT_NE(read.cut_short.find("never finished"), std::string::npos);
}

class McapImportTest : public ::testing::TestWithParam<Compression> {
 protected:
  himm::testing::TempDir tmp_;
};

Result<std::vector<Observation>> Import(const std::string& path) {
  std::vector<Observation> out;
  HIMM_ASSIGN_OR_RETURN(BagImportReport report, ImportBag(path, {}, [&](Observation o) {
                          out.push_back(std::move(o));
                          return Status::Ok();
                        }));
  EXPECT_EQ(report.observations, out.size());
  return out;
}

TEST_P(McapImportTest, AnMcapRecordingImportsAsItsSqliteTwin) {
  const std::string db3 = tmp_.file("recording.db3"), mcap = tmp_.file("recording.mcap");
  himm::testing::WriteRecordingDb3(db3);
  himm::testing::WriteRecordingMcap(mcap, {.compression = GetParam(), .chunk_bytes = 64u << 10});
  auto from_db3 = Import(db3);
  auto from_mcap = Import(mcap);
  ASSERT_TRUE(from_db3.ok()) << from_db3.status().ToString();
  ASSERT_TRUE(from_mcap.ok()) << from_mcap.status().ToString();
  ASSERT_GE(from_db3->size(), 4u);
  ASSERT_EQ(from_mcap->size(), from_db3->size());
  for (size_t i = 0; i < from_db3->size(); ++i) {
    const Observation &a = (*from_db3)[i], &b = (*from_mcap)[i];
    EXPECT_EQ(a.stamp_ns, b.stamp_ns);
    EXPECT_LT((a.pose.position - b.pose.position).norm(), 1e-6);
    EXPECT_LT(a.pose.orientation.angularDistance(b.pose.orientation), 1e-6);
    EXPECT_EQ(a.depth, b.depth);
    EXPECT_EQ(a.rgb, b.rgb);
  }
}

INSTANTIATE_TEST_SUITE_P(Compressions, McapImportTest,
                         ::testing::Values(Compression::kNone, Compression::kLz4,
                                           Compression::kZstd),
                         [](const auto& info) {
                           const auto name = mcap::CompressionName(info.param);
                           return name.empty() ? std::string("none") : std::string(name);
                         });

}  // namespace
}  // namespace mcap_test
}  // namespace himm::bridge
