#pragma once

// The reader of "png16_mm" depth images himmd runs on every observation: the PNG container
// parsed here, the pixels inflated by libdeflate (about 2.3x faster than libpng with zlib on a
// 640x480 depth image, docs/benchmarks.md).

#include <cstdint>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "himm/common/status.h"

namespace himm {

// Decodes a 16-bit greyscale, non-interlaced PNG of millimetres into CV_32FC1 metres. Checks
// what libpng checks: chunk lengths inside the bytes, the CRC of every critical chunk, IHDR
// first and valid, IDAT chunks consecutive, an IEND, a zlib stream (with its Adler-32) that
// inflates to exactly the declared rows, and a known filter on every row. The declared size
// must already have been checked against the caller's limit; it is also checked against what
// the compressed bytes can hold before anything is allocated for the pixels.
//
// Returns std::nullopt for a valid PNG of the right kind that this reader leaves to libpng
// (interlaced); INVALID_ARGUMENT for another bit depth or colour type, and for bytes no
// decoder could read.
Result<std::optional<cv::Mat>> ReadDepthPng(const std::vector<uint8_t>& bytes);

}  // namespace himm
