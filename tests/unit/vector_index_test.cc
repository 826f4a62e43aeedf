#include "himm/server/vector_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

namespace himm::server {
namespace vector_index_test {
namespace {

std::vector<float> Random(std::mt19937& rng, uint32_t dim) {
  std::normal_distribution<float> n;
  std::vector<float> v(dim);
  for (float& x : v) x = n(rng);
  return v;
}

// The k best by brute force in double precision, for comparison.
std::vector<int64_t> Reference(const std::vector<std::vector<float>>& vs,
                               const std::vector<float>& q, size_t k) {
  std::vector<std::pair<double, int64_t>> scored;
  double qn = 0;
  for (float x : q) qn += static_cast<double>(x) * x;
  for (size_t i = 0; i < vs.size(); ++i) {
    double dot = 0, vn = 0;
    for (size_t j = 0; j < q.size(); ++j) {
      dot += static_cast<double>(q[j]) * vs[i][j];
      vn += static_cast<double>(vs[i][j]) * vs[i][j];
    }
    scored.emplace_back(-dot / std::sqrt(qn * vn), static_cast<int64_t>(i) + 100);
  }
  std::sort(scored.begin(), scored.end());
  std::vector<int64_t> ids;
  for (size_t i = 0; i < k; ++i) ids.push_back(scored[i].second);
  return ids;
}

TEST(VectorIndexTest, FindsTheSameTopKAsBruteForce) {
  std::mt19937 rng(7);
  ExactIndex index(37);  // not a multiple of 8: exercises the tail of Dot
  std::vector<std::vector<float>> vs;
  for (int i = 0; i < 500; ++i) {
    vs.push_back(Random(rng, 37));
    ASSERT_TRUE(index.Add(100 + i, vs.back(), {"env", "ep", 0}).ok());
  }
  for (int t = 0; t < 20; ++t) {
    const auto q = Random(rng, 37);
    const auto hits = index.Search(q, 10);
    ASSERT_EQ(hits.size(), 10u);
    std::vector<int64_t> ids;
    for (const auto& h : hits) ids.push_back(h.id);
    EXPECT_EQ(ids, Reference(vs, q, 10));
    for (size_t i = 1; i < hits.size(); ++i) EXPECT_GE(hits[i - 1].score, hits[i].score);
  }
}

TEST(VectorIndexTest, Int8CodesFindTheTopKOnceRescoredOnTheOriginals) {
  // 100 dimensions: six 16-value steps of the kernel and a tail; 1003 rows: blocks of 64, a
  // partial block, and rows past the last group of four.
  constexpr uint32_t kDim = 100;
  std::mt19937 rng(11);
  ExactIndex index(kDim, Precision::kInt8);
  EXPECT_EQ(index.precision(), Precision::kInt8);
  std::vector<std::vector<float>> vs;
  for (int i = 0; i < 1003; ++i) {
    vs.push_back(Random(rng, kDim));
    ASSERT_TRUE(index.Add(100 + i, vs.back(), {"env", "ep", 0}).ok());
  }
  auto original = [&](int64_t id) { return std::span<const float>(vs[id - 100]); };
  for (int t = 0; t < 20; ++t) {
    const auto q = Normalized(Random(rng, kDim));
    const auto candidates = index.Search(q, 40);
    ASSERT_EQ(candidates.size(), 40u);
    // The codes' scores are the cosine to within a few thousandths.
    for (const SearchHit& h : candidates) {
      const auto v = Normalized(original(h.id));
      EXPECT_NEAR(h.score, Dot(q.data(), v.data(), kDim), 0.01) << "id " << h.id;
    }
    const auto hits = Rescore(q, candidates, 10, original);
    std::vector<int64_t> ids;
    for (const auto& h : hits) ids.push_back(h.id);
    EXPECT_EQ(ids, Reference(vs, q, 10)) << "query " << t;
  }
  // Decoded vectors are the normalised originals to within half a code step.
  const auto decoded = index.Vector(100);
  const auto unit = Normalized(vs[0]);
  ASSERT_EQ(decoded.size(), kDim);
  float max = 0;
  for (float x : unit) max = std::max(max, std::fabs(x));
  for (uint32_t j = 0; j < kDim; ++j) EXPECT_NEAR(decoded[j], unit[j], max / 127.0f * 0.51f);
  EXPECT_EQ(BytesPerVector(Precision::kInt8, kDim), kDim + 4);
  EXPECT_EQ(BytesPerVector(Precision::kFloat32, kDim), kDim * 4);
}

TEST(VectorIndexTest, TheInt8KernelIsExactAtTheExtremesOfItsRange) {
  // The largest codes and query values the index makes, over 520 dimensions (the most where
  // the query keeps 15 bits), in rows of every remainder modulo four.
  constexpr size_t kDim = 520;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> sign(0, 1);
  std::vector<int16_t> q(kDim);
  for (auto& x : q) x = static_cast<int16_t>(sign(rng) ? 32512 : -32512);
  for (size_t rows : {1u, 3u, 4u, 7u, 64u}) {
    std::vector<int8_t> codes(rows * kDim);
    // Even rows agree with the query in every sign (the largest sum, 2^31 - 391k); odd rows
    // in two of three.
    for (size_t i = 0; i < codes.size(); ++i) {
      const size_t r = i / kDim, j = i % kDim;
      const bool agree = r % 2 == 0 || j % 3 != 0;
      codes[i] = static_cast<int8_t>((q[j] > 0) == agree ? 127 : -127);
    }
    std::vector<int32_t> out(rows);
    DotInt8Rows(q.data(), codes.data(), rows, kDim, out.data());
    for (size_t r = 0; r < rows; ++r) {
      int64_t want = 0;
      for (size_t j = 0; j < kDim; ++j) want += int64_t{q[j]} * codes[r * kDim + j];
      EXPECT_EQ(out[r], want) << rows << " rows, row " << r;
    }
  }
}

class PrecisionTest : public ::testing::TestWithParam<Precision> {};

INSTANTIATE_TEST_SUITE_P(VectorIndexTest, PrecisionTest,
                         ::testing::Values(Precision::kFloat32, Precision::kInt8),
                         [](const auto& info) { return std::string(PrecisionName(info.param)); });

TEST_P(PrecisionTest, FiltersOnEnvironmentEpisodeAndTime) {
  ExactIndex index(2, GetParam());
  ASSERT_TRUE(index.Add(1, std::vector<float>{1, 0}, {"house-a", "ep-1", 100}).ok());
  ASSERT_TRUE(index.Add(2, std::vector<float>{1, 0.1f}, {"house-a", "ep-2", 200}).ok());
  ASSERT_TRUE(index.Add(3, std::vector<float>{1, 0.2f}, {"house-b", "ep-3", 300}).ok());
  const std::vector<float> q{1, 0};
  auto ids = [&](const SearchFilter& f) {
    std::vector<int64_t> out;
    for (const auto& h : index.Search(q, 10, f)) out.push_back(h.id);
    return out;
  };
  SearchFilter all;
  EXPECT_EQ(ids(all), (std::vector<int64_t>{1, 2, 3}));
  SearchFilter house_a;
  house_a.environment_id = "house-a";
  EXPECT_EQ(ids(house_a), (std::vector<int64_t>{1, 2}));
  SearchFilter other_episodes = house_a;
  other_episodes.excluded_episode_id = "ep-1";
  EXPECT_EQ(ids(other_episodes), (std::vector<int64_t>{2}));
  SearchFilter one_episode;
  one_episode.episode_ids = {"ep-3"};
  EXPECT_EQ(ids(one_episode), (std::vector<int64_t>{3}));
  SearchFilter two_episodes;
  two_episodes.episode_ids = {"ep-3", "ep-1", "never-seen"};
  EXPECT_EQ(ids(two_episodes), (std::vector<int64_t>{1, 3}));
  // Hits of any search, filtered afterwards, keep their order.
  EXPECT_EQ(index.Filter({{3, 0.9f}, {2, 0.8f}, {1, 0.7f}, {99, 0.6f}}, two_episodes).size(), 2u);
  EXPECT_EQ(index.Tags(2)->episode_id, "ep-2");
  EXPECT_FALSE(index.Tags(99).has_value());
  SearchFilter window;
  window.from_ns = 150;
  window.to_ns = 250;
  EXPECT_EQ(ids(window), (std::vector<int64_t>{2}));
  SearchFilter nowhere;
  nowhere.environment_id = "nowhere";
  EXPECT_TRUE(ids(nowhere).empty());
  SearchFilter unseen;
  unseen.excluded_episode_id = "never-seen";
  EXPECT_EQ(ids(unseen).size(), 3u);
}

TEST_P(PrecisionTest, RemovesAndReplacesById) {
  ExactIndex index(2, GetParam());
  ASSERT_TRUE(index.Add(1, std::vector<float>{1, 0}, {}).ok());
  ASSERT_TRUE(index.Add(2, std::vector<float>{0, 1}, {}).ok());
  ASSERT_TRUE(index.Add(3, std::vector<float>{-1, 0}, {}).ok());
  EXPECT_TRUE(index.Remove(1));
  EXPECT_FALSE(index.Remove(1));
  ASSERT_TRUE(index.Add(4, std::vector<float>{0, -1}, {"env", "gone", 0}).ok());
  ASSERT_TRUE(index.Add(5, std::vector<float>{0, -2}, {"env", "gone", 0}).ok());
  EXPECT_EQ(index.RemoveEpisode("gone"), (std::vector<int64_t>{4, 5}));
  EXPECT_EQ(index.size(), 2u);
  auto hits = index.Search(std::vector<float>{-1, 0}, 1);
  ASSERT_EQ(hits.size(), 1u);
  EXPECT_EQ(hits[0].id, 3) << "the moved vector kept its id";
  EXPECT_NEAR(index.Vector(3)[0], -1.0f, 0.01f) << "and its values";
  EXPECT_NEAR(index.Vector(2)[1], 1.0f, 0.01f);
  ASSERT_TRUE(index.Add(2, std::vector<float>{-1, 0.01f}, {}).ok());  // replace
  EXPECT_EQ(index.size(), 2u);
  EXPECT_FALSE(index.Add(4, std::vector<float>{0, 0}, {}).ok());
  EXPECT_FALSE(index.Add(4, std::vector<float>{1, 2, 3}, {}).ok());
  EXPECT_FALSE(index.Add(4, std::vector<float>{NAN, 1}, {}).ok());
}

}  // namespace
}  // namespace vector_index_test
}  // namespace himm::server
