#include "himm/server/object_tracker.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>
#include <sstream>
#include <tuple>

#include "himm/server/decomposition.h"
#include "himm/server/embedders.h"

namespace himm::server {
namespace {

// One absence is good evidence but a detector misses objects: each absence since the last
// sighting leaves this share of doubt.
constexpr double kDoubtPerAbsence = 0.3;

// A region of a view as association reads it: its category (empty for a place, which is no
// object) and attributes from the label, and where its box is.
struct ParsedRegion {
  std::string label;
  std::vector<std::string> attributes;
  Eigen::Vector3d centre;
};

// The cost of taking `r` (category `label`, `attributes`) as a sighting of `inst`; none when
// it cannot be that instance.
std::optional<double> MatchCost(const ObjectInstance& inst, const std::string& label,
                                const std::vector<std::string>& attributes, const StoredRegion& r,
                                const ObjectOptions& o) {
  if (inst.label != label) return std::nullopt;
  const double d = (inst.box.centre() - r.box.centre()).norm();
  if (!(d <= o.match_distance_m)) return std::nullopt;
  double cost = d / o.match_distance_m;
  // Detectors misread colours, the more the farther the object: another reading where an
  // instance stands is a vote against its attributes, and a dearer match than one that agrees
  // (so that a red and a blue armchair seen side by side stay two) — unless the detector's
  // attributes are to be trusted (a negative cost).
  if (!AttributesAgree(inst.attributes, attributes)) {
    if (o.attribute_mismatch_cost < 0) return std::nullopt;
    cost += o.attribute_mismatch_cost;
  }
  if (!inst.embedding.space.empty() && inst.embedding.space == r.embedding.space) {
    const float cos = Cosine(inst.embedding.values, r.embedding.values);
    if (cos < o.match_cosine) return std::nullopt;
    cost += 1.0 - cos;
  }
  return cost;
}

// The median depth reading over the middle of `box`'s projection, or none without readings.
std::optional<double> DepthAt(const cv::Mat& depth, double u, double v, double half_px) {
  std::vector<float> readings;
  const int step = std::max(1, static_cast<int>(half_px / 4));
  for (int dv = -static_cast<int>(half_px); dv <= static_cast<int>(half_px); dv += step) {
    for (int du = -static_cast<int>(half_px); du <= static_cast<int>(half_px); du += step) {
      const int x = static_cast<int>(u) + du, y = static_cast<int>(v) + dv;
      if (x < 0 || y < 0 || x >= depth.cols || y >= depth.rows) continue;
      const float d = depth.at<float>(y, x);
      if (d > 0 && std::isfinite(d)) readings.push_back(d);
    }
  }
  if (readings.empty()) return std::nullopt;
  auto mid = readings.begin() + static_cast<std::ptrdiff_t>(readings.size() / 2);
  std::nth_element(readings.begin(), mid, readings.end());
  return *mid;
}

// What a view shows of the place of an instance's box.
enum class PlaceSeen {
  kNotShown,  // out of range or of the image, occluded, or no depth there
  kEmpty,     // the depth reads farther than the box, or another object is detected there
  kAsItWas,   // the depth reads at the box and nothing is detected there
};

// What `view` shows of `inst`'s place: in range and inside the image, the depth there read
// farther than the box (the space it filled is free) or at the box where the view detected
// another object (something else stands there now) is kEmpty; a nearer reading is something
// in front of it (kNotShown); a reading at the box with nothing detected near it is kAsItWas
// (the object missed by the detector, or never there). A region of the instance's own kind
// near it (taken for another instance) leaves the place kNotShown. `world_to_camera` is the
// view's rotation, inverted; `regions` the view's, parsed.
PlaceSeen LookAtPlace(const MapInput& view, const cv::Mat& depth_m,
                      const Eigen::Matrix3d& world_to_camera,
                      const std::vector<ParsedRegion>& regions, const ObjectInstance& inst,
                      const ObjectOptions& o) {
  const Eigen::Vector3d offset = inst.box.centre() - view.pose.position;
  if (!(offset.norm() <= o.absence_range_m)) return PlaceSeen::kNotShown;
  const Intrinsics& k = view.intrinsics;
  const Eigen::Vector3d p = world_to_camera * offset;
  if (!(p.z() > 0.1)) return PlaceSeen::kNotShown;
  const double u = k.fx * p.x() / p.z() + k.cx, v = k.fy * p.y() / p.z() + k.cy;
  const double mu = o.absence_image_margin * k.width, mv = o.absence_image_margin * k.height;
  if (!(u >= mu && u <= k.width - mu && v >= mv && v <= k.height - mv)) {
    return PlaceSeen::kNotShown;
  }
  // The middle third of the box's projected size, at most 8 pixels either way.
  const double size = (inst.box.max - inst.box.min).norm();
  const double half_px = std::clamp(k.fx * size / p.z() / 6, 0.0, 8.0);
  const std::optional<double> reading = DepthAt(depth_m, u, v, half_px);
  // In front of the box's nearest corner: something stands between the camera and the place.
  double nearest = p.z();
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1) ? inst.box.max.x() : inst.box.min.x(),
                                 (c & 2) ? inst.box.max.y() : inst.box.min.y(),
                                 (c & 4) ? inst.box.max.z() : inst.box.min.z());
    nearest = std::min(nearest, (world_to_camera * (corner - view.pose.position)).z());
  }
  if (!reading || *reading < nearest - o.occlusion_tolerance_m) return PlaceSeen::kNotShown;
  if (*reading > p.z() + o.occlusion_tolerance_m) return PlaceSeen::kEmpty;
  PlaceSeen seen = PlaceSeen::kAsItWas;
  for (const ParsedRegion& r : regions) {
    if (r.label.empty() || !((r.centre - inst.box.centre()).norm() <= o.match_distance_m)) {
      continue;
    }
    if (r.label != inst.label) return PlaceSeen::kEmpty;
    seen = PlaceSeen::kNotShown;
  }
  return seen;
}

