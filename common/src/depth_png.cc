#include "depth_png.h"

#include <libdeflate.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

namespace himm {
namespace {

constexpr uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
// Deflate's largest expansion: a 258-byte match in two bits.
constexpr uint64_t kMaxInflateRatio = 1032;

uint32_t BigEndian32(const uint8_t* p) {
  return uint32_t{p[0]} << 24 | uint32_t{p[1]} << 16 | uint32_t{p[2]} << 8 | uint32_t{p[3]};
}

Status Corrupt(const std::string& why) {
  return Status::InvalidArgument("depth image cannot be decoded: " + why);
}

bool IsType(const uint8_t* type, const char (&name)[5]) { return std::memcmp(type, name, 4) == 0; }

bool IsLetters(const uint8_t* type) {
  for (int i = 0; i < 4; ++i) {
    const uint8_t c = type[i] & ~0x20;  // upper case
    if (c < 'A' || c > 'Z') return false;
  }
  return true;
}

struct Header {
  uint32_t width = 0, height = 0;
  uint8_t bit_depth = 0, colour_type = 0, interlace = 0;
};

Result<Header> ParseHeader(const uint8_t* data, uint32_t length) {
  if (length != 13) return Corrupt("IHDR is " + std::to_string(length) + " bytes, not 13");
  Header h{BigEndian32(data), BigEndian32(data + 4), data[8], data[9], data[12]};
  if (h.width == 0 || h.height == 0 || h.width > 0x7FFFFFFF || h.height > 0x7FFFFFFF) {
    return Corrupt("IHDR declares " + std::to_string(h.width) + "x" + std::to_string(h.height));
  }
  if (data[10] != 0 || data[11] != 0 || h.interlace > 1) {
    return Corrupt("IHDR names an unknown compression, filter or interlace method");
  }
  if (h.bit_depth != 16 || h.colour_type != 0) {
    static constexpr int kChannels[7] = {1, 0, 3, 1, 2, 0, 4};
    const int channels = h.colour_type < 7 ? kChannels[h.colour_type] : 0;
    return Status::InvalidArgument("depth png16_mm must be a 16-bit single-channel PNG, got " +
                                   std::to_string(channels) + " channel(s) of " +
                                   std::to_string(h.bit_depth) + " bits");
  }
  return h;
}

// The zlib stream of the IDAT chunks, concatenated, once every chunk up to IEND is checked.
// Sets `header`; returns an empty stream (and header->interlace = 1) for an interlaced image.
Result<std::vector<uint8_t>> ReadChunks(const std::vector<uint8_t>& bytes, Header* header) {
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kSignature, 8) != 0) {
    return Status::InvalidArgument("depth bytes are not a PNG image");
  }
  std::vector<uint8_t> stream;
  stream.reserve(bytes.size());  // the IDAT chunks are a part of the bytes
  bool seen_header = false, in_data = false, after_data = false;
  for (size_t pos = 8;;) {
    if (bytes.size() - pos < 12) return Corrupt("the PNG ends before its IEND chunk");
    const uint32_t length = BigEndian32(&bytes[pos]);
    const uint8_t* type = &bytes[pos + 4];
    if (length > 0x7FFFFFFF || length > bytes.size() - pos - 12) {
      return Corrupt("a chunk's length runs past the end of the PNG");
    }
    if (!IsLetters(type)) return Corrupt("a chunk's type is not four letters");
    const uint8_t* data = type + 4;
    const bool critical = (type[0] & 0x20) == 0;
    if (critical && libdeflate_crc32(0, type, length + 4) != BigEndian32(data + length)) {
      return Corrupt("the CRC of chunk " + std::string(type, type + 4) + " does not match");
    }
    pos += 12 + size_t{length};
    if (!seen_header) {
      if (!IsType(type, "IHDR")) return Corrupt("the PNG does not begin with IHDR");
      HIMM_ASSIGN_OR_RETURN(*header, ParseHeader(data, length));
      if (header->interlace != 0) return std::vector<uint8_t>();
      seen_header = true;
      continue;
    }
    if (IsType(type, "IDAT")) {
      if (after_data) return Corrupt("the IDAT chunks are not consecutive");
      in_data = true;
      stream.insert(stream.end(), data, data + length);
      continue;
    }
    after_data = in_data;
    if (IsType(type, "IEND")) break;
    if (critical) {
      return Corrupt("chunk " + std::string(type, type + 4) +
                     " is not allowed in a greyscale PNG or unknown");
    }
  }
  if (!in_data) return Corrupt("the PNG has no IDAT chunk");
  return stream;
}

