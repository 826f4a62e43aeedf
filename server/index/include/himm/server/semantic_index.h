#pragma once

// The in-memory search side of the semantic space: for every (vector kind, embedding space,
// environment) a partition holding an exact index of all its vectors and, when it is large
// enough, an HNSW graph (hnswlib) over most of them.
//
//  - The store is the truth. At start every vector is read from SQLite; graphs are loaded
//    from their snapshots (checked against a checksum, reconciled with the rows) or built.
//  - Ingest never waits on a graph: new rows go into the exact index at once; an indexer
//    thread moves them into the graph in small batches. Until then they are the partition's
//    tail, searched exactly next to the graph. A partition without a graph gets one built on
//    every core off the lock (graph_build.h), searched exactly until it is installed.
//  - Searches see every acknowledged write (read your writes): a search first takes in rows
//    committed since the last one.
//  - Partitioning by environment makes the usual filter (this building) free; the other
//    filters run on the exact tags after the graph, with an exact search when too few graph
//    hits survive them, so a filter never loses results.

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <tuple>
#include <vector>

#include "himm/common/mutex.h"
#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/server/store.h"
#include "himm/server/vector_index.h"

namespace himm::server {

struct IndexOptions {
  // exact (scan every vector), hnsw (a graph for every partition) or auto (a graph for
  // partitions of at least hnsw_min_vectors). Default: auto.
  std::string kind = "auto";
  // Partition size from which auto builds a graph; below it an exact scan is as fast.
  // Default: 20000.
  size_t hnsw_min_vectors = 20000;
  // HNSW links per node (M). Default: 16.
  size_t hnsw_m = 16;
  // HNSW candidate list while building. Default: 100.
  size_t hnsw_ef_construction = 100;
  // HNSW candidate list while searching (at least the k asked for). Default: 64; recall@10
  // 0.99 on structured 512-d data at 100k (docs/benchmarks.md).
  size_t hnsw_ef_search = 64;
  // Threads that build a partition's graph when it has none (at start without a snapshot,
  // on crossing hnsw_min_vectors, after a rebuild); the graph is searched once complete, the
  // partition exactly until then. Vectors arriving afterwards go in one at a time. 0 = one
  // per core. Default: 0.
  unsigned build_threads = 0;
  // Where graph snapshots live; empty = "<store.path>.index" (himmd fills it in; a library
  // user who leaves it empty gets no snapshots). Default: empty.
  std::string snapshot_dir;
  // Spaces whose vectors the index holds as int8 codes (a quarter of the memory and of the
  // bytes each exact scan streams); their searches re-rank int8_candidates x k candidates on
  // the float32 vectors read back from the store. Graphs of these spaces are built from the
  // decoded codes. Default: none.
  std::vector<std::string> int8_spaces;
  // Candidates per result an int8 search re-ranks in float32. Default: 4; recall@10 1.000 on
  // structured 512-d data at 10k to 1M (docs/benchmarks.md).
  size_t int8_candidates = 4;
  // How often the indexer writes snapshots of graphs that changed (they are also written at
  // shutdown). Default: 300 s.
  int snapshot_interval_s = 300;
};

struct IndexStats {
  uint64_t vectors = 0;           // in all exact indexes
  uint64_t partitions = 0;        // (kind, space, environment) triples
  uint64_t graphs = 0;            // partitions with an HNSW graph
  uint64_t graph_vectors = 0;     // live vectors inside graphs
  uint64_t pending = 0;           // vectors waiting for their graph (searched exactly)
  uint64_t snapshots_loaded = 0;  // graphs taken from snapshots at start
  uint64_t int8_vectors = 0;      // of `vectors`, those held as int8 codes
  uint64_t exact_bytes = 0;       // held by the exact indexes (values and scales)
};

// Thread-safe.
class SemanticIndex {
 public:
  // `spaces` gives each space's dimension; vectors of other spaces are not indexed.
  SemanticIndex(VectorStore& store, IndexOptions options, std::vector<EmbeddingSpace> spaces);
  ~SemanticIndex();
  SemanticIndex(const SemanticIndex&) = delete;
  SemanticIndex& operator=(const SemanticIndex&) = delete;

