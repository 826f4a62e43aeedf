#include "himm/server/vector_index.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

namespace himm::server {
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

TEST(VectorIndexTest, FiltersOnEnvironmentEpisodeAndTime) {
  ExactIndex index(2);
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

TEST(VectorIndexTest, RemovesAndReplacesById) {
  ExactIndex index(2);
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
  ASSERT_TRUE(index.Add(2, std::vector<float>{-1, 0.01f}, {}).ok());  // replace
  EXPECT_EQ(index.size(), 2u);
  EXPECT_FALSE(index.Add(4, std::vector<float>{0, 0}, {}).ok());
  EXPECT_FALSE(index.Add(4, std::vector<float>{1, 2, 3}, {}).ok());
  EXPECT_FALSE(index.Add(4, std::vector<float>{NAN, 1}, {}).ok());
}

}  // namespace
}  // namespace himm::server
