#include "himm/common/validation.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "himm/common/image_codec.h"
#include "himm/common/text.h"

namespace himm {
namespace {

std::string Str(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

Status CheckFinite(double v, const std::string& field) {
  if (std::isnan(v)) return Status::InvalidArgument(field + " is NaN");
  if (std::isinf(v)) return Status::InvalidArgument(field + " is infinite");
  return Status::Ok();
}

Status CheckPoint(const Eigen::Vector3d& p, const std::string& field) {
  HIMM_RETURN_IF_ERROR(CheckFinite(p.x(), field + ".x"));
  HIMM_RETURN_IF_ERROR(CheckFinite(p.y(), field + ".y"));
  return CheckFinite(p.z(), field + ".z");
}

Status CheckPose(const Pose& pose, const ValidationLimits& limits) {
  HIMM_RETURN_IF_ERROR(CheckPoint(pose.position, "pose.position"));
  if (pose.position.cwiseAbs().maxCoeff() > limits.max_coordinate_m) {
    return Status::InvalidArgument("pose.position (" + Str(pose.position.x()) + ", " +
                                   Str(pose.position.y()) + ", " + Str(pose.position.z()) +
                                   ") is farther than limits.max_coordinate_m (" +
                                   Str(limits.max_coordinate_m) + " m) from the origin");
  }
  const auto& q = pose.orientation;
  HIMM_RETURN_IF_ERROR(CheckFinite(q.x(), "pose.orientation.x"));
  HIMM_RETURN_IF_ERROR(CheckFinite(q.y(), "pose.orientation.y"));
  HIMM_RETURN_IF_ERROR(CheckFinite(q.z(), "pose.orientation.z"));
  HIMM_RETURN_IF_ERROR(CheckFinite(q.w(), "pose.orientation.w"));
  const double norm = q.norm();
  if (std::abs(norm - 1.0) > limits.quaternion_tolerance) {
    return Status::InvalidArgument("pose.orientation is not a unit quaternion (|q| = " + Str(norm) +
                                   ", tolerance " + Str(limits.quaternion_tolerance) + ")");
  }
  return Status::Ok();
}

Status CheckIntrinsics(const Intrinsics& k, const ValidationLimits& limits) {
  if (k.width == 0 || k.height == 0) {
    return Status::InvalidArgument("intrinsics.width and intrinsics.height must be positive");
  }
  if (k.width > limits.max_image_side || k.height > limits.max_image_side) {
    return Status::InvalidArgument("intrinsics say " + std::to_string(k.width) + "x" +
                                   std::to_string(k.height) + " pixels; limits.max_image_side is " +
                                   std::to_string(limits.max_image_side));
  }
  for (auto [v, name] : {std::pair{k.fx, "fx"}, {k.fy, "fy"}, {k.cx, "cx"}, {k.cy, "cy"}}) {
    HIMM_RETURN_IF_ERROR(CheckFinite(v, std::string("intrinsics.") + name));
  }
  if (k.fx <= 0 || k.fy <= 0) {
    return Status::InvalidArgument("intrinsics.fx and intrinsics.fy must be positive, got " +
                                   Str(k.fx) + " and " + Str(k.fy));
  }
  if (k.cx < 0 || k.cx > k.width || k.cy < 0 || k.cy > k.height) {
    return Status::InvalidArgument("intrinsics principal point (" + Str(k.cx) + ", " + Str(k.cy) +
                                   ") lies outside the " + std::to_string(k.width) + "x" +
                                   std::to_string(k.height) + " image");
  }
  // Field of view across the image through the principal point, in degrees.
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  const double fov_x = (std::atan(k.cx / k.fx) + std::atan((k.width - k.cx) / k.fx)) * kDeg;
  const double fov_y = (std::atan(k.cy / k.fy) + std::atan((k.height - k.cy) / k.fy)) * kDeg;
  for (auto [fov, axis] : {std::pair{fov_x, "horizontal"}, {fov_y, "vertical"}}) {
    if (fov < limits.min_field_of_view_deg || fov > limits.max_field_of_view_deg) {
      return Status::InvalidArgument(
          std::string("intrinsics give a ") + axis + " field of view of " + Str(fov) +
          " degrees, outside limits.min/max_field_of_view_deg (" +
          Str(limits.min_field_of_view_deg) + " to " + Str(limits.max_field_of_view_deg) +
          "); fx = " + Str(k.fx) + ", fy = " + Str(k.fy) + " are not a pinhole camera's");
    }
  }
  return Status::Ok();
}

// The size an image's header declares must be the intrinsics' before the image is decoded.
// A header that cannot be read is left to the decoder to report.
Status CheckHeaderSize(const std::vector<uint8_t>& bytes, const Intrinsics& k,
                       const std::string& what) {
  auto size = ImageHeaderSize(bytes);
  if (!size.ok()) return Status::Ok();
  if (size->width != static_cast<int>(k.width) || size->height != static_cast<int>(k.height)) {
    return Status::InvalidArgument(what + " is " + std::to_string(size->width) + "x" +
                                   std::to_string(size->height) + " but intrinsics say " +
                                   std::to_string(k.width) + "x" + std::to_string(k.height));
  }
  return Status::Ok();
}

Status CheckSize(const cv::Mat& m, const Intrinsics& k, std::string_view what) {
  if (m.cols != static_cast<int>(k.width) || m.rows != static_cast<int>(k.height)) {
    return Status::InvalidArgument(std::string(what) + " is " + std::to_string(m.cols) + "x" +
                                   std::to_string(m.rows) + " but intrinsics say " +
                                   std::to_string(k.width) + "x" + std::to_string(k.height));
  }
  return Status::Ok();
}

Status CheckEmbedding(const Embedding& e, const std::string& field,
                      const SpaceDimension& dimension_of) {
  if (e.space.empty()) {
    if (!e.values.empty()) {
      return Status::InvalidArgument(field + " has values but no space name");
    }
    return Status::Ok();
  }
  const auto dim = dimension_of(e.space);
  if (!dim) {
    return Status::InvalidArgument(field + ".space '" + e.space +
                                   "' is not a declared embedding space");
  }
  if (e.values.size() != *dim) {
    return Status::InvalidArgument(field + " has " + std::to_string(e.values.size()) +
                                   " values but space '" + e.space + "' is " +
                                   std::to_string(*dim) + "-dimensional");
  }
  for (size_t i = 0; i < e.values.size(); ++i) {
    if (!std::isfinite(e.values[i])) {
      return Status::InvalidArgument(field + ".values[" + std::to_string(i) + "] is not finite");
    }
  }
  return Status::Ok();
}

// `mask`: the region's mask, decoded (empty when it has none).
Status CheckRegion(const Region& r, const std::string& field, const Intrinsics& k,
                   const ValidationLimits& limits, const SpaceDimension& dimension_of,
                   cv::Mat& mask) {
  HIMM_RETURN_IF_ERROR(ValidateText(r.label, field + ".label", limits));
  if (!r.source.empty()) {
    return Status::InvalidArgument(field + ".source is '" + r.source +
                                   "'; it is himmd's to set, on regions it proposed: a robot's "
                                   "regions leave it empty");
  }
  HIMM_RETURN_IF_ERROR(CheckFinite(r.score, field + ".score"));
  HIMM_RETURN_IF_ERROR(ValidateRegionBox(r.box, field + ".box", k));
  if (!r.mask_png.empty()) {
    if (SniffRgbEncoding(r.mask_png) != ImageEncoding::kPng) {
      return Status::InvalidArgument(field + ".mask_png is not a PNG image");
    }
    HIMM_RETURN_IF_ERROR(CheckHeaderSize(r.mask_png, k, field + ".mask_png"));
    try {
      mask = cv::imdecode(r.mask_png, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception&) {
    }
    if (mask.empty() || mask.depth() != CV_8U || mask.channels() != 1) {
      return Status::InvalidArgument(field + ".mask_png is not an 8-bit single-channel PNG");
    }
    HIMM_RETURN_IF_ERROR(CheckSize(mask, k, field + ".mask_png"));
  }
  if (r.box_3d) {
    HIMM_RETURN_IF_ERROR(CheckPoint(r.box_3d->min, field + ".box_3d.min"));
    HIMM_RETURN_IF_ERROR(CheckPoint(r.box_3d->max, field + ".box_3d.max"));
    if ((r.box_3d->max.array() < r.box_3d->min.array()).any()) {
      return Status::InvalidArgument(field + ".box_3d has max below min");
    }
  }
  return CheckEmbedding(r.embedding, field + ".embedding", dimension_of);
}

}  // namespace

Status ValidateText(std::string_view text, std::string_view field, const ValidationLimits& limits) {
  if (text.size() > limits.max_text_bytes) {
    return Status::InvalidArgument(std::string(field) + " is " + std::to_string(text.size()) +
                                   " bytes, over the limit of " +
                                   std::to_string(limits.max_text_bytes));
  }
  if (auto problem = TextProblem(text)) {
    return Status::InvalidArgument(std::string(field) + " " + *problem);
  }
  return Status::Ok();
}

Status ValidateQueryText(std::string_view text, const ValidationLimits& limits) {
  if (text.size() > limits.max_text_bytes) {
    return Status::InvalidArgument("text has " + std::to_string(text.size()) +
                                   " bytes; the limit is " + std::to_string(limits.max_text_bytes));
  }
  if (text.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    return Status::InvalidArgument("text is empty; say what to look for");
  }
  return Status::Ok();
}

namespace {

bool IsIdChar(char c, bool slash) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == ':' || c == '-' || (slash && c == '/');
}

Status CheckIdLength(std::string_view id, std::string_view field, const ValidationLimits& limits) {
  if (id.empty()) return Status::InvalidArgument(std::string(field) + " is empty");
  if (id.size() > limits.max_id_bytes) {
    return Status::InvalidArgument(std::string(field) + " is longer than " +
                                   std::to_string(limits.max_id_bytes) + " bytes");
  }
  return Status::Ok();
}

}  // namespace

Status ValidateId(std::string_view id, std::string_view field, const ValidationLimits& limits) {
  HIMM_RETURN_IF_ERROR(CheckIdLength(id, field, limits));
  const bool chars_ok =
      std::all_of(id.begin(), id.end(), [](char c) { return IsIdChar(c, false); });
  const bool starts_ok = std::isalnum(static_cast<unsigned char>(id.front())) != 0;
  if (!chars_ok || !starts_ok || id.find("..") != std::string_view::npos) {
    return Status::InvalidArgument(
        std::string(field) + " " + Printable(id) +
        " is not a name: an id holds letters, digits and . _ : - only, begins with a letter or "
        "digit and has no '..' (it names files and topics, so it can never be a path)");
  }
  return Status::Ok();
}

Status ValidateStoredId(std::string_view id, std::string_view field,
                        const ValidationLimits& limits) {
  HIMM_RETURN_IF_ERROR(CheckIdLength(id, field, limits));
  for (char c : id) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      return Status::InvalidArgument(std::string(field) + " " + Printable(id) +
                                     " holds a control character");
    }
  }
  return Status::Ok();
}

