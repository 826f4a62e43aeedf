#include "himm/server/deviation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace himm::server {

double DistanceToPolyline(const Eigen::Vector3d& p3, const std::vector<Eigen::Vector3d>& line) {
  const Eigen::Vector2d p = p3.head<2>();
  if (line.empty()) return std::numeric_limits<double>::infinity();
  double best = (line[0].head<2>() - p).norm();
  for (size_t i = 1; i < line.size(); ++i) {
    const Eigen::Vector2d a = line[i - 1].head<2>(), b = line[i].head<2>();
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

std::vector<double> DeviationDistances(const std::vector<Eigen::Vector3d>& positions,
                                       const std::vector<Eigen::Vector3d>& ground_truth) {
  std::vector<double> h;
  h.reserve(positions.size());
  for (const auto& p : positions) h.push_back(DistanceToPolyline(p, ground_truth));
  return h;
}

std::vector<uint32_t> DeviationsAt(const std::vector<double>& h, double s) {
  std::vector<uint32_t> out;
  for (size_t t = 1; t < h.size(); ++t) {
    if (h[t] > s && h[t - 1] <= s) out.push_back(static_cast<uint32_t>(t));
  }
  return out;
}

std::string_view ToString(ThresholdOutcome o) {
  switch (o) {
    case ThresholdOutcome::kInRange:
      return "in_range";
    case ThresholdOutcome::kFewer:
      return "fewer";
    case ThresholdOutcome::kNearest:
      return "nearest";
  }
  return "in_range";
}

ThresholdChoice ChooseThreshold(const std::vector<double>& h, uint64_t seed, size_t min,
                                size_t max) {
  std::vector<double> values;
  for (double v : h) {
    if (std::isfinite(v)) values.push_back(v);
  }
  std::sort(values.begin(), values.end());
  values.erase(std::unique(values.begin(), values.end()), values.end());
  std::vector<double> candidates;
  if (!values.empty()) candidates.push_back(values[0] / 2);
  for (size_t i = 1; i < values.size(); ++i) candidates.push_back((values[i - 1] + values[i]) / 2);

  struct Candidate {
    double s;
    std::vector<uint32_t> deviations;
  };
  std::vector<Candidate> in_range, all;
  for (double s : candidates) {
    Candidate c{s, DeviationsAt(h, s)};
    if (c.deviations.size() >= min && c.deviations.size() <= max) in_range.push_back(c);
    all.push_back(std::move(c));
  }
  ThresholdChoice out;
  if (!in_range.empty()) {
    std::mt19937_64 rng(seed);
    std::uniform_int_distribution<size_t> pick(0, in_range.size() - 1);
    const Candidate& c = in_range[pick(rng)];
    out.threshold = c.s;
    out.deviations = c.deviations;
    out.outcome = ThresholdOutcome::kInRange;
    return out;
  }
  if (all.empty()) return out;  // no steps: no deviations, threshold 0
  size_t most = 0;
  for (const auto& c : all) most = std::max(most, c.deviations.size());
  out.outcome = most < min ? ThresholdOutcome::kFewer : ThresholdOutcome::kNearest;
  auto distance = [&](size_t n) -> size_t {
    if (out.outcome == ThresholdOutcome::kFewer) return most - std::min(most, n);
    return n < min ? min - n : (n > max ? n - max : 0);
  };
  const Candidate* best = nullptr;
  for (const auto& c : all) {
    // Candidates ascend in S: ">=" keeps the larger S on ties.
    if (best == nullptr || distance(c.deviations.size()) <= distance(best->deviations.size())) {
      best = &c;
    }
  }
  out.threshold = best->s;
  out.deviations = best->deviations;
  return out;
}

}  // namespace himm::server
