// himm's depth PNG reader (common/src/depth_png.cc) against libpng: PNGs written here byte by
// byte, with every row filter, interlaced, and broken in the ways a hostile or damaged packet
// is, decoded through DecodeDepth.

#include <gtest/gtest.h>
#include <libdeflate.h>

#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "himm/common/image_codec.h"

namespace himm {
namespace depth_png_test {
namespace {

using Bytes = std::vector<uint8_t>;

void Put32(Bytes& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<uint8_t>(v >> s));
}

void Chunk(Bytes& out, const char* type, const Bytes& data) {
  Put32(out, static_cast<uint32_t>(data.size()));
  const size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  Put32(out, libdeflate_crc32(0, &out[start], data.size() + 4));
}

Bytes Zlib(const Bytes& raw) {
  libdeflate_compressor* c = libdeflate_alloc_compressor(6);
  Bytes z(libdeflate_zlib_compress_bound(c, raw.size()));
  z.resize(libdeflate_zlib_compress(c, raw.data(), raw.size(), z.data(), z.size()));
  libdeflate_free_compressor(c);
  return z;
}

Bytes Header(uint32_t w, uint32_t h, uint8_t bit_depth = 16, uint8_t colour = 0,
             uint8_t interlace = 0) {
  Bytes d;
  Put32(d, w);
  Put32(d, h);
  d.insert(d.end(), {bit_depth, colour, 0, 0, interlace});
  return d;
}

// A PNG of `w` x `h` (IHDR as given) whose IDAT holds `filtered`, each row led by its filter.
Bytes Png(const Bytes& ihdr, const Bytes& filtered) {
  Bytes out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  Chunk(out, "IHDR", ihdr);
  Chunk(out, "IDAT", Zlib(filtered));
  Chunk(out, "IEND", {});
  return out;
}

uint8_t PaethPredictor(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return static_cast<uint8_t>(pa <= pb && pa <= pc ? a : pb <= pc ? b : c);
}

// Millimetres, big endian, each row filtered with filter y % 5 (the encoder's side).
Bytes FilterRows(const cv::Mat& mm) {
  const size_t stride = static_cast<size_t>(mm.cols) * 2;
  Bytes prev(stride, 0), out;
  for (int y = 0; y < mm.rows; ++y) {
    Bytes row(stride);
    for (int x = 0; x < mm.cols; ++x) {
      const uint16_t v = mm.at<uint16_t>(y, x);
      row[2 * x] = static_cast<uint8_t>(v >> 8);
      row[2 * x + 1] = static_cast<uint8_t>(v);
    }
    const uint8_t filter = static_cast<uint8_t>(y % 5);
    out.push_back(filter);
    for (size_t i = 0; i < stride; ++i) {
      const int a = i >= 2 ? row[i - 2] : 0, b = prev[i], c = i >= 2 ? prev[i - 2] : 0;
      const int predicted = filter == 1   ? a
                            : filter == 2 ? b
                            : filter == 3 ? (a + b) / 2
                            : filter == 4 ? PaethPredictor(a, b, c)
                                          : 0;
      out.push_back(static_cast<uint8_t>(row[i] - predicted));
    }
    prev = row;
  }
  return out;
}

cv::Mat RandomMillimetres(int w, int h, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-40, 40);
  cv::Mat mm(h, w, CV_16UC1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      // A smooth surface with sensor noise and holes, as depth cameras give.
      const int v = 800 + 37 * x + 11 * y + noise(rng);
      mm.at<uint16_t>(y, x) = (x * 7 + y * 3) % 29 == 0 ? 0 : static_cast<uint16_t>(v);
    }
  }
  mm.at<uint16_t>(0, 0) = 65535;
  return mm;
}

Result<cv::Mat> Decode(const Bytes& png, int w, int h) {
  return DecodeDepth(Image{ImageEncoding::kPng16Mm, png}, w, h);
}

// What libpng (through OpenCV) makes of the same bytes, in metres.
cv::Mat Libpng(const Bytes& png) {
  cv::Mat raw = cv::imdecode(png, cv::IMREAD_UNCHANGED), metres;
  raw.convertTo(metres, CV_32F, 0.001);
  return metres;
}

TEST(DepthPngTest, EveryRowFilterDecodesAsLibpngDoes) {
  const cv::Mat mm = RandomMillimetres(37, 23, 1);
  const Bytes png = Png(Header(37, 23), FilterRows(mm));
  auto ours = Decode(png, 37, 23);
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  const cv::Mat theirs = Libpng(png);
  ASSERT_EQ(theirs.size(), ours->size());
  EXPECT_EQ(cv::norm(theirs, *ours, cv::NORM_INF), 0.0);
  EXPECT_FLOAT_EQ(ours->at<float>(0, 0), 65.535f);
  EXPECT_FLOAT_EQ(ours->at<float>(22, 36), static_cast<float>(mm.at<uint16_t>(22, 36)) * 0.001f);
}

TEST(DepthPngTest, DepthWrittenByEncodeDepthDecodesAsLibpngDoes) {
  cv::Mat metres;
  RandomMillimetres(160, 120, 2).convertTo(metres, CV_32F, 0.001);
  auto png = EncodeDepth(metres, ImageEncoding::kPng16Mm);
  ASSERT_TRUE(png.ok());
  auto ours = DecodeDepth(*png, 160, 120);
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  EXPECT_EQ(cv::norm(Libpng(png->data), *ours, cv::NORM_INF), 0.0);
}