Status ValidateClientId(std::string_view id, std::string_view field,
                        const ValidationLimits& limits) {
  HIMM_RETURN_IF_ERROR(CheckIdLength(id, field, limits));
  if (!std::all_of(id.begin(), id.end(), [](char c) { return IsIdChar(c, true); })) {
    return Status::InvalidArgument(std::string(field) + " " + Printable(id) +
                                   " may only hold letters, digits and . _ : / -");
  }
  return Status::Ok();
}

Status ValidateNewEpisode(const Episode& e, const ValidationLimits& limits) {
  if (!e.episode_id.empty()) HIMM_RETURN_IF_ERROR(ValidateId(e.episode_id, "episode_id", limits));
  HIMM_RETURN_IF_ERROR(ValidateId(e.environment_id, "environment_id", limits));
  HIMM_RETURN_IF_ERROR(ValidateId(e.robot_id, "robot_id", limits));
  HIMM_RETURN_IF_ERROR(ValidateText(e.instruction, "instruction", limits));
  HIMM_RETURN_IF_ERROR(ValidateText(e.ground_truth_answer, "ground_truth_answer", limits));
  HIMM_RETURN_IF_ERROR(ValidateText(e.category, "category", limits));
  if (e.start_ns < 0) return Status::InvalidArgument("start_ns is negative");
  if (e.ground_truth_trajectory.size() > limits.max_trajectory_points) {
    return Status::InvalidArgument(
        "ground_truth_trajectory has " + std::to_string(e.ground_truth_trajectory.size()) +
        " points, over the limit of " + std::to_string(limits.max_trajectory_points));
  }
  for (size_t i = 0; i < e.ground_truth_trajectory.size(); ++i) {
    HIMM_RETURN_IF_ERROR(CheckPoint(e.ground_truth_trajectory[i],
                                    "ground_truth_trajectory[" + std::to_string(i) + "]"));
  }
  return Status::Ok();
}

