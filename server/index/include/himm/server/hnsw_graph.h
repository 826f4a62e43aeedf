#pragma once

// An HNSW graph (hnswlib 0.6.2) over L2-normalised vectors, ranked by cosine (inner product),
// each node labelled with its row's id. The one place himm touches hnswlib: its header defines
// functions outside any class, so only one translation unit of a program may include it.
//
// Threads: searches may run in parallel with each other, and Build inserts on several threads,
// but nothing may search while anything inserts or deletes (hnswlib takes no lock on its search
// path): SemanticIndex holds its reader-writer lock around them, and Build works on a graph no
// one else can see yet.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "himm/common/status.h"
#include "himm/server/vector_index.h"

namespace himm::server {

struct HnswOptions {
  size_t m = 16;                 // links per node
  size_t ef_construction = 100;  // candidate list while inserting
  unsigned threads = 0;          // Build's inserting threads; 0 = one per core
  size_t capacity = 0;           // nodes the graph is sized for first (it grows as needed)
};

class HnswGraph {
 public:
  // An empty graph.
  HnswGraph(uint32_t dimension, const HnswOptions& options);
  ~HnswGraph();
  HnswGraph(const HnswGraph&) = delete;
  HnswGraph& operator=(const HnswGraph&) = delete;

  // The graph of `vectors` (ids.size() rows of `dimension`, normalised), built on
  // options.threads threads. `stop` is asked every 50 ms; when it says true the build ends
  // and nullptr is returned. `progress` (may be empty) hears (inserted, total) once a second.
  // hnswlib's exceptions are rethrown once every thread has ended.
  static std::unique_ptr<HnswGraph> Build(uint32_t dimension, std::span<const int64_t> ids,
                                          std::span<const float> vectors,
                                          const HnswOptions& options,
                                          const std::function<bool()>& stop = {},
                                          const std::function<void(size_t, size_t)>& progress = {});
  // A graph saved by Save, with room for `capacity` nodes. UNAVAILABLE when hnswlib rejects
  // the file.
  static Result<std::unique_ptr<HnswGraph>> Load(const std::string& path, uint32_t dimension,
                                                 size_t capacity);
  Status Save(const std::string& path) const;

  uint32_t dimension() const { return dim_; }
  size_t elements() const;  // nodes, deleted ones included
  size_t deleted() const;
  size_t live() const { return elements() - deleted(); }
  bool Holds(int64_t id) const;                 // a live node has this label
  std::vector<int64_t> Labels() const;          // of every live node
  std::vector<float> Values(int64_t id) const;  // the node's vector; empty when not held

  // Adds `vector` (normalised) as `id`, or replaces the vector of a node already labelled so.
  void Add(int64_t id, std::span<const float> vector);
  // Marks the node of `id` deleted (searches skip it); false when none was live.
  bool Forget(int64_t id);

  // Candidate list while searching (at least the k asked).
  void SetEf(size_t ef);
  // The `k` nearest live nodes to the normalised `query`, best first, scored by cosine.
  std::vector<SearchHit> Search(std::span<const float> query, size_t k) const;

 private:
  struct Impl;
  explicit HnswGraph(uint32_t dimension);
  uint32_t dim_;
  std::unique_ptr<Impl> impl_;
};

// The threads Build uses for `requested` (0 = one per core).
unsigned HnswBuildThreads(unsigned requested);

}  // namespace himm::server
