#pragma once

// Built-in, offline, deterministic embedders: the default providers of embedding spaces when
// no model endpoint is configured.
//
//  - himm-image-v1 (256-d): what a place looks like. Colour layout (HSV histograms of the whole
//    image and of its four quadrants) and structure (gradient-orientation histograms of the
//    quadrants), square-rooted (Hellinger) and L2-normalised, so the dot product of two
//    embeddings is their cosine similarity. Two views of the same place share colours and
//    edges in similar parts of the image; views of different places do not.
//  - himm-text-v1 (256-d): hashed character 3- to 5-grams of the lower-cased words (with word
//    boundaries) plus hashed whole words, signed feature hashing, L2-normalised; function
//    words ("the", "is", "in", ...) count a fifth. Catches shared words and morphology
//    ("fridge" ~ "fridges"); of synonyms only the everyday household ones in a small table
//    ("fridge" = "refrigerator", "couch" = "sofa", "tv" = "television"), each counted as its
//    canonical word with a trace of its own spelling.

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::server {

inline constexpr std::string_view kBuiltinImageSpace = "himm-image-v1";
inline constexpr std::string_view kBuiltinTextSpace = "himm-text-v1";
inline constexpr uint32_t kBuiltinImageDimension = 256;
inline constexpr uint32_t kBuiltinTextDimension = 256;

// The size the built-in image embedder resizes every image to: a larger decode is wasted.
inline constexpr int kBuiltinImageInputWidth = 128;
inline constexpr int kBuiltinImageInputHeight = 96;

// Embeds a BGR image (any size). INVALID_ARGUMENT for an empty or non-8-bit image.
Result<Embedding> EmbedImage(const cv::Mat& bgr);
// Embeds text; empty text gives the zero vector.
Embedding EmbedText(std::string_view text);
// The axis-aligned 3D box (environment frame) of the depth pixels inside `mask` (8-bit,
// image-sized; empty = the whole `box`), back-projected with the pose: the 5th to 95th
// percentile of each coordinate, so stray background pixels at the edges do not inflate it.
// A box of more than `max_samples` pixels is read on a regular grid of about that many (the
// percentiles of 20,000 depth pixels are those of all of them to well under a sensor's
// noise; a 640 x 480 frame's large boxes cost a tenth). nullopt when fewer than 10 valid
// depth pixels fall inside.
inline constexpr size_t kRegionBoxMaxSamples = 20000;
std::optional<Box3D> RegionBox3D(const cv::Mat& depth_m, const Intrinsics& k, const Pose& pose,
                                 const Box2D& box, const cv::Mat& mask,
                                 size_t max_samples = kRegionBoxMaxSamples);

// Cosine similarity of two vectors of the same size (0 when either is zero).
float Cosine(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace himm::server
