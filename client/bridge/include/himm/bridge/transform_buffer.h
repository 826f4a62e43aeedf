#pragma once

// The transforms a ROS 2 robot publishes on /tf (volatile, each valid at its stamp) and
// /tf_static (transient local, valid at all times), kept for lookups along any chain of
// frames at any time within their history: what himm-recorder and himmctl import-bag ask
// for a camera's pose in the environment's map frame at an image's stamp.
//
// Conventions are ROS 2's (REP 103, REP 105): a transform from parent to child maps points
// given in the child frame into the parent frame; Lookup(target, source, t) maps points
// given in `source` into `target`, as tf2's lookupTransform(target, source, t) does.
// Between two samples of a dynamic transform the translation is interpolated linearly and
// the rotation by slerp. Bad transforms (not finite, a zero quaternion, a frame its own
// parent, an edge that would close a loop) are refused when added, with the reason.

#include <cstddef>
#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "himm/common/mutex.h"
#include "himm/common/status.h"

namespace himm::bridge {

// A rigid transform: p_parent = rotation * p_child + translation.
struct Rigid {
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();

  Rigid operator*(const Rigid& b) const {
    return {translation + rotation * b.translation, (rotation * b.rotation).normalized()};
  }
  Rigid Inverse() const {
    const Eigen::Quaterniond inv = rotation.conjugate();
    return {-(inv * translation), inv};
  }
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return rotation * p + translation; }
};

// One geometry_msgs/TransformStamped: `child` in `parent` at `stamp_ns` (UNIX ns).
struct StampedTransform {
  std::string parent;
  std::string child;
  int64_t stamp_ns = 0;
  Rigid transform;
};

struct TransformBufferOptions {
  // How long a dynamic transform's samples are kept behind its newest. Default: 10 s, as
  // tf2's default cache.
  int64_t history_ns = 10'000'000'000;
  // How far past a dynamic transform's newest sample (or before its oldest) a lookup may
  // ask and still get the nearest sample instead of an extrapolation error. Default: 0,
  // tf2's rule: no extrapolation.
  int64_t max_extrapolation_ns = 0;
  // Bounds against a publisher that floods the buffer: frames, and samples kept per frame.
  size_t max_frames = 4096;
  size_t max_samples_per_frame = 100'000;
};

// Thread-safe: Add and Lookup may be called from any threads at once.
class TransformBuffer {
 public:
  explicit TransformBuffer(TransformBufferOptions options = {}) : options_(options) {}

  // Adds one transform; `is_static` for /tf_static (replaces the frame's transform, valid at
  // all times). A child frame has one parent: a transform giving it another replaces its
  // history (a robot re-parented by its localisation). INVALID_ARGUMENT, naming the
  // frames, for a transform that is not finite, has a zero quaternion, makes a frame its
  // own parent or would close a loop; RESOURCE_EXHAUSTED past max_frames. A dynamic sample
  // older than the frame's history is dropped (OK, counted in dropped_old()).
  Status Add(const StampedTransform& t, bool is_static);

  // The transform mapping points in `source` into `target` at `stamp_ns`; stamp 0 asks for
  // the latest time every dynamic transform of the chain has. NOT_FOUND for a frame never
  // seen; FAILED_PRECONDITION when the two frames are in different trees, or a transform of
  // the chain has no sample near enough to `stamp_ns` (the message names the frame, the
  // time asked and the samples there are).
  Result<Rigid> Lookup(const std::string& target, const std::string& source,
                       int64_t stamp_ns) const;

  // Whether `frame` has been seen (as a parent or a child).
  bool Knows(const std::string& frame) const;
  uint64_t dropped_old() const;

 private:
  struct Sample {
    int64_t stamp_ns;
    Rigid transform;
  };
  struct Edge {
    std::string parent;
    bool is_static = false;
    std::deque<Sample> samples;  // oldest first; one for a static edge
  };

  // The edge's transform at `stamp_ns` (0: its newest), or why there is none.
  Result<Rigid> At(const std::string& child, const Edge& edge, int64_t stamp_ns) const;
  // The frames from `frame` up to its tree's root, `frame` first.
  std::vector<std::string> PathToRoot(const std::string& frame) const HIMM_REQUIRES(mu_);
  // The latest stamp every dynamic edge on `path` (from its first frame up, without the
  // root) has, or 0 when the path has none.
  int64_t LatestCommon(const std::vector<std::string>& path, size_t until) const HIMM_REQUIRES(mu_);

  const TransformBufferOptions options_;
  mutable Mutex mu_;
  std::map<std::string, Edge> edges_ HIMM_GUARDED_BY(mu_);  // by child frame
  std::map<std::string, int> frames_ HIMM_GUARDED_BY(mu_);  // every frame seen
  uint64_t dropped_old_ HIMM_GUARDED_BY(mu_) = 0;
};

}  // namespace himm::bridge
