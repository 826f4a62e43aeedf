// himm-bench-index: exact top-10 search latency of himm's ExactIndex for N vectors of 512
// dimensions, against the memory-bandwidth floor (bytes scanned / streaming-read bandwidth of
// a buffer of the same size, measured in the same run; read_floor.h); a ratio below 1.0
// fails the bench. Then the int8 index: its scan and the float32 re-ranking of its
// candidates, recall@10 against the float32 results, its speed against the float32 floor and
// against its own; and HNSW (hnswlib) build rate, latency and recall@10 against the exact
// results, for sizes up to --hnsw-max-n.
//
//   himm-bench-index [--sizes 10000,100000,1000000] [--queries 20] [--dim 512]
//                    [--candidates 2,4,8] [--hnsw-max-n 100000] [--json]

#include <unistd.h>
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>

#include <set>

#include "himm/common/clock.h"
#include "himm/common/digest.h"
#include "himm/common/logging.h"
#include "himm/server/hnsw_graph.h"
#include "himm/server/vector_index.h"
#include "read_floor.h"
#ifdef HIMM_BENCH_FAISS
#include "faiss_hnsw.h"
#endif

namespace {

using himm::SystemClock;

double NowS() { return static_cast<double>(SystemClock().MonotonicNs()) * 1e-9; }

// Data with structure, as embeddings have: a random 16-dimensional subspace of the `dim`
// dimensions plus a little noise. (On uniform random vectors every graph index collapses,
// which says nothing about real use.)
class StructuredVectors {
 public:
  explicit StructuredVectors(uint32_t dim) : dim_(dim), basis_(static_cast<size_t>(dim) * kRank) {
    for (float& x : basis_) x = normal_(rng_);
  }
  void Sample(std::vector<float>& v) {
    float z[kRank];
    for (float& x : z) x = normal_(rng_);
    for (uint32_t j = 0; j < dim_; ++j) {
      float s = 0.05f * normal_(rng_);
      for (int r = 0; r < kRank; ++r) s += basis_[static_cast<size_t>(j) * kRank + r] * z[r];
      v[j] = s;
    }
  }

