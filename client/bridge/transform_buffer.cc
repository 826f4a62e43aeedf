#include "himm/bridge/transform_buffer.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace himm::bridge {

namespace {

std::string Seconds(int64_t ns) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(3) << static_cast<double>(ns) * 1e-9 << " s";
  return s.str();
}

Rigid Interpolate(const Rigid& a, const Rigid& b, double f) {
  return {a.translation + f * (b.translation - a.translation),
          a.rotation.slerp(f, b.rotation).normalized()};
}

}  // namespace

Status TransformBuffer::Add(const StampedTransform& t, bool is_static) {
  const std::string what = "transform " + t.parent + " -> " + t.child;
  if (t.parent.empty() || t.child.empty()) {
    return Status::InvalidArgument(what + ": both frame ids must be set");
  }
  if (t.parent == t.child) {
    return Status::InvalidArgument(what + ": a frame cannot be its own parent");
  }
  if (!t.transform.translation.allFinite() || !t.transform.rotation.coeffs().allFinite()) {
    return Status::InvalidArgument(what + ": translation or rotation is not finite");
  }
  const double norm = t.transform.rotation.norm();
  if (!(norm > 1e-6)) return Status::InvalidArgument(what + ": the rotation quaternion is zero");
  if (!is_static && t.stamp_ns <= 0) {
    return Status::InvalidArgument(what + ": a dynamic transform needs a stamp");
  }
  const Sample sample{t.stamp_ns, {t.transform.translation, t.transform.rotation.normalized()}};

  MutexLock lock(mu_);
  // An edge child -> parent closes a loop when the child is already an ancestor of the parent.
  if (frames_.contains(t.parent)) {
    for (const std::string& up : PathToRoot(t.parent)) {
      if (up == t.child) {
        return Status::InvalidArgument(what + ": " + t.child + " is already above " + t.parent +
                                       " in the tree; the transform would close a loop");
      }
    }
  }
  const size_t new_frames =
      (frames_.contains(t.parent) ? 0 : 1) + (frames_.contains(t.child) ? 0 : 1);
  if (frames_.size() + new_frames > options_.max_frames) {
    return Status::ResourceExhausted(what + ": the buffer holds " +
                                     std::to_string(options_.max_frames) + " frames already");
  }
  frames_.emplace(t.parent, 0);
  frames_.emplace(t.child, 0);
  Edge& edge = edges_[t.child];
  if (edge.parent != t.parent || edge.is_static != is_static) {
    edge = Edge{t.parent, is_static, {}};
  }
  if (is_static) {
    edge.samples.assign(1, sample);
    return Status::Ok();
  }
  auto& samples = edge.samples;
  if (!samples.empty() && sample.stamp_ns < samples.back().stamp_ns - options_.history_ns) {
    ++dropped_old_;
    return Status::Ok();
  }
  // Samples arrive mostly in order; one out of order goes to its place, a repeat replaces.
  auto at = std::lower_bound(samples.begin(), samples.end(), sample.stamp_ns,
                             [](const Sample& s, int64_t ns) { return s.stamp_ns < ns; });
  if (at != samples.end() && at->stamp_ns == sample.stamp_ns) {
    *at = sample;
  } else {
    samples.insert(at, sample);
  }
  const int64_t keep_from = samples.back().stamp_ns - options_.history_ns;
  while (samples.size() > 1 && (samples.front().stamp_ns < keep_from ||
                                samples.size() > options_.max_samples_per_frame)) {
    samples.pop_front();
  }
  return Status::Ok();
}

