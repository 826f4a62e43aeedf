#pragma once

// Object instances of an environment, kept across episodes: the regions robots detect are
// associated into persistent instances (the same label, overlapping 3D boxes, agreeing
// attributes and region embeddings), each with its sightings; and a view that covers an
// instance's last known box (in range, in the image, not occluded by a nearer surface in the
// depth) and shows the place empty or taken by another object records an absence; one that
// shows the place as it was (the depth reads at the box) and detects nothing there records a
// miss. From those an instance has a state (present, absent since t, uncertain) with a
// confidence that decays with the time since it was last seen and with its misses.
//
// This file is the decision alone, with no I/O: ObserveView takes one stored view (as the map
// builder reads it) and the environment's instances as they are, updates the instances and says
// which regions were sightings of which instance and which instances the view saw absent.
// docs/episodic.md
// ("Object instances") describes the rules and their settings.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "himm/common/service_types.h"
#include "himm/common/types.h"
#include "himm/server/decomposition.h"
#include "himm/server/store_types.h"

namespace himm::server {

struct ObjectOptions {
  // Farthest apart the centres of two boxes of one instance may be, in metres (objects are
  // measured from depth, so the boxes of one object seen from two places differ). Default:
  // 0.75.
  double match_distance_m = 0.75;
  // Least cosine between the region embeddings of one instance, when both have one in the
  // same space. Default: 0.8.
  float match_cosine = 0.8f;
  // Added to the cost of taking a region for an instance whose attributes (what most of its
  // sightings read) disagree with the region's ("red" and "blue"): the region's reading then
  // counts as a vote. Negative: attributes that disagree never match (a detector whose
  // colours are to be trusted). Default: 0.5 (a match at the same place still wins over a
  // new instance; the instance that agrees wins over one that does not within 0.375 m).
  double attribute_mismatch_cost = 0.5;
  // A view judges an instance absent only within this distance of the camera. Default: 4 m.
  double absence_range_m = 4.0;
  // ... and only when the box's centre projects this share of the image's size inside its
  // border. Default: 0.1.
  double absence_image_margin = 0.1;
  // The place is empty when the depth there reads farther than the box's centre by more than
  // this. Boxes are measured from the surface a view saw, so an object against a wall has its
  // centre about its own thickness in front of the wall: this must stay under the thickness
  // of the objects to be judged (a backpack's 0.25 m). Default: 0.15 m.
  double occlusion_tolerance_m = 0.15;
  // A view within this distance of an instance's box that shows its place as it was (the
  // depth reads at the box, nothing nearer) and detects nothing there is a miss: the detector
  // missed the object, or there never was one (a false detection). S sightings and M misses
  // since the last leave a confidence of S / (S + M) in it, and memory no longer trusts an
  // instance missed more often since its last sighting than it was ever seen (a one-off
  // detection missed twice). Shorter than absence_range_m: a far view misses real objects
  // often. 0: misses are no evidence. Default: 2 m.
  double miss_range_m = 2.0;
  // The confidence in the last sighting halves every this many seconds. Default: 1 day.
  double confidence_half_life_s = 86400;
  // Below this confidence an instance's state is "uncertain". Default: 0.5.
  double uncertain_below = 0.5;
  // An instance of the same kind (category, agreeing attributes) first seen after another
  // was last seen, elsewhere (farther than match_distance_m) and in at least this many views,
  // is taken for that one moved (MovedTo). 0: never. Default: 2 (one view may be a false
  // detection).
  uint32_t moved_min_sightings = 2;
};

struct ObjectAssessment {
  ObjectState state = ObjectState::kUncertain;
  int64_t since_ns = 0;   // seen (present), seen absent (absent), last seen (uncertain)
  double confidence = 0;  // in that state, 0..1
};

// What one view said.
struct ViewOutcome {
  struct Sighting {
    size_t instance = 0;  // index into the instances ObserveView was given (new ones appended)
    int64_t region_id = 0;
    bool created = false;  // the region began a new instance
  };
  std::vector<Sighting> sightings;
  std::vector<size_t> absent;  // indices of instances whose place the view showed empty
  std::vector<size_t> missed;  // ... and of those whose place it showed, undetected
};

// Updates `instances` (one environment's) with the stored view `view` and its depth
// (CV_32FC1 metres, 0 = no reading; empty: no absence or miss is judged): each region (all
// have 3D boxes) is associated with the instance it most likely is, or begins one; instances
// the view covered and did not detect get an absence or a miss.
ViewOutcome ObserveView(const MapInput& view, const cv::Mat& depth_m,
                        std::vector<ObjectInstance>& instances, const ObjectOptions& options);

// The state of `instance` at `now_ns`: absent when it was seen absent after it was last seen;
// otherwise present with the confidence of its last sighting, decayed by the time since and
// lowered by its misses since, and uncertain once that falls below options.uncertain_below.
ObjectAssessment Assess(const ObjectInstance& instance, int64_t now_ns,
                        const ObjectOptions& options);

// True when `instance` was missed in more views since its last sighting than it was ever
// seen in: likely a false detection (or an object gone from a place the depth cannot tell
// empty), which memory no longer sends robots to.
bool MissedMoreThanSeen(const ObjectInstance& instance);

// The instance of `kind` (the environment's instances of `instance`'s category) that
// `instance` most likely moved to, or null: present, its attributes agreeing, seen in at least
// options.moved_min_sightings views, first seen after `instance` was last seen and never
// together with it, farther than options.match_distance_m from where `instance` was; of
// several, the one seen last. An object a robot does not find where it was and a new one of
// its kind found elsewhere meanwhile are, for a memory that cannot tell objects of one kind
// and colour apart, the same object moved.
const ObjectInstance* MovedTo(const ObjectInstance& instance,
                              const std::vector<ObjectInstance>& kind, int64_t now_ns,
                              const ObjectOptions& options);

// `instance` with its state at `now_ns` (Assess), without its embedding: what replies carry.
ObjectReport ReportOn(ObjectInstance instance, int64_t now_ns, const ObjectOptions& options);

}  // namespace himm::server
