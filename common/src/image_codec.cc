#include "himm/common/image_codec.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "depth_png.h"

namespace himm {
namespace {

bool IsJpeg(const std::vector<uint8_t>& b) {
  return b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF;
}

bool IsPng(const std::vector<uint8_t>& b) {
  static constexpr uint8_t kMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  return b.size() >= 8 && std::memcmp(b.data(), kMagic, 8) == 0;
}

uint32_t BigEndian(const uint8_t* p, int n) {
  uint32_t v = 0;
  for (int i = 0; i < n; ++i) v = v << 8 | p[i];
  return v;
}

Result<cv::Size> PngSize(const std::vector<uint8_t>& b) {
  // Signature, then the IHDR chunk: length, "IHDR", width, height (big endian).
  if (b.size() < 24 || std::memcmp(b.data() + 12, "IHDR", 4) != 0) {
    return Status::InvalidArgument("PNG has no IHDR header");
  }
  return cv::Size(static_cast<int>(std::min<uint32_t>(BigEndian(&b[16], 4), 1u << 30)),
                  static_cast<int>(std::min<uint32_t>(BigEndian(&b[20], 4), 1u << 30)));
}

Result<cv::Size> JpegSize(const std::vector<uint8_t>& b) {
  // Markers after SOI until a start-of-frame: SOF0..SOF15 except DHT (C4), JPG (C8) and
  // DAC (CC) carry precision, height, width.
  size_t i = 2;
  while (i + 4 <= b.size()) {
    if (b[i] != 0xFF) return Status::InvalidArgument("JPEG marker stream is corrupt");
    const uint8_t marker = b[i + 1];
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) {  // no length
      i += 2;
      continue;
    }
    const size_t length = BigEndian(&b[i + 2], 2);
    if (length < 2) return Status::InvalidArgument("JPEG segment length is corrupt");
    const bool sof =
        marker >= 0xC0 && marker <= 0xCF && marker != 0xC4 && marker != 0xC8 && marker != 0xCC;
    if (sof) {
      if (i + 9 > b.size() || length < 7) break;
      return cv::Size(static_cast<int>(BigEndian(&b[i + 7], 2)),
                      static_cast<int>(BigEndian(&b[i + 5], 2)));
    }
    if (marker == 0xD9 || marker == 0xDA) break;  // end of image, or scan data before a frame
    i += 2 + length;
  }
  return Status::InvalidArgument("JPEG has no frame header");
}

// The size the header declares, refused past `max_side` before anything is decoded.
Result<cv::Size> DeclaredSize(const std::vector<uint8_t>& bytes, std::string_view what,
                              uint32_t max_side) {
  auto header = ImageHeaderSize(bytes);
  if (!header.ok()) {
    return Status::InvalidArgument(std::string(what) +
                                   " cannot be decoded: " + header.status().message());
  }
  const cv::Size size = *header;
  if (size.width <= 0 || size.height <= 0 || static_cast<uint32_t>(size.width) > max_side ||
      static_cast<uint32_t>(size.height) > max_side) {
    return Status::InvalidArgument(std::string(what) + " declares " + std::to_string(size.width) +
                                   "x" + std::to_string(size.height) + " pixels; at most " +
                                   std::to_string(max_side) + " a side are accepted");
  }
  return size;
}

// OpenCV's decode of bytes whose declared size DeclaredSize has accepted.
Result<cv::Mat> Decode(const std::vector<uint8_t>& bytes, int flags, std::string_view what) {
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(cv::_InputArray(bytes.data(), static_cast<int>(bytes.size())), flags);
  } catch (const cv::Exception& e) {
    return Status::InvalidArgument(std::string(what) + " cannot be decoded: " + e.what());
  }
  if (decoded.empty()) {
    return Status::InvalidArgument(std::string(what) + " cannot be decoded (" +
                                   std::to_string(bytes.size()) + " bytes)");
  }
  return decoded;
}

// A JPEG's markers from SOI to EOI: every segment within the bytes, at least one scan, and
// the end-of-image marker after the last scan's entropy-coded data.
Status CheckJpegWhole(const std::vector<uint8_t>& b) {
  const auto truncated = [&](const std::string& where) {
    return Status::InvalidArgument("rgb image is not a whole JPEG (" + std::to_string(b.size()) +
                                   " bytes): it ends " + where + " (truncated?)");
  };
  size_t i = 2;
  bool scanned = false;
  while (true) {
    if (i + 2 > b.size()) return truncated(scanned ? "before its end-of-image marker" : "early");
    if (b[i] != 0xFF) return Status::InvalidArgument("rgb image's JPEG marker stream is corrupt");
    const uint8_t marker = b[i + 1];
    if (marker == 0xFF) {  // fill byte
      ++i;
      continue;
    }
    if (marker == 0xD9) {
      if (!scanned) return Status::InvalidArgument("rgb image is a JPEG without scan data");
      return Status::Ok();
    }
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD8)) {  // no length
      i += 2;
      continue;
    }
    if (i + 4 > b.size()) return truncated("inside a segment header");
    const size_t length = BigEndian(&b[i + 2], 2);
    if (length < 2 || i + 2 + length > b.size()) return truncated("inside a segment");
    i += 2 + length;
    if (marker != 0xDA) continue;
    // Entropy-coded data: up to the first marker other than a stuffed 0xFF00 or a restart.
    scanned = true;
    while (true) {
      const auto* ff = static_cast<const uint8_t*>(std::memchr(&b[i], 0xFF, b.size() - i));
      if (ff == nullptr || ff + 1 >= b.data() + b.size()) return truncated("inside its scan data");
      i = static_cast<size_t>(ff - b.data());
      const uint8_t next = b[i + 1];
      if (next == 0x00 || (next >= 0xD0 && next <= 0xD7)) {
        i += 2;
        continue;
      }
      if (next == 0xFF) {
        ++i;
        continue;
      }
      break;  // a marker: the scan is over
    }
  }
}