  // Reads every stored vector, loads the graph snapshots that are valid and starts the
  // indexer thread.
  Status Start();
  // Stops the indexer and writes the snapshots of graphs that changed. Idempotent.
  void Stop();

  // New rows were committed; the next search (and the indexer) takes them in.
  void Notify();
  // The episode's rows were deleted from the store.
  void EpisodeDeleted(const std::string& episode_id);

  // The `k` vectors of `space` most similar to `query`, best first. INVALID_ARGUMENT for an
  // unknown space or a query of the wrong size.
  Result<std::vector<SearchHit>> Search(VectorKind kind, const std::string& space,
                                        std::span<const float> query, size_t k,
                                        const SearchFilter& filter = {});

  IndexStats Stats() const;
  // Stats().pending as of the last change, without taking the index's lock (which a graph's
  // installation holds for a while): for ServerStatus, answered on a DDS thread.
  uint64_t Pending() const { return pending_.load(std::memory_order_relaxed); }
  // Waits until no vector is pending for a graph (tests, benchmarks). False on timeout.
  bool WaitIndexed(int timeout_ms);

 private:
  struct Partition;
  using Key = std::tuple<VectorKind, std::string, std::string>;  // kind, space, environment

  Status CatchUp();
  Status Apply(VectorKind kind, std::vector<VectorRow> rows);
  void IndexerLoop();
  // Builds the graph of one partition that wants one and has none, off the lock, and
  // installs it; false when none was waiting (or the build was stopped).
  bool BuildWaitingGraph();
  // Moves up to `budget` tail vectors into graphs; returns how many moved.
  size_t IndexSome(size_t budget);
  void WriteSnapshots();
  Status WriteSnapshot(const Key& key, Partition& p) const;
  void LoadSnapshot(const Key& key, Partition& p) const;
  std::string SnapshotPath(const Key& key) const;
  bool WantsGraph(const Partition& p) const;
  uint64_t PendingLocked() const HIMM_REQUIRES_SHARED(mu_);
  // Publishes PendingLocked() into pending_ when it goes out of scope: declared after the
  // exclusive lock of every change, so that it runs while the lock is still held.
  struct PublishPending {
    explicit PublishPending(SemanticIndex& index) : index(index) {}
    // Runs before the lock declared ahead of it lets go, which the analysis cannot see.
    ~PublishPending() HIMM_NO_THREAD_SAFETY_ANALYSIS {
      index.pending_.store(index.PendingLocked(), std::memory_order_relaxed);
    }
    SemanticIndex& index;
  };
  Precision PrecisionOf(std::string_view space) const;
  // `candidates` (of an int8 search) scored again on their float32 vectors from the store.
  Result<std::vector<SearchHit>> Rescored(VectorKind kind, std::span<const float> query,
                                          const std::vector<SearchHit>& candidates, size_t k) const;

  VectorStore& store_;
  const IndexOptions options_;
  std::map<std::string, uint32_t, std::less<>> dimensions_;

  mutable SharedMutex mu_;  // guards partitions_ and their contents
  std::map<Key, std::unique_ptr<Partition>> partitions_ HIMM_GUARDED_BY(mu_);

  Mutex catch_up_mu_;                                            // one catch-up at a time
  int64_t watermark_[2] HIMM_GUARDED_BY(catch_up_mu_) = {0, 0};  // per kind: every row up
                                                                 // to this id is applied
  std::atomic<uint64_t> committed_{0}, applied_{0};
  std::atomic<uint64_t> pending_{0};  // PendingLocked() after the last change
  uint64_t snapshots_loaded_ = 0;     // written once in Start

  Mutex indexer_mu_;
  CondVar indexer_cv_;
  bool stopping_ HIMM_GUARDED_BY(indexer_mu_) = false;
  bool started_ HIMM_GUARDED_BY(indexer_mu_) = false;
  std::thread indexer_;
};

}  // namespace himm::server
