#pragma once

// FAISS's IndexHNSWFlat (Debian libfaiss, a bench-only dependency) on the same vectors and
// queries as himm's graph, for himm-bench-index to print side by side. Built only where
// libfaiss-dev is installed (HIMM_BENCH_FAISS).

#include <cstddef>
#include <cstdint>
#include <set>
#include <vector>

namespace himm::bench {

struct FaissHnswRun {
  double build_s = 0;
  unsigned threads = 0;  // OpenMP threads of the build
  struct Ef {
    size_t ef = 0;
    double p50_ms = 0;
    double recall_at_10 = 0;
  };
  std::vector<Ef> efs;
};

// Builds IndexHNSWFlat(dim, m, inner product; ef_construction) over `unit` (normalised rows,
// row i is id i + 1) and searches each query one at a time with every ef in `efs`: p50 and
// recall@10 against `truth`.
FaissHnswRun RunFaissHnsw(const std::vector<float>& unit, uint32_t dim, int m, int ef_construction,
                          const std::vector<std::vector<float>>& queries,
                          const std::vector<std::set<int64_t>>& truth,
                          const std::vector<size_t>& efs);

}  // namespace himm::bench