// Depth in metres as f32_m: finite, and 0 (no reading) up to kMaxDepthMetres.
Status CheckDepthValues(const cv::Mat& metres) {
  for (int r = 0; r < metres.rows; ++r) {
    const float* row = metres.ptr<float>(r);
    for (int c = 0; c < metres.cols; ++c) {
      const float v = row[c];
      if (v >= 0.0f && v <= kMaxDepthMetres) continue;  // false for NaN too
      char msg[200];
      std::snprintf(msg, sizeof msg,
                    "depth f32_m pixel (%d, %d) is %g; depth must be finite metres, 0 (no "
                    "reading) up to %g",
                    c, r, static_cast<double>(v), static_cast<double>(kMaxDepthMetres));
      return Status::InvalidArgument(msg);
    }
  }
  return Status::Ok();
}

}  // namespace

Result<cv::Size> ImageHeaderSize(const std::vector<uint8_t>& bytes) {
  if (IsPng(bytes)) return PngSize(bytes);
  if (IsJpeg(bytes)) return JpegSize(bytes);
  return Status::InvalidArgument("image is neither JPEG nor PNG");
}

ImageEncoding SniffRgbEncoding(const std::vector<uint8_t>& bytes) {
  if (IsJpeg(bytes)) return ImageEncoding::kJpeg;
  if (IsPng(bytes)) return ImageEncoding::kPng;
  return ImageEncoding::kNone;
}

Result<cv::Mat> DecodeRgb(const Image& image, uint32_t max_side) {
  return DecodeRgbAtLeast(image, cv::Size(std::numeric_limits<int>::max(), 0), max_side);
}

Result<cv::Mat> DecodeRgbAtLeast(const Image& image, cv::Size at_least, uint32_t max_side) {
  if (image.encoding != ImageEncoding::kJpeg && image.encoding != ImageEncoding::kPng) {
    return Status::InvalidArgument("rgb encoding must be jpeg or png, not '" +
                                   std::string(ToString(image.encoding)) + "'");
  }
  if (SniffRgbEncoding(image.data) != image.encoding) {
    return Status::InvalidArgument("rgb bytes are not a " + std::string(ToString(image.encoding)) +
                                   " image");
  }
  HIMM_ASSIGN_OR_RETURN(const cv::Size size, DeclaredSize(image.data, "rgb image", max_side));
  if (image.encoding == ImageEncoding::kJpeg) HIMM_RETURN_IF_ERROR(CheckJpegWhole(image.data));
  // libjpeg's DCT scaling gives ceil(side / n) pixels a side.
  auto scaled = [&](int n) {
    return cv::Size((size.width + n - 1) / n, (size.height + n - 1) / n);
  };
  int n = 1;
  if (image.encoding == ImageEncoding::kJpeg) {
    while (n < 8 && scaled(2 * n).width >= at_least.width &&
           scaled(2 * n).height >= at_least.height) {
      n *= 2;
    }
  }
  static constexpr int kFlags[9] = {
      0, cv::IMREAD_COLOR,          cv::IMREAD_REDUCED_COLOR_2, 0, cv::IMREAD_REDUCED_COLOR_4, 0, 0,
      0, cv::IMREAD_REDUCED_COLOR_8};
  HIMM_ASSIGN_OR_RETURN(cv::Mat bgr, Decode(image.data, kFlags[n], "rgb image"));
  if (bgr.size() != scaled(n)) {
    return Status::InvalidArgument("rgb image decoded to " + std::to_string(bgr.cols) + "x" +
                                   std::to_string(bgr.rows) + " pixels; its header declares " +
                                   std::to_string(size.width) + "x" + std::to_string(size.height));
  }
  return bgr;
}