TEST(DepthPngTest, AnInterlacedDepthImageIsDecodedByLibpng) {
  // Adam7 over 3 x 2: pass 1 holds (0,0), pass 4 (2,0), pass 6 (1,0), pass 7 row 1.
  const Bytes passes = {0, 0x03, 0xE8,                           // 1000 mm
                        0, 0x07, 0xD0,                           // 2000
                        0, 0x0B, 0xB8,                           // 3000
                        0, 0x00, 0x01, 0x00, 0x02, 0xFF, 0xFF};  // 1, 2, 65535
  auto d = Decode(Png(Header(3, 2, 16, 0, 1), passes), 3, 2);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_FLOAT_EQ(d->at<float>(0, 0), 1.0f);
  EXPECT_FLOAT_EQ(d->at<float>(0, 1), 3.0f);
  EXPECT_FLOAT_EQ(d->at<float>(0, 2), 2.0f);
  EXPECT_FLOAT_EQ(d->at<float>(1, 0), 0.001f);
  EXPECT_FLOAT_EQ(d->at<float>(1, 2), 65.535f);
}

// The message DecodeDepth gives for `png`, or "ok".
std::string Refusal(const Bytes& png, int w = 8, int h = 4) {
  auto d = Decode(png, w, h);
  return d.ok() ? "ok" : d.status().ToString();
}

TEST(DepthPngTest, BrokenPngsAreRefusedWithTheReason) {
  const Bytes filtered = FilterRows(RandomMillimetres(8, 4, 3));
  const Bytes good = Png(Header(8, 4), filtered);
  ASSERT_EQ(Refusal(good), "ok");
  const size_t idat = 8 + 25;  // signature, IHDR chunk

  Bytes flipped = good;
  flipped[idat + 10] ^= 0x40;
  EXPECT_NE(Refusal(flipped).find("CRC of chunk IDAT"), std::string::npos) << Refusal(flipped);

  Bytes bad_stream = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  Chunk(bad_stream, "IHDR", Header(8, 4));
  Bytes z = Zlib(filtered);
  z[z.size() - 1] ^= 0x01;  // the Adler-32
  Chunk(bad_stream, "IDAT", z);
  Chunk(bad_stream, "IEND", {});
  EXPECT_NE(Refusal(bad_stream).find("compressed pixels are corrupt"), std::string::npos)
      << Refusal(bad_stream);

  Bytes bad_filter = filtered;
  bad_filter[0] = 5;
  EXPECT_NE(Refusal(Png(Header(8, 4), bad_filter)).find("row 0 names filter 5"), std::string::npos);

  Bytes short_rows(filtered.begin(), filtered.end() - 3);
  EXPECT_NE(Refusal(Png(Header(8, 4), short_rows)).find("fewer pixels"), std::string::npos);
  Bytes long_rows = filtered;
  long_rows.insert(long_rows.end(), 17, 0);
  EXPECT_NE(Refusal(Png(Header(8, 4), long_rows)).find("more pixels"), std::string::npos);

  // 8192 x 8192 declared over a few dozen compressed bytes: refused before 134 MB are allocated.
  EXPECT_NE(Refusal(Png(Header(8192, 8192), filtered), 8192, 8192).find("cannot hold"),
            std::string::npos);

  Bytes huge_length = good;
  huge_length[idat] = 0x7F;
  EXPECT_NE(Refusal(huge_length).find("runs past the end"), std::string::npos);

  EXPECT_NE(Refusal(Png(Header(8, 4, 8, 0), filtered)).find("16-bit single-channel PNG, got 1"),
            std::string::npos);
  EXPECT_NE(Refusal(Png(Header(8, 4, 16, 2), filtered)).find("got 3 channel(s) of 16 bits"),
            std::string::npos);

  Bytes split = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  Chunk(split, "IHDR", Header(8, 4));
  const Bytes all = Zlib(filtered);
  Chunk(split, "IDAT", Bytes(all.begin(), all.begin() + 5));
  Chunk(split, "tEXt", Bytes{'a', 0, 'b'});
  Chunk(split, "IDAT", Bytes(all.begin() + 5, all.end()));
  Chunk(split, "IEND", {});
  EXPECT_NE(Refusal(split).find("not consecutive"), std::string::npos) << Refusal(split);

  Bytes unknown_critical(good.begin(), good.end() - 12);  // without IEND
  Chunk(unknown_critical, "QUUX", {});
  Chunk(unknown_critical, "IEND", {});
  EXPECT_NE(Refusal(unknown_critical).find("chunk QUUX is not allowed"), std::string::npos);

  Bytes renamed = good;
  std::memcpy(&renamed[good.size() - 8], "QEND", 4);  // IEND renamed, its CRC kept
  EXPECT_NE(Refusal(renamed).find("CRC of chunk QEND"), std::string::npos);

  // Cut anywhere: refused, never read past the end (ASan runs this).
  for (size_t n = 0; n < good.size(); ++n) {
    EXPECT_NE(Refusal(Bytes(good.begin(), good.begin() + static_cast<long>(n))), "ok") << n;
  }
}

TEST(DepthPngTest, AncillaryChunksAreSkippedAndSplitIdatIsJoined) {
  const Bytes filtered = FilterRows(RandomMillimetres(8, 4, 4));
  Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  Chunk(png, "IHDR", Header(8, 4));
  Chunk(png, "tEXt", Bytes{'k', 0, 'v'});
  const Bytes z = Zlib(filtered);
  for (size_t i = 0; i < z.size(); i += 7) {
    Chunk(png, "IDAT",
          Bytes(z.begin() + static_cast<long>(i),
                z.begin() + static_cast<long>(std::min(i + 7, z.size()))));
  }
  Chunk(png, "IEND", {});
  auto ours = Decode(png, 8, 4);
  ASSERT_TRUE(ours.ok()) << ours.status().ToString();
  EXPECT_EQ(cv::norm(Libpng(png), *ours, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace depth_png_test
}  // namespace himm