 private:
  static constexpr int kRank = 16;
  uint32_t dim_;
  std::mt19937 rng_{42};
  std::normal_distribution<float> normal_;
  std::vector<float> basis_;
};

using himm::server::ExactIndex;
using himm::server::SearchHit;

double P50(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

double RecallAt10(const std::vector<SearchHit>& hits, const std::set<int64_t>& truth) {
  size_t found = 0;
  for (const SearchHit& h : hits) found += truth.count(h.id);
  return static_cast<double>(found) / 10.0;
}

// The int8 index over the same vectors: for each candidate count (per result kept), the p50
// of its scan plus the float32 re-ranking of its candidates from `originals` (row i-1 is id
// i), recall@10 against the float32 results `truth`, and the ratios to both floors.
void BenchInt8(const std::vector<float>& originals, const std::vector<std::vector<float>>& queries,
               const std::vector<std::set<int64_t>>& truth, uint32_t dim,
               const std::vector<size_t>& candidates, double f32_floor_ms, bool json_out,
               nlohmann::json& row) {
  const size_t n = originals.size() / dim;
  ExactIndex index(dim, himm::server::Precision::kInt8);
  for (size_t i = 0; i < n; ++i) {
    (void)index.Add(static_cast<int64_t>(i) + 1, {originals.data() + i * dim, dim},
                    {"bench", "ep", 0});
  }
  const size_t bytes = n * himm::server::BytesPerVector(himm::server::Precision::kInt8, dim);
  const himm::bench::ReadFloor floor = himm::bench::MeasureReadFloor(bytes);
  const double floor_ms = static_cast<double>(bytes) / floor.bytes_per_s * 1e3;
  row["int8"] = {
      {"bytes_per_vector", himm::server::BytesPerVector(himm::server::Precision::kInt8, dim)},
      {"f32_bytes_per_vector",
       himm::server::BytesPerVector(himm::server::Precision::kFloat32, dim)},
      {"bandwidth_floor_ms", floor_ms},
      {"read_bandwidth_gb_s", floor.bytes_per_s * 1e-9},
      {"floor_kernel", floor.kernel}};
  auto original = [&](int64_t id) {
    return std::span<const float>(originals.data() + static_cast<size_t>(id - 1) * dim, dim);
  };
  for (size_t per : candidates) {
    std::vector<double> scan_ms, total_ms;
    double recall = 0;
    for (size_t qi = 0; qi < queries.size(); ++qi) {
      const std::vector<float> q = himm::server::Normalized(queries[qi]);
      const double t0 = NowS();
      const auto found = index.Search(q, 10 * per);
      const double t1 = NowS();
      const auto hits = himm::server::Rescore(q, found, 10, original);
      const double t2 = NowS();
      scan_ms.push_back((t1 - t0) * 1e3);
      total_ms.push_back((t2 - t0) * 1e3);
      recall += RecallAt10(hits, truth[qi]);
    }
    recall /= static_cast<double>(queries.size());
    const double p50 = P50(total_ms), scan_p50 = P50(scan_ms);
    himm::bench::RequireAtOrAboveFloor("himm-bench-index",
                                       "the int8 scan over " + std::to_string(n) + " vectors",
                                       scan_p50 / floor_ms, floor);
    row["int8"]["candidates_" + std::to_string(per) + "k"] = {
        {"p50_ms", p50},
        {"scan_p50_ms", scan_p50},
        {"recall_at_10", recall},
        {"speedup_vs_f32_floor", f32_floor_ms / p50},
        {"ratio_to_int8_floor", scan_p50 / floor_ms}};
    if (!json_out) {
      std::printf(
          "           int8 %zux%-3zu candidates p50 %8.3f ms (scan %.3f, %.2f x its floor %.3f ms)"
          "   recall@10 %.3f   %4.1fx faster than the f32 floor\n",
          per, size_t{10}, p50, scan_p50, scan_p50 / floor_ms, floor_ms, recall,
          f32_floor_ms / p50);
    }
  }
}

// The ef values both graphs are searched with.
const std::vector<size_t> kEfs = {16, 32, 64, 128};

struct EfResult {
  size_t ef = 0;
  double p50_ms = 0, recall = 0;
};

// The first ef (the fastest) reaching `recall`, or nullptr.
const EfResult* AtRecall(const std::vector<EfResult>& runs, double recall) {
  for (const EfResult& r : runs) {
    if (r.recall >= recall) return &r;
  }
  return nullptr;
}

// The graph saved as a snapshot, then read back as himmd does at start (its checksum, then
// hnswlib's load).
void BenchSnapshot(std::unique_ptr<himm::server::HnswGraph> graph, size_t n, uint32_t dim,
                   bool json_out, nlohmann::json& row) {
  const std::string path = (std::filesystem::temp_directory_path() /
                            ("himm-bench-index-" + std::to_string(getpid()) + ".hnsw"))
                               .string();
  const double s0 = NowS();
  const himm::Status saved = graph->Save(path);
  const double save_s = NowS() - s0;
  graph.reset();
  const double l0 = NowS();
  const auto checksum = himm::FileFnv1a64(path);
  auto loaded = himm::server::HnswGraph::Load(path, dim, n + 1024);
  const double load_s = NowS() - l0;
  const auto file_bytes = std::filesystem::file_size(path);
  std::filesystem::remove(path);
  if (!saved.ok() || !checksum.ok() || !loaded.ok() || (*loaded)->live() != n) {
    std::fprintf(stderr, "himm-bench-index: the graph snapshot did not round-trip\n");
    std::exit(1);
  }
  row["hnsw_snapshot"] = {{"bytes", file_bytes}, {"save_s", save_s}, {"load_s", load_s}};
  if (!json_out) {
    std::printf("           HNSW snapshot %.2f GB, saved in %.1f s, checked and loaded in %.1f s\n",
                static_cast<double>(file_bytes) * 1e-9, save_s, load_s);
  }
}

#ifdef HIMM_BENCH_FAISS
// FAISS's IndexHNSWFlat with the same parameters on the same data, and both graphs at equal
// recall: each one's fastest ef reaching 0.95.
void BenchFaiss(const std::vector<float>& unit, const std::vector<std::vector<float>>& queries,
                const std::vector<std::set<int64_t>>& truth, uint32_t dim,
                const std::vector<EfResult>& himm_runs, bool json_out, nlohmann::json& row) {
  const himm::bench::FaissHnswRun faiss =
      himm::bench::RunFaissHnsw(unit, dim, 16, 100, queries, truth, kEfs);
  std::vector<EfResult> faiss_runs;
  nlohmann::json fj = {{"build_s", faiss.build_s}, {"build_threads", faiss.threads}};
  for (const auto& e : faiss.efs) {
    faiss_runs.push_back({e.ef, e.p50_ms, e.recall_at_10});
    fj["ef" + std::to_string(e.ef)] = {{"p50_ms", e.p50_ms}, {"recall_at_10", e.recall_at_10}};
    if (!json_out) {
      std::printf("           FAISS IndexHNSWFlat ef=%-4zu p50 %8.3f ms   recall@10 %.3f\n", e.ef,
                  e.p50_ms, e.recall_at_10);
    }
  }
  row["faiss_hnsw_flat"] = fj;
  const EfResult* h = AtRecall(himm_runs, 0.95);
  const EfResult* f = AtRecall(faiss_runs, 0.95);
  if (h && f) {
    row["at_recall_0_95"] = {{"himm_ef", h->ef},         {"himm_qps", 1e3 / h->p50_ms},
                             {"faiss_ef", f->ef},        {"faiss_qps", 1e3 / f->p50_ms},
                             {"himm_recall", h->recall}, {"faiss_recall", f->recall}};
    if (!json_out) {
      std::printf(
          "           at recall@10 >= 0.95: himm ef=%zu %.0f queries/s (%.3f), FAISS ef=%zu "
          "%.0f queries/s (%.3f); FAISS build %.1f s on %u threads\n",
          h->ef, 1e3 / h->p50_ms, h->recall, f->ef, 1e3 / f->p50_ms, f->recall, faiss.build_s,
          faiss.threads);
    }
  }
}
#endif

// HNSW (M=16, ef_construction=100) built over `stored` by himm's HnswGraph on `threads`
// threads (as himmd builds a partition's graph), searched with every ef in kEfs: latency,
// recall@10 against the exact results `truth`, speed-up over the exact p50; then saved and
// loaded again as a snapshot is (the file, then its FNV-1a checksum and hnswlib's load); then,
// where the bench has FAISS, IndexHNSWFlat with the same parameters on the same data.
void BenchHnsw(const std::vector<float>& stored, const std::vector<std::vector<float>>& queries,
               const std::vector<std::set<int64_t>>& truth, uint32_t dim, unsigned threads,
               double exact_p50, bool json_out, nlohmann::json& row) {
  const size_t n = stored.size() / dim;
  std::vector<int64_t> ids(n);
  std::vector<float> unit(stored.size());
  for (size_t i = 0; i < n; ++i) {
    ids[i] = static_cast<int64_t>(i) + 1;
    const auto v = himm::server::Normalized({stored.data() + i * dim, dim});
    std::copy(v.begin(), v.end(), unit.begin() + static_cast<std::ptrdiff_t>(i * dim));
  }
  const himm::server::HnswOptions options{.m = 16, .ef_construction = 100, .threads = threads};
  const double b0 = NowS();
  auto graph =
      himm::server::HnswGraph::Build(dim, ids, unit, options, {}, [&](size_t done, size_t total) {
        std::fprintf(stderr, "\r  HNSW build: %zu of %zu", done, total);
      });
  const double build_s = NowS() - b0;
  std::fprintf(stderr, "\r%60s\r", "");
  const unsigned used = himm::server::HnswBuildThreads(threads);
  row["hnsw_build_threads"] = used;
  row["hnsw_build_s"] = build_s;
  row["hnsw_build_inserts_per_s"] = static_cast<double>(n) / build_s;
  if (!json_out) {
    std::printf("           HNSW M=16 build %.1f s, %.0f inserts/s on %u threads\n", build_s,
                static_cast<double>(n) / build_s, used);
  }
  std::vector<EfResult> himm_runs;
  for (size_t ef : kEfs) {
    graph->SetEf(ef);
    std::vector<double> hms;
    double recall = 0;
    for (size_t qi = 0; qi < queries.size(); ++qi) {
      const std::vector<float> q = himm::server::Normalized(queries[qi]);
      const double t0 = NowS();
      const auto hits = graph->Search(q, 10);
      hms.push_back((NowS() - t0) * 1e3);
      recall += RecallAt10(hits, truth[qi]);
    }
    himm_runs.push_back({ef, P50(hms), recall / static_cast<double>(queries.size())});
    const EfResult& r = himm_runs.back();
    row["hnsw_ef" + std::to_string(ef)] = {{"p50_ms", r.p50_ms},
                                           {"recall_at_10", r.recall},
                                           {"speedup_vs_exact", exact_p50 / r.p50_ms}};
    if (!json_out) {
      std::printf(
          "           HNSW M=16 ef=%-4zu p50 %8.3f ms   recall@10 %.3f   %6.1fx faster than "
          "exact\n",
          ef, r.p50_ms, r.recall, exact_p50 / r.p50_ms);
    }
  }
  BenchSnapshot(std::move(graph), n, dim, json_out, row);
#ifdef HIMM_BENCH_FAISS
  BenchFaiss(unit, queries, truth, dim, himm_runs, json_out, row);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-bench-index", "warn");
  CLI::App app{"himm-bench-index - exact top-10 latency against the memory-bandwidth floor"};
  std::vector<size_t> sizes = {10000, 100000, 1000000};
  int queries = 20;
  uint32_t dim = 512;
  bool json_out = false;
  size_t hnsw_max_n = 100000;
  unsigned threads = 0;
  std::vector<size_t> candidates = {2, 4, 8};
  app.add_option("--sizes", sizes, "Index sizes")->delimiter(',');
  app.add_option("--candidates", candidates,
                 "int8: candidates re-ranked in float32, per result kept")
      ->delimiter(',');
  app.add_option("--queries", queries, "Queries per size");
  app.add_option("--dim", dim, "Dimensions");
  app.add_flag("--json", json_out, "Print JSON");
  app.add_option("--hnsw-max-n", hnsw_max_n, "Largest size HNSW is built for (builds are slow)");
  app.add_option("--threads", threads, "HNSW build threads (default 0: one per core)");
  CLI11_PARSE(app, argc, argv);

  nlohmann::json results = nlohmann::json::array();
  StructuredVectors vectors(dim);
  for (size_t n : sizes) {
    ExactIndex index(dim);
    std::vector<float> stored(n * dim);  // the originals: id i is row i-1
    std::vector<float> v(dim);
    for (size_t i = 0; i < n; ++i) {
      vectors.Sample(v);
      (void)index.Add(static_cast<int64_t>(i) + 1, v, {"bench", "ep", 0});
      std::copy(v.begin(), v.end(), stored.begin() + static_cast<std::ptrdiff_t>(i * dim));
    }
    std::vector<std::vector<float>> query_set(static_cast<size_t>(queries),
                                              std::vector<float>(dim));
    for (auto& q : query_set) vectors.Sample(q);
    std::vector<double> ms;
    std::vector<std::set<int64_t>> truth;
    for (const auto& q : query_set) {
      const double t0 = NowS();
      const auto hits = index.Search(q, 10);
      ms.push_back((NowS() - t0) * 1e3);
      if (hits.size() != 10) return 1;
      std::set<int64_t> ids;
      for (const auto& h : hits) ids.insert(h.id);
      truth.push_back(std::move(ids));
    }
    const double p50 = P50(ms);
    // The floor: streaming the index's bytes, in a buffer of their size (so in the same
    // level of the caches), measured now.
    const size_t bytes = n * dim * sizeof(float);
    const himm::bench::ReadFloor floor = himm::bench::MeasureReadFloor(bytes);
    const double floor_ms = static_cast<double>(bytes) / floor.bytes_per_s * 1e3;
    nlohmann::json kernels = nlohmann::json::object();
    for (const auto& k : floor.kernels) kernels[k.name] = k.bytes_per_s * 1e-9;
    nlohmann::json row = {{"n", n},
                          {"dim", dim},
                          {"exact_top10_p50_ms", p50},
                          {"bandwidth_floor_ms", floor_ms},
                          {"read_bandwidth_gb_s", floor.bytes_per_s * 1e-9},
                          {"floor_kernel", floor.kernel},
                          {"floor_kernels_gb_s", kernels},
                          {"ratio_to_floor", p50 / floor_ms}};
    himm::bench::RequireAtOrAboveFloor("himm-bench-index",
                                       "exact top-10 over " + std::to_string(n) + " vectors",
                                       p50 / floor_ms, floor);
    if (!json_out) {
      std::printf(
          "N=%-8zu exact top-10 p50 %9.3f ms   floor %9.3f ms (%.1f GB/s, %s)   ratio %.2f\n", n,
          p50, floor_ms, floor.bytes_per_s * 1e-9, floor.kernel.c_str(), p50 / floor_ms);
    }
    BenchInt8(stored, query_set, truth, dim, candidates, floor_ms, json_out, row);
    if (n <= hnsw_max_n) BenchHnsw(stored, query_set, truth, dim, threads, p50, json_out, row);
    results.push_back(row);
  }
  if (json_out) {
    std::printf("%s\n", nlohmann::json{{"results", results}}.dump(2).c_str());
  }
  return 0;
}