Result<cv::Mat> DecodeDepth(const Image& image, int width, int height, uint32_t max_side) {
  switch (image.encoding) {
    case ImageEncoding::kPng16Mm: {
      if (!IsPng(image.data)) return Status::InvalidArgument("depth bytes are not a PNG image");
      HIMM_RETURN_IF_ERROR(DeclaredSize(image.data, "depth image", max_side).status());
      HIMM_ASSIGN_OR_RETURN(std::optional<cv::Mat> read, ReadDepthPng(image.data));
      if (read) return std::move(*read);
      // Interlaced: libpng's.
      HIMM_ASSIGN_OR_RETURN(cv::Mat raw, Decode(image.data, cv::IMREAD_UNCHANGED, "depth image"));
      if (raw.type() != CV_16UC1) {
        return Status::InvalidArgument("depth png16_mm must be a 16-bit single-channel PNG, got " +
                                       std::to_string(raw.channels()) + " channel(s) of " +
                                       std::to_string(8 * raw.elemSize1()) + " bits");
      }
      cv::Mat metres;
      raw.convertTo(metres, CV_32F, 0.001);
      return metres;
    }
    case ImageEncoding::kFloat32M: {
      const size_t expected = static_cast<size_t>(width) * static_cast<size_t>(height) * 4;
      if (width <= 0 || height <= 0 || image.data.size() != expected) {
        return Status::InvalidArgument(
            "depth f32_m holds " + std::to_string(image.data.size()) +
            " bytes, expected width*height*4 = " + std::to_string(expected));
      }
      cv::Mat metres(height, width, CV_32FC1);
      std::memcpy(metres.data, image.data.data(), expected);
      HIMM_RETURN_IF_ERROR(CheckDepthValues(metres));
      return metres;
    }
    default:
      return Status::InvalidArgument("depth encoding must be png16_mm or f32_m, not '" +
                                     std::string(ToString(image.encoding)) + "'");
  }
}

Result<Image> EncodeRgb(const cv::Mat& bgr, ImageEncoding encoding) {
  std::vector<int> params;
  const char* ext = nullptr;
  if (encoding == ImageEncoding::kJpeg) {
    ext = ".jpg";
    params = {cv::IMWRITE_JPEG_QUALITY, 90};
  } else if (encoding == ImageEncoding::kPng) {
    ext = ".png";
  } else {
    return Status::InvalidArgument("rgb can be encoded as jpeg or png only");
  }
  Image out;
  out.encoding = encoding;
  if (!cv::imencode(ext, bgr, out.data, params)) return Status::Internal("imencode failed");
  return out;
}

Result<Image> EncodeDepth(const cv::Mat& metres, ImageEncoding encoding) {
  if (metres.type() != CV_32FC1) return Status::InvalidArgument("depth must be CV_32FC1 metres");
  Image out;
  out.encoding = encoding;
  if (encoding == ImageEncoding::kFloat32M) {
    // What is no plausible reading (NaN, infinite, negative, past kMaxDepthMetres) is 0.
    cv::Mat clean = metres.clone();
    for (int r = 0; r < clean.rows; ++r) {
      float* row = clean.ptr<float>(r);
      for (int c = 0; c < clean.cols; ++c) {
        if (!(row[c] > 0.0f && row[c] <= kMaxDepthMetres)) row[c] = 0.0f;
      }
    }
    out.data.assign(clean.datastart, clean.dataend);
    return out;
  }
  if (encoding != ImageEncoding::kPng16Mm) {
    return Status::InvalidArgument("depth can be encoded as png16_mm or f32_m only");
  }
  cv::Mat mm(metres.size(), CV_16UC1);
  for (int r = 0; r < metres.rows; ++r) {
    const float* src = metres.ptr<float>(r);
    auto* dst = mm.ptr<uint16_t>(r);
    for (int c = 0; c < metres.cols; ++c) {
      const float m = src[c];
      dst[c] = (std::isfinite(m) && m > 0)
                   ? static_cast<uint16_t>(std::min(m * 1000.0f + 0.5f, 65535.0f))
                   : 0;
    }
  }
  if (!cv::imencode(".png", mm, out.data)) return Status::Internal("imencode failed");
  return out;
}

std::string Base64Encode(const uint8_t* data, size_t n) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (size_t i = 0; i < n; i += 3) {
    const uint32_t b0 = data[i];
    const uint32_t b1 = i + 1 < n ? data[i + 1] : 0;
    const uint32_t b2 = i + 2 < n ? data[i + 2] : 0;
    const uint32_t v = (b0 << 16) | (b1 << 8) | b2;
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(i + 1 < n ? kAlphabet[(v >> 6) & 63] : '=');
    out.push_back(i + 2 < n ? kAlphabet[v & 63] : '=');
  }
  return out;
}

Result<std::string> ImageDataUrl(const Image& image) {
  const char* mime = image.encoding == ImageEncoding::kJpeg  ? "image/jpeg"
                     : image.encoding == ImageEncoding::kPng ? "image/png"
                                                             : nullptr;
  if (mime == nullptr || image.empty()) {
    return Status::InvalidArgument("only JPEG and PNG colour images make data URLs, not '" +
                                   std::string(ToString(image.encoding)) + "'");
  }
  return "data:" + std::string(mime) + ";base64," +
         Base64Encode(image.data.data(), image.data.size());
}

}  // namespace himm
