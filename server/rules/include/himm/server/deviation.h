#pragma once

// Decision-deviation detection (HIMM, "Semantic Memory: Program-Style Enhanced Rule
// Extraction"): where an agent's path left the ground-truth path.
//
//  - h_t is the horizontal distance from the agent's position at step t to the ground-truth
//    trajectory, a polyline (robots drive on floors: height differences are camera height,
//    not deviation).
//  - A deviation happens at t >= 1 when h_t > S and h_{t-1} <= S: the step the agent crossed
//    the band of width S around the path, outward.
//  - S is searched until 3 to 5 deviations remain. The count of deviations changes only where
//    S crosses a value of h, so the candidates are the midpoints between consecutive distinct
//    values of h (and half the smallest); of those leaving 3 to 5 deviations one is picked at
//    random with a seeded generator, as the paper picks a random S in that range, so the same
//    episode and seed always give the same S.
//  - When no S leaves 3 to 5 deviations: with fewer possible, the S leaving the most (the
//    largest such S); with counts jumping over the range, the S whose count is nearest to it
//    (ties: the larger S, fewer deviations). The outcome says which happened.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace himm::server {

// Horizontal distance from `p` to the polyline (a single point is a polyline too); infinity
// for an empty one.
double DistanceToPolyline(const Eigen::Vector3d& p, const std::vector<Eigen::Vector3d>& polyline);

// h_t for each position.
std::vector<double> DeviationDistances(const std::vector<Eigen::Vector3d>& positions,
                                       const std::vector<Eigen::Vector3d>& ground_truth);

// The t >= 1 with h_t > S and h_{t-1} <= S.
std::vector<uint32_t> DeviationsAt(const std::vector<double>& h, double threshold);

enum class ThresholdOutcome {
  kInRange,  // min..max deviations, as the paper asks
  kFewer,    // fewer than min were possible at any S
  kNearest,  // no S gave a count in range; the nearest count was taken
};
std::string_view ToString(ThresholdOutcome o);

struct ThresholdChoice {
  double threshold = 0;
  std::vector<uint32_t> deviations;  // indices into h
  ThresholdOutcome outcome = ThresholdOutcome::kFewer;
};

ThresholdChoice ChooseThreshold(const std::vector<double>& h, uint64_t seed, size_t min = 3,
                                size_t max = 5);

}  // namespace himm::server
