#include "faiss_hnsw.h"

#include <faiss/IndexHNSW.h>
#include <omp.h>

#include <algorithm>

#include "himm/common/clock.h"
#include "himm/server/vector_index.h"

namespace himm::bench {
namespace {

double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

FaissHnswRun RunFaissHnsw(const std::vector<float>& unit, uint32_t dim, int m, int ef_construction,
                          const std::vector<std::vector<float>>& queries,
                          const std::vector<std::set<int64_t>>& truth,
                          const std::vector<size_t>& efs) {
  FaissHnswRun run;
  const auto n = static_cast<faiss::Index::idx_t>(unit.size() / dim);
  faiss::IndexHNSWFlat index(static_cast<int>(dim), m, faiss::METRIC_INNER_PRODUCT);
  index.hnsw.efConstruction = ef_construction;
  run.threads = static_cast<unsigned>(omp_get_max_threads());
  const double t0 = NowS();
  index.add(n, unit.data());  // parallel over the rows (OpenMP)
  run.build_s = NowS() - t0;
  // One query at a time, as a robot's recall asks: a single thread, as himm's search.
  omp_set_num_threads(1);
  for (size_t ef : efs) {
    index.hnsw.efSearch = static_cast<int>(ef);
    std::vector<double> ms;
    size_t found = 0;
    std::vector<float> distances(10);
    std::vector<faiss::Index::idx_t> labels(10);
    for (size_t qi = 0; qi < queries.size(); ++qi) {
      const std::vector<float> q = server::Normalized(queries[qi]);
      const double s0 = NowS();
      index.search(1, q.data(), 10, distances.data(), labels.data());
      ms.push_back((NowS() - s0) * 1e3);
      for (faiss::Index::idx_t label : labels) found += truth[qi].count(label + 1);
    }
    std::sort(ms.begin(), ms.end());
    run.efs.push_back({ef, ms[ms.size() / 2],
                       static_cast<double>(found) / (10.0 * static_cast<double>(queries.size()))});
  }
  omp_set_num_threads(static_cast<int>(run.threads));
  return run;
}

}  // namespace himm::bench
