// himm-bench-index: exact top-10 search latency of himm's ExactIndex for N vectors of 512
// dimensions, against the memory-bandwidth floor (bytes scanned / streaming-read bandwidth,
// measured in the same run).
//
//   himm-bench-index [--sizes 10000,100000,1000000] [--queries 20] [--dim 512] [--json]

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>

#include "himm/common/clock.h"
#include "himm/server/vector_index.h"

namespace {

using himm::SystemClock;

double NowS() { return static_cast<double>(SystemClock().MonotonicNs()) * 1e-9; }

// Streaming-read bandwidth in bytes/s: the best of 5 passes summing a 512 MiB array of
// 64-bit integers with independent accumulators (integer sums vectorise freely, so the loop is
// bound by memory, not arithmetic).
double ReadBandwidth() {
  std::vector<uint64_t> big(64u << 20, 1);
  double best = 0;
  volatile uint64_t sink = 0;
  for (int pass = 0; pass < 5; ++pass) {
    const double t0 = NowS();
    uint64_t acc[8] = {};
    for (size_t i = 0; i + 8 <= big.size(); i += 8) {
      for (size_t j = 0; j < 8; ++j) acc[j] += big[i + j];
    }
    sink = sink + std::accumulate(acc, acc + 8, uint64_t{0});
    best = std::max(best, static_cast<double>(big.size() * sizeof(uint64_t)) / (NowS() - t0));
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"himm-bench-index - exact top-10 latency against the memory-bandwidth floor"};
  std::vector<size_t> sizes = {10000, 100000, 1000000};
  int queries = 20;
  uint32_t dim = 512;
  bool json_out = false;
  app.add_option("--sizes", sizes, "Index sizes")->delimiter(',');
  app.add_option("--queries", queries, "Queries per size");
  app.add_option("--dim", dim, "Dimensions");
  app.add_flag("--json", json_out, "Print JSON");
  CLI11_PARSE(app, argc, argv);

  const double bandwidth = ReadBandwidth();
  std::fprintf(stderr, "streaming read bandwidth: %.2f GB/s\n", bandwidth * 1e-9);
  nlohmann::json results = nlohmann::json::array();
  std::mt19937 rng(42);
  std::normal_distribution<float> normal;
  // Clustered data: 64 centres, each vector a centre plus noise (like embeddings of places).
  std::vector<std::vector<float>> centres(64, std::vector<float>(dim));
  for (auto& c : centres) {
    for (float& x : c) x = normal(rng);
  }
  for (size_t n : sizes) {
    himm::server::ExactIndex index(dim);
    std::vector<float> v(dim);
    for (size_t i = 0; i < n; ++i) {
      const auto& c = centres[i % centres.size()];
      for (uint32_t j = 0; j < dim; ++j) v[j] = c[j] + 0.5f * normal(rng);
      (void)index.Add(static_cast<int64_t>(i) + 1, v, {"bench", "ep", 0});
    }
    std::vector<double> ms;
    for (int q = 0; q < queries; ++q) {
      for (uint32_t j = 0; j < dim; ++j)
        v[j] = centres[static_cast<size_t>(q) % 64][j] + normal(rng);
      const double t0 = NowS();
      const auto hits = index.Search(v, 10);
      ms.push_back((NowS() - t0) * 1e3);
      if (hits.size() != 10) return 1;
    }
    std::sort(ms.begin(), ms.end());
    const double p50 = ms[ms.size() / 2];
    const double floor_ms = static_cast<double>(n) * dim * sizeof(float) / bandwidth * 1e3;
    results.push_back({{"n", n},
                       {"dim", dim},
                       {"exact_top10_p50_ms", p50},
                       {"bandwidth_floor_ms", floor_ms},
                       {"ratio_to_floor", p50 / floor_ms}});
    if (!json_out) {
      std::printf("N=%-8zu exact top-10 p50 %9.3f ms   floor %9.3f ms   ratio %.2f\n", n, p50,
                  floor_ms, p50 / floor_ms);
    }
  }
  if (json_out) {
    std::printf("%s\n",
                nlohmann::json{{"read_bandwidth_gb_s", bandwidth * 1e-9}, {"results", results}}
                    .dump(2)
                    .c_str());
  }
  return 0;
}