Status ValidateOutcome(const Outcome& o, const ValidationLimits& limits) {
  HIMM_RETURN_IF_ERROR(ValidateText(o.answer, "outcome.answer", limits));
  HIMM_RETURN_IF_ERROR(CheckFinite(o.path_length, "outcome.path_length"));
  if (o.path_length < 0) return Status::InvalidArgument("outcome.path_length is negative");
  return Status::Ok();
}

size_t ObservationPayloadBytes(const Observation& obs) {
  size_t n = obs.rgb.data.size() + obs.depth.data.size() + obs.decision_log.size() +
             obs.global_embedding.values.size() * sizeof(float);
  for (const Region& r : obs.regions) {
    n += r.mask_png.size() + r.label.size() + r.embedding.values.size() * sizeof(float);
  }
  return n;
}

Status ValidateObservation(const Observation& obs, const ValidationLimits& limits,
                           const SpaceDimension& dimension_of, DecodedImages* decoded) {
  const size_t bytes = ObservationPayloadBytes(obs);
  if (bytes > limits.max_observation_bytes) {
    return Status::ResourceExhausted("observation payload is " + std::to_string(bytes) +
                                     " bytes, over the configured limit of " +
                                     std::to_string(limits.max_observation_bytes));
  }
  HIMM_RETURN_IF_ERROR(ValidateId(obs.episode_id, "episode_id", limits));
  if (obs.stamp_ns < 0) return Status::InvalidArgument("stamp_ns is negative");
  HIMM_RETURN_IF_ERROR(CheckPose(obs.pose, limits));
  HIMM_RETURN_IF_ERROR(CheckIntrinsics(obs.intrinsics, limits));
  HIMM_RETURN_IF_ERROR(ValidateText(obs.decision_log, "decision_log", limits));
  if (obs.regions.size() > limits.max_regions) {
    return Status::InvalidArgument("observation has " + std::to_string(obs.regions.size()) +
                                   " regions, over the limit of " +
                                   std::to_string(limits.max_regions));
  }

  if (obs.rgb.empty()) return Status::InvalidArgument("rgb image is missing");
  if (obs.rgb.encoding == ImageEncoding::kJpeg || obs.rgb.encoding == ImageEncoding::kPng) {
    HIMM_RETURN_IF_ERROR(CheckHeaderSize(obs.rgb.data, obs.intrinsics, "rgb image"));
  }
  // Decoded only as large as its reader needs: the header's size is the image's (checked
  // above), and DecodeRgbAtLeast checks that the pixels decode to it.
  HIMM_ASSIGN_OR_RETURN(
      cv::Mat rgb,
      DecodeRgbAtLeast(obs.rgb, decoded != nullptr ? decoded->bgr_at_least : cv::Size(),
                       limits.max_image_side));
  cv::Mat depth;
  if (!obs.depth.empty()) {
    if (obs.depth.encoding == ImageEncoding::kPng16Mm) {
      HIMM_RETURN_IF_ERROR(CheckHeaderSize(obs.depth.data, obs.intrinsics, "depth image"));
    }
    HIMM_ASSIGN_OR_RETURN(depth, DecodeDepth(obs.depth, obs.intrinsics.width, obs.intrinsics.height,
                                             limits.max_image_side));
    HIMM_RETURN_IF_ERROR(CheckSize(depth, obs.intrinsics, "depth image"));
  }

  HIMM_RETURN_IF_ERROR(CheckEmbedding(obs.global_embedding, "global_embedding", dimension_of));
  std::vector<cv::Mat> masks(obs.regions.size());
  for (size_t i = 0; i < obs.regions.size(); ++i) {
    HIMM_RETURN_IF_ERROR(CheckRegion(obs.regions[i], "regions[" + std::to_string(i) + "]",
                                     obs.intrinsics, limits, dimension_of, masks[i]));
  }
  if (decoded != nullptr) {
    decoded->bgr = std::move(rgb);
    decoded->depth = std::move(depth);
    decoded->masks = std::move(masks);
  }
  return Status::Ok();
}

Status ValidateRegionBox(const Box2D& b, const std::string& field, const Intrinsics& k) {
  for (auto [v, name] :
       {std::pair{b.x, "x"}, {b.y, "y"}, {b.width, "width"}, {b.height, "height"}}) {
    HIMM_RETURN_IF_ERROR(CheckFinite(v, field + "." + name));
  }
  const auto width = static_cast<float>(k.width);
  const auto height = static_cast<float>(k.height);
  if (b.width < 0 || b.height < 0 || b.x < 0 || b.y < 0 || b.x + b.width > width + 0.5f ||
      b.y + b.height > height + 0.5f) {
    return Status::InvalidArgument(field + " (" + Str(b.x) + ", " + Str(b.y) + ", " + Str(b.width) +
                                   "x" + Str(b.height) + ") is not inside the " +
                                   std::to_string(k.width) + "x" + std::to_string(k.height) +
                                   " image");
  }
  return Status::Ok();
}

}  // namespace himm
