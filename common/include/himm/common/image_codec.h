#pragma once

// Encoding and decoding of the image payloads carried by observations.

#include <opencv2/core.hpp>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm {

// Largest image side decoded unless the caller says otherwise (ValidationLimits has the
// configured one).
inline constexpr uint32_t kDefaultMaxImageSide = 8192;

// The width and height a JPEG or PNG declares in its header, read without decoding it.
// INVALID_ARGUMENT when the header is missing or corrupt.
Result<cv::Size> ImageHeaderSize(const std::vector<uint8_t>& bytes);

// Decodes a JPEG or PNG colour image into an 8-bit BGR matrix.
// Fails with INVALID_ARGUMENT when the bytes do not match the declared encoding, declare more
// than `max_side` pixels on a side (checked from the header, before anything is decoded), or
// cannot be decoded.
Result<cv::Mat> DecodeRgb(const Image& image, uint32_t max_side = kDefaultMaxImageSide);

// As DecodeRgb, for a reader that needs only `at_least` pixels a side: a JPEG decodes at the
// smallest of its DCT scales (1/2, 1/4, 1/8; ceil(side / n) pixels) that keeps that many, for
// a fraction of the cost of a full decode; a PNG decodes in full. Every entropy-coded block is
// still parsed at any scale, so a damaged JPEG is refused as at full size; {0, 0} decodes
// at 1/8, for a caller that only checks the image. A JPEG must be whole: one without scan
// data, or that ends before its end-of-image marker (a truncated file, which libjpeg would
// decode with grey filling the missing part), is refused.
Result<cv::Mat> DecodeRgbAtLeast(const Image& image, cv::Size at_least,
                                 uint32_t max_side = kDefaultMaxImageSide);

// The farthest plausible depth reading, in metres: well past what RGB-D cameras and
// lidar-projected depth report, far short of values that are garbage (1e38).
constexpr float kMaxDepthMetres = 1000.0f;

// Decodes a depth image into CV_32FC1 metres (0 = no reading). "png16_mm" must be a 16-bit
// single-channel PNG of at most `max_side` pixels a side (read by himm's own PNG reader over
// libdeflate, interlaced ones by libpng); "f32_m" must hold exactly
// width*height little-endian floats, so the expected size is needed, each finite and within
// 0..kMaxDepthMetres (0 marks no reading, as in png16_mm). Fails with INVALID_ARGUMENT
// otherwise.
Result<cv::Mat> DecodeDepth(const Image& image, int width, int height,
                            uint32_t max_side = kDefaultMaxImageSide);

// Encodes an 8-bit BGR (or grey) matrix as JPEG (quality 90) or PNG.
Result<Image> EncodeRgb(const cv::Mat& bgr, ImageEncoding encoding);

// Encodes CV_32FC1 metres as a 16-bit millimetre PNG (values clamped to 0..65.535 m, NaN
// and negatives become 0) or as raw float32 (what is no plausible reading, 0).
Result<Image> EncodeDepth(const cv::Mat& metres, ImageEncoding encoding);

// The image as a data URL ("data:image/jpeg;base64,..." or "data:image/png;base64,..."), the
// form OpenAI-compatible endpoints take images in. INVALID_ARGUMENT for a non-colour encoding.
Result<std::string> ImageDataUrl(const Image& image);
// Standard base64 (RFC 4648, with padding).
std::string Base64Encode(const uint8_t* data, size_t n);

// Guesses the encoding of a colour image file from its magic bytes (JPEG or PNG).
ImageEncoding SniffRgbEncoding(const std::vector<uint8_t>& bytes);

}  // namespace himm