void NoteSighting(ObjectInstance& inst, const StoredRegion& r,
                  const std::vector<std::string>& attributes, int64_t stamp_ns) {
  if (stamp_ns >= inst.last_seen_ns) {
    inst.box = r.box;
    inst.last_region_id = r.region_id;
    if (!r.embedding.space.empty()) inst.embedding = r.embedding;
    inst.last_seen_ns = stamp_ns;
  }
  inst.attributes = VoteAttributes(inst.attribute_votes, attributes, inst.attributes);
  if (inst.first_seen_ns == 0 || stamp_ns < inst.first_seen_ns) inst.first_seen_ns = stamp_ns;
  ++inst.sightings;
  if (inst.last_seen_ns >= inst.last_absent_ns) inst.absences = 0;
  if (inst.last_seen_ns >= inst.last_missed_ns) inst.misses = 0;
}

}  // namespace

ViewOutcome ObserveView(const MapInput& view, const cv::Mat& depth_m,
                        std::vector<ObjectInstance>& instances, const ObjectOptions& options) {
  ViewOutcome out;
  const size_t known = instances.size();
  // Every possible pairing, cheapest first; each region and each instance taken once.
  std::vector<ParsedRegion> parsed;
  std::vector<std::tuple<double, size_t, size_t>> pairs;  // cost, region, instance
  for (size_t r = 0; r < view.regions.size(); ++r) {
    auto [label, attributes] = SplitLabel(view.regions[r].label);
    // A place classifier's reading ("kitchen") says where the camera is: it is no object.
    if (IsArea(label)) label.clear();
    for (size_t i = 0; i < known; ++i) {
      if (auto cost = MatchCost(instances[i], label, attributes, view.regions[r], options)) {
        pairs.emplace_back(*cost, r, i);
      }
    }
    parsed.push_back({std::move(label), std::move(attributes), view.regions[r].box.centre()});
  }
  std::sort(pairs.begin(), pairs.end());
  std::vector<bool> region_done(view.regions.size()), seen(known);
  for (const auto& [cost, r, i] : pairs) {
    if (region_done[r] || seen[i]) continue;
    region_done[r] = seen[i] = true;
    NoteSighting(instances[i], view.regions[r], parsed[r].attributes, view.stamp_ns);
    out.sightings.push_back({i, view.regions[r].region_id, false});
  }
  for (size_t r = 0; r < view.regions.size(); ++r) {
    if (region_done[r] || parsed[r].label.empty()) continue;
    ObjectInstance inst;
    inst.environment_id = view.environment_id;
    inst.label = parsed[r].label;
    NoteSighting(inst, view.regions[r], parsed[r].attributes, view.stamp_ns);
    instances.push_back(std::move(inst));
    out.sightings.push_back({instances.size() - 1, view.regions[r].region_id, true});
  }
  // Instances known before this view, not detected in it, whose place it shows empty.
  const Intrinsics& k = view.intrinsics;
  if (depth_m.empty() || depth_m.type() != CV_32FC1 || depth_m.cols != static_cast<int>(k.width) ||
      depth_m.rows != static_cast<int>(k.height) || !(k.fx > 0) || !(k.fy > 0) ||
      !view.pose.position.allFinite() || !(view.pose.orientation.norm() > 0)) {
    return out;
  }
  const Eigen::Matrix3d world_to_camera =
      view.pose.orientation.normalized().toRotationMatrix().transpose();
  for (size_t i = 0; i < known; ++i) {
    ObjectInstance& inst = instances[i];
    if (seen[i] || view.stamp_ns <= inst.last_seen_ns) continue;
    switch (LookAtPlace(view, depth_m, world_to_camera, parsed, inst, options)) {
      case PlaceSeen::kEmpty:
        ++inst.absences;
        inst.last_absent_ns = std::max(inst.last_absent_ns, view.stamp_ns);
        out.absent.push_back(i);
        break;
      case PlaceSeen::kAsItWas:
        if (!((inst.box.centre() - view.pose.position).norm() <= options.miss_range_m)) break;
        ++inst.misses;
        inst.last_missed_ns = std::max(inst.last_missed_ns, view.stamp_ns);
        out.missed.push_back(i);
        break;
      case PlaceSeen::kNotShown:
        break;
    }
  }
  return out;
}

