#pragma once

// A picture of himm's own: contiguous rows of pixels in one of the formats the agent and the
// map use. The SDK's interfaces carry images in this type, so that a robot's code needs no
// imaging library of ours; inside himm it is viewed as an OpenCV matrix without a copy
// (himm/common/image_cv.h).

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

namespace himm {

enum class PixelFormat : uint8_t {
  kGray8 = 0,     // one byte a pixel
  kBgr8 = 1,      // blue, green, red bytes
  kDepth32F = 2,  // a float a pixel: metres, 0 = no reading
};

constexpr size_t BytesPerPixel(PixelFormat f) {
  switch (f) {
    case PixelFormat::kGray8:
      return 1;
    case PixelFormat::kBgr8:
      return 3;
    case PixelFormat::kDepth32F:
      return 4;
  }
  return 1;
}

// Rows top (row 0) to bottom, each `width` pixels with no padding.
struct RawImage {
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::kGray8;
  std::vector<uint8_t> data;  // width x height x BytesPerPixel(format) bytes

  RawImage() = default;
  // `width` x `height` pixels of `format`, every byte `fill`.
  RawImage(int width, int height, PixelFormat format, uint8_t fill = 0)
      : width(width),
        height(height),
        format(format),
        data(static_cast<size_t>(width < 0 ? 0 : width) * (height < 0 ? 0 : height) *
                 BytesPerPixel(format),
             fill) {}

  bool empty() const { return width <= 0 || height <= 0; }
  size_t row_bytes() const { return static_cast<size_t>(width) * BytesPerPixel(format); }
  const uint8_t* row(int y) const { return data.data() + static_cast<size_t>(y) * row_bytes(); }
  uint8_t* row(int y) { return data.data() + static_cast<size_t>(y) * row_bytes(); }

  // A depth image's reading at column x, row y (metres; 0 = none).
  float depth(int x, int y) const {
    float d;
    std::memcpy(&d, row(y) + static_cast<size_t>(x) * sizeof(float), sizeof d);
    return d;
  }
};

}  // namespace himm
