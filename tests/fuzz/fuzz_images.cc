// libFuzzer target: the image decoders every observation goes through. The first byte
// picks colour JPEG (in full, and at the scale himmd decodes for its image embedder), colour
// PNG, 16-bit depth PNG (himm's reader over libdeflate, libpng for interlaced ones), raw
// float depth or the header reader.
// Images are capped at 512 pixels a side here so that each run stays fast; the cap is
// checked from the header before decoding, which is itself under test.

#include <cstdint>
#include <vector>

#include "himm/common/image_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  himm::Image image;
  image.data.assign(data + 1, data + size);
  constexpr uint32_t kMaxSide = 512;
  switch (data[0] % 5) {
    case 0:
      image.encoding = himm::ImageEncoding::kJpeg;
      (void)himm::DecodeRgb(image, kMaxSide);
      (void)himm::DecodeRgbAtLeast(image, cv::Size(128, 96), kMaxSide);
      break;
    case 1:
      image.encoding = himm::ImageEncoding::kPng;
      (void)himm::DecodeRgb(image, kMaxSide);
      break;
    case 2:
      image.encoding = himm::ImageEncoding::kPng16Mm;
      (void)himm::DecodeDepth(image, 64, 48, kMaxSide);
      break;
    case 3:
      image.encoding = himm::ImageEncoding::kFloat32M;
      (void)himm::DecodeDepth(image, 8, 8, kMaxSide);
      break;
    default:
      (void)himm::ImageHeaderSize(image.data);
  }
  return 0;
}
