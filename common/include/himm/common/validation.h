#pragma once

// Validation of everything a client sends. Each check returns INVALID_ARGUMENT (or
// RESOURCE_EXHAUSTED for size limits) naming the offending field, so the person reading the
// reply knows what to fix.

#include <cstddef>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string_view>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm {

struct ValidationLimits {
  // Largest accepted observation (images, masks, embeddings, text). Default: 16 MiB.
  size_t max_observation_bytes = 16u << 20;
  // Most regions per observation. Default: 256.
  size_t max_regions = 256;
  // Longest free text (instruction, decision log, answer). Default: 64 KiB.
  size_t max_text_bytes = 64u << 10;
  // Largest ground-truth trajectory, in points. Default: 100000.
  size_t max_trajectory_points = 100000;
  // Accepted deviation of |q| from 1. Default: 1e-3.
  double quaternion_tolerance = 1e-3;
  // Longest id (episode, environment, robot). Default: 128 bytes.
  size_t max_id_bytes = 128;
  // Plausible geometry; anything outside is refused at ingest, before it is stored, so that
  // no background work (maps, boxes) ever meets it.
  // Largest |x|, |y| or |z| of a camera position. Default: 100000 m.
  double max_coordinate_m = 1e5;
  // Farthest a camera may be (horizontally) from its episode's first observation: bounds
  // the episode's map. Default: 100 m.
  double max_map_radius_m = 100.0;
  // Largest image width or height, checked from the image header before decoding.
  // Default: 8192 pixels.
  uint32_t max_image_side = 8192;
  // Narrowest and widest field of view of the pinhole intrinsics, in both directions.
  // Default: 1 and 170 degrees.
  double min_field_of_view_deg = 1.0;
  double max_field_of_view_deg = 170.0;
  // Largest request of a service without bulk data (all but ingest_observation, recall and
  // import_rules), serialized. Default: 1 MiB.
  size_t max_request_bytes = 1u << 20;
  // Largest ingest_observation, recall or import_rules request, serialized. Default: 17 MiB
  // (max_observation_bytes and 1 MiB of headers, poses and text).
  size_t max_bulk_request_bytes = 17u << 20;
  // Most pixels of a map picture himmd draws (get_map, object histories, recall and prune
  // renders): past it the map is drawn at fewer pixels per cell. Default: 8 Mi pixels.
  size_t max_render_pixels = size_t{8} << 20;
  // Most map pictures drawn at once; more wait (up to 30 s, then UNAVAILABLE). With the
  // default pixel budget, renders hold at most about 2 x 40 MiB. Default: 2.
  size_t max_concurrent_renders = 2;
};

// Returns the declared dimension of an embedding space, or nullopt when it is unknown.
using SpaceDimension = std::function<std::optional<uint32_t>(std::string_view space)>;

// Checks an id that names something (an episode, environment, robot or rule): 1..max_id_bytes
// of [A-Za-z0-9._:-], beginning with a letter or digit, without "..". An id is never a path:
// tools make file names and topics of ids, so no id can be "..", "/etc/passwd" or hold a
// control character. `field` names it in the message.
Status ValidateId(std::string_view id, std::string_view field, const ValidationLimits& limits);

// Checks an id that refers to something already stored, for deleting it: 1..max_id_bytes
// without control characters, so that an id stored before ids were names (when '/' was
// allowed) can still be removed.
Status ValidateStoredId(std::string_view id, std::string_view field,
                        const ValidationLimits& limits);

// Checks a request header's client_id: 1..max_id_bytes of [A-Za-z0-9._:/-] (clients name
// themselves after ROS 2 node paths).
Status ValidateClientId(std::string_view id, std::string_view field,
                        const ValidationLimits& limits);

// Checks a region's pixel box (`field` names it): finite, not negative, inside the image of
// `k` (half a pixel of slack).
Status ValidateRegionBox(const Box2D& box, const std::string& field, const Intrinsics& k);

// Checks a free text (`field` names it): at most max_text_bytes, UTF-8 without NUL.
Status ValidateText(std::string_view text, std::string_view field, const ValidationLimits& limits);

// Checks a query's free text (an instruction, a question): at most max_text_bytes, and not
// blank.
Status ValidateQueryText(std::string_view text, const ValidationLimits& limits);

// Checks a new episode as sent to BeginEpisode (its episode_id may be empty).
Status ValidateNewEpisode(const Episode& episode, const ValidationLimits& limits);

// Checks an episode's outcome as sent to EndEpisode.
Status ValidateOutcome(const Outcome& outcome, const ValidationLimits& limits);

// Approximate wire size of an observation: image, mask and embedding bytes plus text.
size_t ObservationPayloadBytes(const Observation& obs);

// Checks an observation completely, decoding its images: size limit, finite pose and unit
// quaternion, intrinsics consistent with the image sizes, decodable RGB and depth, regions
// (finite boxes inside the image, masks of the image size), and embedding sizes against
// `dimension_of`.
// The images validation decoded, handed on so that nobody decodes them twice.
struct DecodedImages {
  // Set by the caller: how large `bgr` must be for what reads it (DecodeRgbAtLeast); the
  // default decodes a JPEG at 1/8, enough to check it.
  cv::Size bgr_at_least;
  cv::Mat bgr;    // CV_8UC3, at least `bgr_at_least` (a JPEG at a DCT scale, a PNG in full)
  cv::Mat depth;  // CV_32FC1 metres, empty when the observation has no depth
  std::vector<cv::Mat> masks;  // CV_8UC1, one per region, empty for a region without a mask
};

Status ValidateObservation(const Observation& obs, const ValidationLimits& limits,
                           const SpaceDimension& dimension_of, DecodedImages* decoded = nullptr);

}  // namespace himm