uint8_t Paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return static_cast<uint8_t>(pa <= pb && pa <= pc ? a : pb <= pc ? b : c);
}

// Undoes one row's filter in place (two bytes a pixel); `up` is the previous row, unfiltered.
bool Unfilter(uint8_t filter, uint8_t* row, const uint8_t* up, size_t n) {
  constexpr size_t kBpp = 2;
  switch (filter) {
    case 0:
      return true;
    case 1:
      for (size_t i = kBpp; i < n; ++i) row[i] = static_cast<uint8_t>(row[i] + row[i - kBpp]);
      return true;
    case 2:
      for (size_t i = 0; i < n; ++i) row[i] = static_cast<uint8_t>(row[i] + up[i]);
      return true;
    case 3:
      for (size_t i = 0; i < kBpp && i < n; ++i) row[i] = static_cast<uint8_t>(row[i] + up[i] / 2);
      for (size_t i = kBpp; i < n; ++i) {
        row[i] = static_cast<uint8_t>(row[i] + (row[i - kBpp] + up[i]) / 2);
      }
      return true;
    case 4:
      for (size_t i = 0; i < kBpp && i < n; ++i) row[i] = static_cast<uint8_t>(row[i] + up[i]);
      for (size_t i = kBpp; i < n; ++i) {
        row[i] = static_cast<uint8_t>(row[i] + Paeth(row[i - kBpp], up[i], up[i - kBpp]));
      }
      return true;
    default:
      return false;
  }
}

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

}  // namespace

Result<std::optional<cv::Mat>> ReadDepthPng(const std::vector<uint8_t>& bytes) {
  Header h;
  HIMM_ASSIGN_OR_RETURN(std::vector<uint8_t> stream, ReadChunks(bytes, &h));
  if (h.interlace != 0) return std::optional<cv::Mat>();
  const size_t stride = size_t{h.width} * 2;
  const uint64_t filtered = uint64_t{h.height} * (stride + 1);
  if (filtered > kMaxInflateRatio * (stream.size() + 1)) {
    return Corrupt(std::to_string(stream.size()) + " compressed bytes cannot hold " +
                   std::to_string(h.width) + "x" + std::to_string(h.height) + " pixels");
  }
  thread_local std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> inflater(
      libdeflate_alloc_decompressor());
  if (inflater == nullptr) return Status::ResourceExhausted("cannot allocate a PNG inflater");
  std::vector<uint8_t> rows(filtered);
  size_t inflated = 0;
  const libdeflate_result r = libdeflate_zlib_decompress(
      inflater.get(), stream.data(), stream.size(), rows.data(), rows.size(), &inflated);
  if (r != LIBDEFLATE_SUCCESS || inflated != rows.size()) {
    return Corrupt(r == LIBDEFLATE_INSUFFICIENT_SPACE ? "the PNG holds more pixels than declared"
                   : r == LIBDEFLATE_SUCCESS          ? "the PNG holds fewer pixels than declared"
                                                      : "its compressed pixels are corrupt");
  }
  cv::Mat metres(static_cast<int>(h.height), static_cast<int>(h.width), CV_32FC1);
  const std::vector<uint8_t> zeros(stride, 0);
  for (uint32_t y = 0; y < h.height; ++y) {
    uint8_t* row = &rows[y * (stride + 1) + 1];
    const uint8_t* up = y == 0 ? zeros.data() : row - (stride + 1);
    if (!Unfilter(row[-1], row, up, stride)) {
      return Corrupt("row " + std::to_string(y) + " names filter " + std::to_string(row[-1]) +
                     " (0 to 4 exist)");
    }
    auto* out = metres.ptr<float>(static_cast<int>(y));
    for (uint32_t x = 0; x < h.width; ++x) {
      out[x] = static_cast<float>(row[2 * x] << 8 | row[2 * x + 1]) * 0.001f;
    }
  }
  return std::optional<cv::Mat>(std::move(metres));
}

}  // namespace himm