ObjectAssessment Assess(const ObjectInstance& inst, int64_t now_ns, const ObjectOptions& o) {
  auto decay = [&](int64_t since_ns) {
    const double dt = std::max<double>(0, static_cast<double>(now_ns - since_ns) * 1e-9);
    return o.confidence_half_life_s > 0 ? std::exp2(-dt / o.confidence_half_life_s) : 1.0;
  };
  ObjectAssessment a;
  if (inst.absences > 0 && inst.last_absent_ns > inst.last_seen_ns) {
    a.since_ns = inst.last_absent_ns;
    a.confidence = (1 - std::pow(kDoubtPerAbsence, inst.absences)) * decay(inst.last_absent_ns);
    a.state = a.confidence >= o.uncertain_below ? ObjectState::kAbsent : ObjectState::kUncertain;
    return a;
  }
  a.since_ns = inst.last_seen_ns;
  // Each miss since the last sighting is a view that should have shown it and did not.
  const double seen = std::max<uint32_t>(inst.sightings, 1);
  a.confidence = decay(inst.last_seen_ns) * seen / (seen + inst.misses);
  a.state = a.confidence >= o.uncertain_below ? ObjectState::kPresent : ObjectState::kUncertain;
  return a;
}

bool MissedMoreThanSeen(const ObjectInstance& instance) {
  return instance.misses > instance.sightings;
}

const ObjectInstance* MovedTo(const ObjectInstance& instance,
                              const std::vector<ObjectInstance>& kind, int64_t now_ns,
                              const ObjectOptions& options) {
  if (options.moved_min_sightings == 0) return nullptr;
  const ObjectInstance* to = nullptr;
  for (const ObjectInstance& o : kind) {
    if (o.id == instance.id || o.label != instance.label ||
        !AttributesAgree(o.attributes, instance.attributes) ||
        o.first_seen_ns <= instance.last_seen_ns || o.sightings < options.moved_min_sightings ||
        !((o.box.centre() - instance.box.centre()).norm() > options.match_distance_m) ||
        Assess(o, now_ns, options).state != ObjectState::kPresent) {
      continue;
    }
    if (to == nullptr || o.last_seen_ns > to->last_seen_ns) to = &o;
  }
  return to;
}

ObjectReport ReportOn(ObjectInstance instance, int64_t now_ns, const ObjectOptions& options) {
  const ObjectAssessment a = Assess(instance, now_ns, options);
  instance.embedding = {};
  instance.attribute_votes = {};
  return {std::move(instance), a.state, a.confidence, a.since_ns};
}

}  // namespace himm::server
