#include "himm/server/deviation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace himm::server {
namespace deviation_test {
namespace {

// A straight ground-truth corridor along y = 0 from x = 0 to x = 10.
const std::vector<Eigen::Vector3d> kCorridor = {{0, 0, 1.2}, {5, 0, 1.2}, {10, 0, 1.2}};

TEST(DeviationTest, DistanceToThePolylineIsHorizontalAndToTheNearestSegment) {
  EXPECT_DOUBLE_EQ(DistanceToPolyline({3, 2, 0.0}, kCorridor), 2.0) << "height is ignored";
  EXPECT_DOUBLE_EQ(DistanceToPolyline({-3, 4, 1.2}, kCorridor), 5.0) << "past the first end";
  EXPECT_DOUBLE_EQ(DistanceToPolyline({7, -1, 1.2}, kCorridor), 1.0);
  const std::vector<Eigen::Vector3d> corner = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}};
  EXPECT_DOUBLE_EQ(DistanceToPolyline({3, 1, 0}, corner), 1.0);
  EXPECT_DOUBLE_EQ(DistanceToPolyline({1, 1, 0}, {{0, 0, 0}}), std::sqrt(2.0));
  EXPECT_TRUE(std::isinf(DistanceToPolyline({1, 1, 0}, {})));
}

TEST(DeviationTest, ADeviationIsTheStepThatCrossesTheBandOutward) {
  // Leaves at 2, returns at 4, leaves again at 6 (and stays out).
  const std::vector<double> h = {0.0, 0.2, 1.5, 1.8, 0.3, 0.1, 2.0, 2.5};
  EXPECT_EQ(DeviationsAt(h, 1.0), (std::vector<uint32_t>{2, 6}));
  EXPECT_EQ(DeviationsAt(h, 1.9), (std::vector<uint32_t>{6}));
  // A narrow band: out at 1, still out (0.3) at 4, back in at 5, out again at 6.
  EXPECT_EQ(DeviationsAt(h, 0.15), (std::vector<uint32_t>{1, 6}));
  EXPECT_TRUE(DeviationsAt(h, 3.0).empty());
  // A path that starts off the ground truth has no deviation at t = 0.
  EXPECT_TRUE(DeviationsAt({5.0, 5.0}, 1.0).empty());
  const auto from_positions = DeviationDistances({{1, 0, 0}, {2, 3, 0}, {3, 0.5, 0}}, kCorridor);
  EXPECT_EQ(from_positions, (std::vector<double>{0.0, 3.0, 0.5}));
}

TEST(DeviationTest, TheThresholdSearchLeavesThreeToFiveDeviationsReproducibly) {
  // A zig-zag whose excursions grow: 0.5, 1, 1.5, ..., 4 m.
  std::vector<double> h;
  for (int i = 1; i <= 8; ++i) {
    h.push_back(0.0);
    h.push_back(0.5 * i);
  }
  const auto a = ChooseThreshold(h, 42);
  EXPECT_EQ(a.outcome, ThresholdOutcome::kInRange);
  EXPECT_GE(a.deviations.size(), 3u);
  EXPECT_LE(a.deviations.size(), 5u);
  EXPECT_EQ(DeviationsAt(h, a.threshold), a.deviations);
  const auto again = ChooseThreshold(h, 42);
  EXPECT_EQ(again.threshold, a.threshold) << "same seed, same S";
  std::set<double> seen;
  for (uint64_t seed = 0; seed < 64; ++seed) {
    const auto c = ChooseThreshold(h, seed);
    ASSERT_EQ(c.outcome, ThresholdOutcome::kInRange);
    seen.insert(c.threshold);
  }
  // Every S leaving 5, 4 or 3 of the 8 excursions comes up, and no other.
  EXPECT_EQ(seen, (std::set<double>{1.75, 2.25, 2.75}));
}

TEST(DeviationTest, EpisodesWithFewDeviationsPossibleGetADefinedOutcome) {
  const std::vector<double> twice = {0, 2, 0, 3, 0};
  const auto c = ChooseThreshold(twice, 1);
  EXPECT_EQ(c.outcome, ThresholdOutcome::kFewer);
  EXPECT_EQ(c.deviations, (std::vector<uint32_t>{1, 3})) << "as many as there can be";
  EXPECT_DOUBLE_EQ(c.threshold, 1.0) << "the largest S that keeps both";
  const auto on_path = ChooseThreshold({0, 0, 0}, 1);
  EXPECT_EQ(on_path.outcome, ThresholdOutcome::kFewer);
  EXPECT_TRUE(on_path.deviations.empty());
  EXPECT_TRUE(ChooseThreshold({}, 1).deviations.empty());
  // Counts that jump over the range: 6 excursions of the same size and one bigger.
  const std::vector<double> jumpy = {0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 1, 0, 9};
  const auto n = ChooseThreshold(jumpy, 1);
  EXPECT_EQ(n.outcome, ThresholdOutcome::kNearest);
  // 7 deviations (S below 1) or 1 (S above): both two away from 3..5; the larger S wins.
  EXPECT_EQ(n.deviations, std::vector<uint32_t>{13});
}

}  // namespace
}  // namespace deviation_test
}  // namespace himm::server
