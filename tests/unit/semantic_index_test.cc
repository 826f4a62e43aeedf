#include "himm/server/semantic_index.h"

#include <gtest/gtest.h>

#include <fstream>
#include <random>
#include <set>

#include "store_backend.h"
#include "test_util.h"

namespace himm::server {
namespace semantic_index_test {
namespace {

// A guard against a hang, not a speed target: ThreadSanitizer builds take about a minute to
// build a 3000-vector graph on two cores.
constexpr int kIndexedWithinMs = 600000;

constexpr uint32_t kDim = 24;
const char* const kSpace = "test-24";

// Clustered vectors: real embeddings have structure, and graph search is only meaningful on
// data with structure (docs/benchmarks.md).
class Vectors {
 public:
  explicit Vectors(uint32_t seed) : rng_(seed) {
    std::normal_distribution<float> n(0, 1);
    for (auto& c : centres_) {
      c.resize(kDim);
      for (float& x : c) x = n(rng_);
    }
  }
  std::vector<float> Next() {
    std::normal_distribution<float> n(0, 0.35f);
    const auto& c = centres_[rng_() % centres_.size()];
    std::vector<float> v(kDim);
    for (uint32_t i = 0; i < kDim; ++i) v[i] = c[i] + n(rng_);
    return v;
  }

 private:
  std::mt19937 rng_;
  std::array<std::vector<float>, 12> centres_;
};

// The index over the vectors of both store backends (store_backend.h).
class SemanticIndexTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    ASSERT_NO_FATAL_FAILURE(backend_.Start());
    StoreOptions o = backend_.Options();
    o.synchronous = "normal";  // thousands of single-row commits; durability is not under test
    auto opened = Store::Open(o);
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    store_ = std::move(opened).value();
    ASSERT_TRUE(store_->vectors().RegisterSpaces({{kSpace, kDim, "client"}}).ok());
    sample_ = testing::SampleObservation("", 0);
  }

  IndexOptions Options(const std::string& kind) const {
    IndexOptions o;
    o.kind = kind;
    o.snapshot_dir = tmp_.file("index");
    return o;
  }

  std::unique_ptr<SemanticIndex> StartIndex(const IndexOptions& options) {
    auto index = std::make_unique<SemanticIndex>(
        store_->vectors(), options, std::vector<EmbeddingSpace>{{kSpace, kDim, "client"}});
    EXPECT_TRUE(index->Start().ok());
    return index;
  }
  std::unique_ptr<SemanticIndex> StartIndex(const std::string& kind) {
    return StartIndex(Options(kind));
  }

  // Puts `n` observations, every `every`-th in `b`, the others in `a`.
  void Fill(Vectors& gen, uint32_t n, uint32_t every, const std::string& a, const std::string& b) {
    Begin(a, "house-a");
    Begin(b, "house-a");
    for (uint32_t s = 0; s < n; ++s) Put(s % every ? a : b, s, gen.Next());
  }

  void Begin(const std::string& episode, const std::string& env) {
    ASSERT_TRUE(store_->episodes().BeginEpisode(testing::SampleEpisode(episode, env)).ok());
  }

  // Stores one observation whose global and region embeddings are `v`; returns its rowid.
  int64_t Put(const std::string& episode, uint32_t step, const std::vector<float>& v) {
    Observation o = sample_;
    o.episode_id = episode;
    o.step = step;
    o.global_embedding = {kSpace, v};
    o.regions[0].embedding = {kSpace, v};
    auto r = store_->episodes().PutObservation(o);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? r->observation_id : 0;
  }

  std::vector<int64_t> Ids(SemanticIndex& index, const std::vector<float>& q, size_t k,
                           const SearchFilter& f = {}, VectorKind kind = VectorKind::kGlobal) {
    auto hits = index.Search(kind, kSpace, q, k, f);
    EXPECT_TRUE(hits.ok()) << hits.status().ToString();
    std::vector<int64_t> out;
    if (hits.ok()) {
      for (const auto& h : *hits) out.push_back(h.id);
    }
    return out;
  }

