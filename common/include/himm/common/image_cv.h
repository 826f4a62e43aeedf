#pragma once

// himm::RawImage seen as an OpenCV matrix and back: inside himm only (not installed).

#include <opencv2/core.hpp>

#include "himm/common/raw_image.h"

namespace himm {

inline int CvType(PixelFormat f) {
  switch (f) {
    case PixelFormat::kGray8:
      return CV_8UC1;
    case PixelFormat::kBgr8:
      return CV_8UC3;
    case PixelFormat::kDepth32F:
      return CV_32FC1;
  }
  return CV_8UC1;
}

// A matrix over the image's pixels, no copy: valid while the image lives and keeps its size.
inline cv::Mat MatOf(RawImage& image) {
  if (image.empty()) return {};
  return cv::Mat(image.height, image.width, CvType(image.format), image.data.data());
}
// The same, read-only by contract: the matrix must not be written through.
inline cv::Mat MatOf(const RawImage& image) { return MatOf(const_cast<RawImage&>(image)); }

// The pixels of `mat` (CV_8UC1, CV_8UC3 or CV_32FC1) copied into an RawImage; an empty RawImage
// for an empty matrix or another type.
inline RawImage ImageOf(const cv::Mat& mat) {
  PixelFormat format;
  switch (mat.type()) {
    case CV_8UC1:
      format = PixelFormat::kGray8;
      break;
    case CV_8UC3:
      format = PixelFormat::kBgr8;
      break;
    case CV_32FC1:
      format = PixelFormat::kDepth32F;
      break;
    default:
      return {};
  }
  if (mat.empty()) return {};
  RawImage image(mat.cols, mat.rows, format);
  cv::Mat pixels = MatOf(image);
  mat.copyTo(pixels);  // same size and type: into the image's own buffer
  return image;
}

}  // namespace himm
