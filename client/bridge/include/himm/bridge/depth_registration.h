#pragma once

// Depth registered to colour for a camera whose driver publishes depth in its own optical
// frame (not aligned to colour): every depth reading is lifted to 3D through the depth
// camera's intrinsics, moved into the colour camera's frame by the transform between the two
// (from /tf_static, usually), and projected through the colour camera's intrinsics; where
// several land on one colour pixel the nearest is kept, and a colour pixel no reading lands on
// has none (0). Lens distortion is not undone: both images are taken as rectified.

#include <opencv2/core.hpp>

#include "himm/bridge/transform_buffer.h"
#include "himm/common/types.h"

namespace himm::bridge {

// `depth_m` (CV_32FC1 metres at `depth_k`'s size, 0 = no reading) as the colour camera at
// `colour_k` would see it; `colour_from_depth` maps points in the depth optical frame into the
// colour optical frame.
cv::Mat RegisterDepth(const cv::Mat& depth_m, const Intrinsics& depth_k, const Intrinsics& colour_k,
                      const Rigid& colour_from_depth);

}  // namespace himm::bridge