  testing::StoreBackend backend_{GetParam()};
  testing::TempDir tmp_;
  std::unique_ptr<Store> store_;
  Observation sample_;
};

INSTANTIATE_TEST_SUITE_P(Backends, SemanticIndexTest, testing::StoreBackends(),
                         testing::StoreBackendName);

// SQLite alone hands out a deleted rowid again (PostgreSQL's identities never repeat).
class SqliteSemanticIndexTest : public SemanticIndexTest {};
INSTANTIATE_TEST_SUITE_P(Sqlite, SqliteSemanticIndexTest, ::testing::Values("sqlite"),
                         testing::StoreBackendName);

TEST_P(SemanticIndexTest, SearchesSeeEveryAcknowledgedWriteAndFilterOnEnvironment) {
  Begin("a-1", "house-a");
  Begin("b-1", "house-b");
  auto index = StartIndex("exact");
  Vectors gen(1);
  std::vector<std::vector<float>> stored;
  for (uint32_t s = 0; s < 40; ++s) {
    stored.push_back(gen.Next());
    Put(s % 2 ? "a-1" : "b-1", s, stored.back());
    index->Notify();
    // Read your writes: the row just acknowledged is its own nearest neighbour at once.
    const auto top = Ids(*index, stored.back(), 1);
    ASSERT_EQ(top.size(), 1u);
    EXPECT_EQ(top[0], static_cast<int64_t>(s + 1)) << "step " << s;
  }
  SearchFilter house_a;
  house_a.environment_id = "house-a";
  const auto ids = Ids(*index, stored[0], 40, house_a);
  EXPECT_EQ(ids.size(), 20u);
  for (int64_t id : ids) EXPECT_EQ(id % 2, 0) << "odd steps (even rowids) are house-a";
  // Regions are indexed as their own kind, with their own rowids.
  EXPECT_EQ(Ids(*index, stored[7], 1, {}, VectorKind::kRegion), std::vector<int64_t>{8});
  auto bad = index->Search(VectorKind::kGlobal, kSpace, std::vector<float>(3, 1.0f), 1);
  EXPECT_EQ(bad.status().code(), Code::kInvalidArgument);
  bad = index->Search(VectorKind::kGlobal, "no-such-space", stored[0], 1);
  EXPECT_EQ(bad.status().code(), Code::kInvalidArgument);
}

TEST_P(SemanticIndexTest, GraphSearchAgreesWithTheExactScan) {
  Begin("a-1", "house-a");
  Vectors gen(2);
  for (uint32_t s = 0; s < 3000; ++s) Put("a-1", s, gen.Next());
  auto exact = StartIndex("exact");
  auto graph = StartIndex("hnsw");
  ASSERT_TRUE(graph->WaitIndexed(kIndexedWithinMs));
  const IndexStats stats = graph->Stats();
  EXPECT_EQ(stats.graphs, 2u);  // global and region partitions
  EXPECT_EQ(stats.graph_vectors, 6000u);
  EXPECT_EQ(stats.pending, 0u);
  size_t found = 0, wanted = 0;
  for (int i = 0; i < 50; ++i) {
    const auto q = gen.Next();
    const auto truth = Ids(*exact, q, 10);
    const auto got = Ids(*graph, q, 10);
    const std::set<int64_t> t(truth.begin(), truth.end());
    for (int64_t id : got) found += t.count(id);
    wanted += truth.size();
  }
  EXPECT_GE(static_cast<double>(found) / static_cast<double>(wanted), 0.95);
}

TEST_P(SemanticIndexTest, AnInt8SpaceHoldsAQuarterOfTheBytesAndRanksAsFloat32) {
  Vectors gen(4);
  Fill(gen, 1500, 3, "a-1", "a-2");
  auto f32 = StartIndex("exact");
  IndexOptions o = Options("exact");
  o.int8_spaces = {kSpace};
  auto int8 = StartIndex(o);
  const IndexStats a = f32->Stats(), b = int8->Stats();
  EXPECT_EQ(a.int8_vectors, 0u);
  EXPECT_EQ(b.int8_vectors, 3000u);  // global and region vectors
  EXPECT_EQ(a.exact_bytes, 3000u * kDim * 4);
  EXPECT_EQ(b.exact_bytes, 3000u * (kDim + 4));
  for (int i = 0; i < 30; ++i) {
    const auto q = gen.Next();
    for (VectorKind kind : {VectorKind::kGlobal, VectorKind::kRegion}) {
      auto want = f32->Search(kind, kSpace, q, 10), got = int8->Search(kind, kSpace, q, 10);
      ASSERT_TRUE(want.ok() && got.ok());
      ASSERT_EQ(got->size(), want->size());
      for (size_t j = 0; j < want->size(); ++j) {
        EXPECT_EQ((*got)[j].id, (*want)[j].id) << "query " << i << " rank " << j;
        // Rescored on the stored float32 vectors: the cosine itself, not the codes' estimate.
        EXPECT_NEAR((*got)[j].score, (*want)[j].score, 1e-5);
      }
    }
  }
  // Candidates whose rows were deleted after the index took them (it is not told here) have
  // no stored values to be rescored on: they drop out, and the rest still rank.
  SearchFilter house_a;
  house_a.environment_id = "house-a";
  ASSERT_TRUE(store_->episodes().DeleteEpisode("a-2").ok());
  const auto q = gen.Next();
  SearchFilter kept = house_a;
  kept.episode_ids = {"a-1"};
  const auto hits = Ids(*int8, q, 10, house_a);
  EXPECT_EQ(hits.size(), 10u);
  EXPECT_EQ(hits, Ids(*f32, q, 10, kept));
}

TEST_P(SemanticIndexTest, FiltersNeverLoseResultsOfTheGraph) {
  // One big episode and a small one in the same building: excluding the big one leaves
  // almost nothing of what the graph returns first, and the search must still find the rest.
  Begin("big", "house-a");
  Begin("small", "house-a");
  Vectors gen(3);
  std::set<int64_t> small;
  for (uint32_t s = 0; s < 1500; ++s) Put("big", s, gen.Next());
  for (uint32_t s = 0; s < 8; ++s) small.insert(Put("small", s, gen.Next()));
  auto graph = StartIndex("hnsw");
  ASSERT_TRUE(graph->WaitIndexed(kIndexedWithinMs));
  SearchFilter others;
  others.environment_id = "house-a";
  others.excluded_episode_id = "big";
  const auto ids = Ids(*graph, gen.Next(), 5, others);
  ASSERT_EQ(ids.size(), 5u);
  for (int64_t id : ids) EXPECT_TRUE(small.contains(id)) << id;
  SearchFilter named;
  named.episode_ids = {"small"};
  EXPECT_EQ(Ids(*graph, gen.Next(), 20, named).size(), 8u);
}

TEST_P(SemanticIndexTest, SnapshotsAreReloadedAndReconciledWithTheRows) {
  Begin("a-1", "house-a");
  Begin("a-2", "house-a");
  Vectors gen(4);
  for (uint32_t s = 0; s < 800; ++s) Put(s < 400 ? "a-1" : "a-2", s, gen.Next());
  {
    auto index = StartIndex("hnsw");
    ASSERT_TRUE(index->WaitIndexed(kIndexedWithinMs));
    index->Stop();  // writes the snapshots
  }
  // While the server is down: one episode goes, new rows come.
  ASSERT_TRUE(store_->episodes().DeleteEpisode("a-1").ok());
  Begin("a-3", "house-a");
  std::vector<float> late = gen.Next();
  const int64_t late_id = Put("a-3", 0, late);

  auto index = StartIndex("hnsw");
  EXPECT_EQ(index->Stats().snapshots_loaded, 2u);
  ASSERT_TRUE(index->WaitIndexed(kIndexedWithinMs));
  const IndexStats stats = index->Stats();
  EXPECT_EQ(stats.vectors, 2u * 401);
  EXPECT_EQ(stats.graph_vectors, 2u * 401);
  EXPECT_EQ(Ids(*index, late, 1), std::vector<int64_t>{late_id});
  // Nothing of the deleted episode comes back.
  for (int64_t id : Ids(*index, gen.Next(), 100)) EXPECT_GT(id, 400) << id;
}

TEST_P(SemanticIndexTest, ACorruptSnapshotIsRebuiltNotTrusted) {
  Begin("a-1", "house-a");
  Vectors gen(5);
  std::vector<std::vector<float>> stored;
  for (uint32_t s = 0; s < 300; ++s) {
    stored.push_back(gen.Next());
    Put("a-1", s, stored.back());
  }
  {
    auto index = StartIndex("hnsw");
    ASSERT_TRUE(index->WaitIndexed(kIndexedWithinMs));
  }  // the destructor stops the index and writes the snapshots
  size_t corrupted = 0;
  for (const auto& entry : std::filesystem::directory_iterator(tmp_.file("index"))) {
    if (entry.path().extension() != ".hnsw") continue;
    // Every bit of the middle byte flipped: writing a constant there was no change at all
    // when the byte already held it (the graph's layout differs from run to run).
    std::fstream f(entry.path(), std::ios::in | std::ios::out | std::ios::binary);
    const auto middle = static_cast<std::streamoff>(entry.file_size() / 2);
    f.seekg(middle);
    const int byte = f.get();
    ASSERT_NE(byte, EOF);
    f.seekp(middle);
    f.put(static_cast<char>(~byte));
    ++corrupted;
  }
  ASSERT_EQ(corrupted, 2u);
  auto index = StartIndex("hnsw");
  EXPECT_EQ(index->Stats().snapshots_loaded, 0u);
  ASSERT_TRUE(index->WaitIndexed(kIndexedWithinMs));
  EXPECT_EQ(Ids(*index, stored[123], 1), std::vector<int64_t>{124});
}

TEST_P(SqliteSemanticIndexTest, RowidsGivenOutAgainAfterADeletionAreIndexed) {
  Begin("old", "house-a");
  auto index = StartIndex("exact");
  Vectors gen(6);
  const std::vector<float> old_vector = gen.Next();
  const int64_t old_id = Put("old", 0, old_vector);
  index->Notify();
  ASSERT_EQ(Ids(*index, old_vector, 1), std::vector<int64_t>{old_id});
  ASSERT_TRUE(store_->episodes().DeleteEpisode("old").ok());
  index->EpisodeDeleted("old");
  Begin("new", "house-a");
  const std::vector<float> new_vector = gen.Next();
  const int64_t new_id = Put("new", 0, new_vector);
  index->Notify();
  EXPECT_EQ(new_id, old_id) << "SQLite hands the largest rowid out again";
  const auto ids = Ids(*index, new_vector, 5);
  EXPECT_EQ(ids, std::vector<int64_t>{new_id});
  SearchFilter old_episode;
  old_episode.episode_ids = {"old"};
  EXPECT_TRUE(Ids(*index, old_vector, 5, old_episode).empty());
}

TEST_P(SemanticIndexTest, WritesAndDeletionsDuringAGraphBuildAreInTheInstalledGraph) {
  Vectors gen(8);
  Fill(gen, 2000, 4, "a-1", "a-2");
  IndexOptions o = Options("hnsw");
  o.build_threads = 2;
  auto index = StartIndex(o);
  // The graphs are built off the lock from a copy of the rows: keep writing (and delete an
  // episode) until both are installed, so that rows arrive between the copy and the install.
  std::vector<std::pair<int64_t, std::vector<float>>> written;
  bool deleted = false;
  for (uint32_t s = 2000;
       (index->Stats().graphs < 2 && written.size() < 500) || written.size() < 20; ++s) {
    written.emplace_back(0, gen.Next());
    written.back().first = Put("a-1", s, written.back().second);
    index->Notify();
    if (!deleted) {
      ASSERT_TRUE(store_->episodes().DeleteEpisode("a-2").ok());
      index->EpisodeDeleted("a-2");
      deleted = true;
    }
    // Read your writes holds while the graph is built (the partition is searched exactly).
    ASSERT_EQ(Ids(*index, written.back().second, 1), std::vector<int64_t>{written.back().first});
  }
  ASSERT_TRUE(index->WaitIndexed(kIndexedWithinMs));
  const IndexStats stats = index->Stats();
  const uint64_t live = 1500 + written.size();  // a-2 held every fourth of the 2000
  EXPECT_EQ(stats.graphs, 2u);
  EXPECT_EQ(stats.vectors, 2 * live);
  EXPECT_EQ(stats.graph_vectors, 2 * live) << "every row written during the build is a node";
  EXPECT_EQ(stats.pending, 0u);
  // Found by the graph now (approximately: nearly all are their own nearest neighbour).
  size_t found = 0;
  for (const auto& [id, v] : written) found += Ids(*index, v, 1) == std::vector<int64_t>{id};
  EXPECT_GE(static_cast<double>(found), 0.95 * static_cast<double>(written.size()));
  SearchFilter gone;
  gone.episode_ids = {"a-2"};
  EXPECT_TRUE(Ids(*index, gen.Next(), 10, gone).empty());
}

}  // namespace
}  // namespace semantic_index_test
}  // namespace himm::server