Result<Rigid> TransformBuffer::At(const std::string& child, const Edge& edge,
                                  int64_t stamp_ns) const {
  const auto& samples = edge.samples;
  if (edge.is_static || stamp_ns == 0) return samples.back().transform;
  const int64_t oldest = samples.front().stamp_ns, newest = samples.back().stamp_ns;
  const std::string what = edge.parent + " -> " + child;
  if (stamp_ns > newest) {
    if (stamp_ns - newest <= options_.max_extrapolation_ns) return samples.back().transform;
    return Status::FailedPrecondition(what + " at " + std::to_string(stamp_ns) +
                                      " ns: its newest transform is " + Seconds(stamp_ns - newest) +
                                      " older (extrapolation into the future; at most " +
                                      Seconds(options_.max_extrapolation_ns) + " is allowed)");
  }
  if (stamp_ns < oldest) {
    if (oldest - stamp_ns <= options_.max_extrapolation_ns) return samples.front().transform;
    return Status::FailedPrecondition(
        what + " at " + std::to_string(stamp_ns) + " ns: its oldest transform kept is " +
        Seconds(oldest - stamp_ns) + " newer (extrapolation into the past; " +
        std::to_string(samples.size()) + " samples kept, " + Seconds(options_.history_ns) +
        " of history)");
  }
  auto after = std::lower_bound(samples.begin(), samples.end(), stamp_ns,
                                [](const Sample& s, int64_t ns) { return s.stamp_ns < ns; });
  if (after->stamp_ns == stamp_ns) return after->transform;
  const Sample& b = *after;
  const Sample& a = *(after - 1);
  const double f =
      static_cast<double>(stamp_ns - a.stamp_ns) / static_cast<double>(b.stamp_ns - a.stamp_ns);
  return Interpolate(a.transform, b.transform, f);
}

std::vector<std::string> TransformBuffer::PathToRoot(const std::string& frame) const {
  std::vector<std::string> path = {frame};
  // Add refuses loops, so the walk ends; the bound guards it all the same.
  for (auto it = edges_.find(frame); it != edges_.end() && path.size() <= edges_.size();
       it = edges_.find(path.back())) {
    path.push_back(it->second.parent);
  }
  return path;
}

int64_t TransformBuffer::LatestCommon(const std::vector<std::string>& path, size_t until) const {
  int64_t latest = 0;
  for (size_t i = 0; i < until; ++i) {
    const Edge& e = edges_.at(path[i]);
    if (e.is_static) continue;
    const int64_t newest = e.samples.back().stamp_ns;
    latest = latest == 0 ? newest : std::min(latest, newest);
  }
  return latest;
}

Result<Rigid> TransformBuffer::Lookup(const std::string& target, const std::string& source,
                                      int64_t stamp_ns) const {
  MutexLock lock(mu_);
  for (const std::string* f : {&target, &source}) {
    if (!frames_.contains(*f)) return Status::NotFound("frame '" + *f + "' has not been seen");
  }
  const std::vector<std::string> up_source = PathToRoot(source);
  const std::vector<std::string> up_target = PathToRoot(target);
  if (up_source.back() != up_target.back()) {
    return Status::FailedPrecondition("frames '" + source + "' and '" + target +
                                      "' are not connected: their trees' roots are '" +
                                      up_source.back() + "' and '" + up_target.back() + "'");
  }
  // The nearest common ancestor: the first frame of source's path that target's path has.
  size_t s_end = 0, t_end = 0;
  for (; s_end < up_source.size(); ++s_end) {
    auto found = std::find(up_target.begin(), up_target.end(), up_source[s_end]);
    if (found != up_target.end()) {
      t_end = static_cast<size_t>(found - up_target.begin());
      break;
    }
  }
  if (stamp_ns == 0) {
    const int64_t a = LatestCommon(up_source, s_end), b = LatestCommon(up_target, t_end);
    stamp_ns = a == 0 ? b : (b == 0 ? a : std::min(a, b));
  }
  // source -> ancestor, then ancestor -> target.
  Rigid ancestor_from_source, ancestor_from_target;
  for (size_t i = 0; i < s_end; ++i) {
    HIMM_ASSIGN_OR_RETURN(Rigid edge, At(up_source[i], edges_.at(up_source[i]), stamp_ns));
    ancestor_from_source = edge * ancestor_from_source;
  }
  for (size_t i = 0; i < t_end; ++i) {
    HIMM_ASSIGN_OR_RETURN(Rigid edge, At(up_target[i], edges_.at(up_target[i]), stamp_ns));
    ancestor_from_target = edge * ancestor_from_target;
  }
  return ancestor_from_target.Inverse() * ancestor_from_source;
}

bool TransformBuffer::Knows(const std::string& frame) const {
  MutexLock lock(mu_);
  return frames_.contains(frame);
}

uint64_t TransformBuffer::dropped_old() const {
  MutexLock lock(mu_);
  return dropped_old_;
}

}  // namespace himm::bridge
