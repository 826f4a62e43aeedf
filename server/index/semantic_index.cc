#include "himm/server/semantic_index.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "himm/common/digest.h"
#include "himm/common/durable_file.h"
#include "himm/server/hnsw_graph.h"

namespace himm::server {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr uint32_t kRowsPerRead = 4096;
constexpr size_t kInsertsPerLock = 16;  // graph inserts per exclusive lock (~10 ms)
constexpr int kSnapshotFormat = 1;

std::string_view KindName(VectorKind k) { return k == VectorKind::kGlobal ? "global" : "region"; }

std::string Hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

void MergeTop(std::vector<SearchHit>& into, std::vector<SearchHit> more, size_t k) {
  into.insert(into.end(), more.begin(), more.end());
  std::sort(into.begin(), into.end(), [](const SearchHit& a, const SearchHit& b) {
    return a.score != b.score ? a.score > b.score : a.id < b.id;
  });
  if (into.size() > k) into.resize(k);
}

}  // namespace

struct SemanticIndex::Partition {
  Partition(uint32_t dim, Precision precision) : exact(dim, precision), tail(dim, precision) {}

  // An empty tail of the partition's dimension and precision.
  ExactIndex EmptyTail() const { return ExactIndex(exact.dimension(), exact.precision()); }

  size_t GraphLive() const { return graph ? graph->live() : 0; }
  bool GraphHolds(int64_t id) const { return graph && graph->Holds(id); }
  void GraphForget(int64_t id) {
    if (graph && graph->Forget(id)) dirty = true;
  }
  // Makes a graph built or loaded earlier agree with the exact index: nodes of rows deleted
  // since are forgotten, rows added or changed since are queued. True when anything was.
  bool Reconcile() {
    std::vector<int64_t> gone;
    for (int64_t id : graph->Labels()) {
      if (!exact.Contains(id)) gone.push_back(id);
    }
    for (int64_t id : gone) GraphForget(id);
    tail = EmptyTail();
    QueueMissing();
    return !gone.empty() || tail.size() > 0;
  }
  // Queues every exact vector the graph does not hold (with the same vector) for insertion.
  void QueueMissing() {
    for (int64_t id : exact.ids()) {
      if (GraphHolds(id)) {
        const auto stored = graph->Values(id);
        const auto want = exact.Vector(id);
        if (std::equal(stored.begin(), stored.end(), want.begin(), want.end())) continue;
      }
      (void)tail.Add(id, exact.Vector(id), *exact.Tags(id));
    }
  }

  ExactIndex exact;  // every vector of the partition
  ExactIndex tail;   // vectors waiting for the graph (used only while a graph exists)
  std::unique_ptr<HnswGraph> graph;
  bool dirty = false;  // the graph changed since its snapshot
};

SemanticIndex::SemanticIndex(VectorStore& store, IndexOptions options,
                             std::vector<EmbeddingSpace> spaces)
    : store_(store), options_(std::move(options)) {
  for (const auto& s : spaces) dimensions_[s.name] = s.dimension;
}

SemanticIndex::~SemanticIndex() { Stop(); }

Status SemanticIndex::Start() {
  if (options_.kind != "exact" && options_.kind != "hnsw" && options_.kind != "auto") {
    return Status::InvalidArgument("index.kind must be exact, hnsw or auto, not '" + options_.kind +
                                   "'");
  }
  const auto t0 = Clock::now();
  HIMM_RETURN_IF_ERROR(CatchUp().WithContext("loading vectors into the index"));
  uint64_t loaded = 0;
  {
    WriterLock lock(mu_);
    const PublishPending publish(*this);
    for (auto& [key, p] : partitions_) {
      if (options_.kind == "exact") continue;
      LoadSnapshot(key, *p);
      if (p->graph) ++loaded;
    }
  }
  snapshots_loaded_ = loaded;
  const IndexStats stats = Stats();
  spdlog::info(
      "event=index_ready vectors={} int8_vectors={} exact_bytes={} partitions={} graphs_loaded={} "
      "pending={} took_s={:.2f}",
      stats.vectors, stats.int8_vectors, stats.exact_bytes, stats.partitions, loaded, stats.pending,
      std::chrono::duration<double>(Clock::now() - t0).count());
  MutexLock lock(indexer_mu_);
  started_ = true;
  stopping_ = false;
  indexer_ = std::thread([this] { IndexerLoop(); });
  return Status::Ok();
}

void SemanticIndex::Stop() {
  {
    MutexLock lock(indexer_mu_);
    if (!started_) return;
    started_ = false;
    stopping_ = true;
  }
  indexer_cv_.NotifyAll();
  if (indexer_.joinable()) indexer_.join();
  WriteSnapshots();
}

void SemanticIndex::Notify() {
  committed_.fetch_add(1);
  indexer_cv_.NotifyOne();
}

Status SemanticIndex::CatchUp() {
  MutexLock lock(catch_up_mu_);
  const uint64_t generation = committed_.load();
  for (VectorKind kind : {VectorKind::kGlobal, VectorKind::kRegion}) {
    int64_t& mark = watermark_[static_cast<int>(kind)];
    while (true) {
      HIMM_ASSIGN_OR_RETURN(auto rows, store_.VectorsAfter(kind, mark, kRowsPerRead));
      if (rows.empty()) break;
      mark = rows.back().id;
      HIMM_RETURN_IF_ERROR(Apply(kind, std::move(rows)));
    }
  }
  uint64_t seen = applied_.load();
  while (seen < generation && !applied_.compare_exchange_weak(seen, generation)) {
  }
  return Status::Ok();
}

Status SemanticIndex::Apply(VectorKind kind, std::vector<VectorRow> rows) {
  WriterLock lock(mu_);
  const PublishPending publish(*this);
  for (VectorRow& row : rows) {
    auto dim = dimensions_.find(row.space);
    if (dim == dimensions_.end() || row.values.size() != dim->second) continue;
    auto& slot = partitions_[Key{kind, row.space, row.environment_id}];
    if (!slot) slot = std::make_unique<Partition>(dim->second, PrecisionOf(row.space));
    Partition& p = *slot;
    // A row seen again (the watermark stepped back after a deletion) is already here.
    if (p.exact.Contains(row.id)) continue;
    const VectorTags tags{row.environment_id, row.episode_id, row.stamp_ns};
    // Zero vectors (an empty label's text embedding) cannot be compared; they are not indexed.
    if (!p.exact.Add(row.id, row.values, tags).ok()) continue;
    if (p.graph) {
      p.GraphForget(row.id);  // a rowid SQLite handed out again
      (void)p.tail.Add(row.id, p.exact.Vector(row.id), tags);
    }
  }
  return Status::Ok();
}

void SemanticIndex::EpisodeDeleted(const std::string& episode_id) {
  MutexLock catch_up(catch_up_mu_);
  WriterLock lock(mu_);
  const PublishPending publish(*this);
  int64_t max_id[2] = {0, 0};
  for (auto& [key, p] : partitions_) {
    for (int64_t id : p->exact.RemoveEpisode(episode_id)) {
      p->tail.Remove(id);
      p->GraphForget(id);
    }
    // Graphs with many deleted nodes search slower and hold dead memory: rebuild them.
    if (p->graph && p->graph->deleted() > 1000 && p->graph->deleted() * 4 > p->graph->elements()) {
      p->graph.reset();
      p->tail = p->EmptyTail();
      p->dirty = true;
    }
    int64_t& m = max_id[static_cast<int>(std::get<0>(key))];
    for (int64_t id : p->exact.ids()) m = std::max(m, id);
  }
  // SQLite may give the deleted rowids to new rows: read again from the largest id still held.
  for (int k = 0; k < 2; ++k) watermark_[k] = std::min(watermark_[k], max_id[k]);
  committed_.fetch_add(1);
}

Result<std::vector<SearchHit>> SemanticIndex::Search(VectorKind kind, const std::string& space,
                                                     std::span<const float> query, size_t k,
                                                     const SearchFilter& filter) {
  auto dim = dimensions_.find(space);
  if (dim == dimensions_.end()) {
    return Status::InvalidArgument("unknown embedding space '" + space + "'");
  }
  if (query.size() != dim->second) {
    return Status::InvalidArgument("query has " + std::to_string(query.size()) +
                                   " values; space '" + space + "' has dimension " +
                                   std::to_string(dim->second));
  }
  if (applied_.load() != committed_.load()) HIMM_RETURN_IF_ERROR(CatchUp());

  const std::vector<float> q = Normalized(query);
  // int8 codes rank within about 1 % of the cosine: take more candidates, re-rank them below.
  const bool int8 = PrecisionOf(space) == Precision::kInt8;
  const size_t want = int8 ? k * options_.int8_candidates : k;
  std::vector<SearchHit> best;
  {
    ReaderLock lock(mu_);
    auto search_partition = [&](const Partition& p) {
      // A selective filter (named episodes) or a small graph: the exact scan is right and fast.
      const size_t fetch = std::max(want * 4, options_.hnsw_ef_search);
      if (!p.graph || !filter.episode_ids.empty() || p.GraphLive() <= fetch) {
        MergeTop(best, p.exact.Search(q, want, filter), want);
        return;
      }
      std::vector<SearchHit> hits = p.graph->Search(q, fetch);
      const size_t before = hits.size();
      hits = p.exact.Filter(std::move(hits), filter);
      if (hits.size() < want && hits.size() < before) {
        // The filters left too few graph hits: an exact scan cannot miss any.
        MergeTop(best, p.exact.Search(q, want, filter), want);
        return;
      }
      MergeTop(best, std::move(hits), want);
      MergeTop(best, p.tail.Search(q, want, filter), want);
    };
    if (filter.environment_id) {
      auto it = partitions_.find(Key{kind, space, *filter.environment_id});
      if (it != partitions_.end()) search_partition(*it->second);
    } else {
      for (auto it = partitions_.lower_bound(Key{kind, space, ""});
           it != partitions_.end() && std::get<0>(it->first) == kind &&
           std::get<1>(it->first) == space;
           ++it) {
        search_partition(*it->second);
      }
    }
  }
  if (!int8 || best.empty()) return best;
  return Rescored(kind, q, best, k);
}

Result<std::vector<SearchHit>> SemanticIndex::Rescored(VectorKind kind,
                                                       std::span<const float> query,
                                                       const std::vector<SearchHit>& candidates,
                                                       size_t k) const {
  std::vector<int64_t> ids;
  ids.reserve(candidates.size());
  for (const SearchHit& h : candidates) ids.push_back(h.id);
  HIMM_ASSIGN_OR_RETURN(auto values, store_.VectorValues(kind, ids));
  std::unordered_map<int64_t, size_t> row;
  for (size_t i = 0; i < ids.size(); ++i) row[ids[i]] = i;
  // A candidate deleted since the scan has no values and drops out.
  return Rescore(query, candidates, k,
                 [&](int64_t id) { return std::span<const float>(values[row.at(id)]); });
}

Precision SemanticIndex::PrecisionOf(std::string_view space) const {
  const auto& spaces = options_.int8_spaces;
  return std::find(spaces.begin(), spaces.end(), space) != spaces.end() ? Precision::kInt8
                                                                        : Precision::kFloat32;
}

uint64_t SemanticIndex::PendingLocked() const {
  uint64_t pending = 0;
  for (const auto& [key, p] : partitions_) {
    if (p->graph) {
      pending += p->tail.size();
    } else if (WantsGraph(*p)) {
      pending += p->exact.size();
    }
  }
  return pending;
}

IndexStats SemanticIndex::Stats() const {
  ReaderLock lock(mu_);
  IndexStats s;
  s.pending = PendingLocked();
  s.partitions = partitions_.size();
  s.snapshots_loaded = snapshots_loaded_;
  for (const auto& [key, p] : partitions_) {
    s.vectors += p->exact.size();
    if (p->exact.precision() == Precision::kInt8) s.int8_vectors += p->exact.size();
    s.exact_bytes += (p->exact.size() + p->tail.size()) *
                     BytesPerVector(p->exact.precision(), p->exact.dimension());
    if (p->graph) {
      ++s.graphs;
      s.graph_vectors += p->GraphLive();
    }
  }
  return s;
}

bool SemanticIndex::WaitIndexed(int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (Clock::now() < deadline) {
    if (applied_.load() == committed_.load() && Stats().pending == 0) return true;
    indexer_cv_.NotifyOne();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

bool SemanticIndex::WantsGraph(const Partition& p) const {
  if (options_.kind == "hnsw") return p.exact.size() > 0;
  if (options_.kind == "auto") return p.exact.size() >= options_.hnsw_min_vectors;
  return false;
}

void SemanticIndex::IndexerLoop() {
  auto next_snapshot = Clock::now() + std::chrono::seconds(options_.snapshot_interval_s);
  while (true) {
    {
      MutexLock lock(indexer_mu_);
      if (stopping_) return;
    }
    if (applied_.load() != committed_.load()) {
      if (Status st = CatchUp(); !st.ok())
        spdlog::warn("event=index_catch_up_failed reason=\"{}\"", st.ToString());
    }
    if (BuildWaitingGraph()) continue;
    const size_t moved = IndexSome(kInsertsPerLock);
    if (Clock::now() >= next_snapshot) {
      WriteSnapshots();
      next_snapshot = Clock::now() + std::chrono::seconds(options_.snapshot_interval_s);
    }
    if (moved > 0) continue;  // more may be waiting; the lock was released in between
    MutexLock lock(indexer_mu_);
    indexer_cv_.WaitFor(lock, std::chrono::seconds(1), [&]() HIMM_REQUIRES(indexer_mu_) {
      return stopping_ || applied_.load() != committed_.load();
    });
  }
}

bool SemanticIndex::BuildWaitingGraph() {
  Partition* target = nullptr;
  Key key;
  std::vector<int64_t> ids;
  std::vector<float> vectors;
  {
    ReaderLock lock(mu_);
    for (auto& [k, slot] : partitions_) {
      if (slot->graph || !WantsGraph(*slot)) continue;
      target = slot.get();
      key = k;
      break;
    }
    if (target == nullptr) return false;
    // A copy, so that ingest and searches go on while the graph is built.
    ids = target->exact.ids();
    vectors.reserve(ids.size() * target->exact.dimension());
    for (int64_t id : ids) {
      const std::vector<float> v = target->exact.Vector(id);
      vectors.insert(vectors.end(), v.begin(), v.end());
    }
  }
  const unsigned threads = HnswBuildThreads(options_.build_threads);
  spdlog::info("event=index_graph_building kind={} space={} environment={} vectors={} threads={}",
               KindName(std::get<0>(key)), std::get<1>(key), std::get<2>(key), ids.size(), threads);
  const auto t0 = Clock::now();
  const HnswOptions build{.m = options_.hnsw_m,
                          .ef_construction = options_.hnsw_ef_construction,
                          .threads = threads,
                          .capacity = std::max<size_t>(1024, ids.size() + ids.size() / 4)};
  std::unique_ptr<HnswGraph> graph;
  try {
    graph = HnswGraph::Build(
        target->exact.dimension(), ids, vectors, build,
        [this] {
          MutexLock lock(indexer_mu_);
          return stopping_;
        },
        [&](size_t done, size_t total) {
          if (Clock::now() - t0 < std::chrono::seconds(10)) return;  // only long builds
          spdlog::info("event=index_graph_progress space={} environment={} inserted={} of={}",
                       std::get<1>(key), std::get<2>(key), done, total);
        });
  } catch (const std::exception& e) {
    spdlog::error("event=index_graph_failed space={} environment={} reason=\"{}\"",
                  std::get<1>(key), std::get<2>(key), e.what());
    return false;
  }
  if (!graph) return false;  // stopping
  const double took_s = std::chrono::duration<double>(Clock::now() - t0).count();
  WriterLock lock(mu_);
  const PublishPending publish(*this);
  Partition& p = *target;
  p.graph = std::move(graph);
  p.graph->SetEf(options_.hnsw_ef_search);
  p.Reconcile();  // what was written or deleted during the build
  p.dirty = true;
  spdlog::info(
      "event=index_graph_ready kind={} space={} environment={} vectors={} queued_since={} "
      "took_s={:.1f} inserts_per_s={:.0f}",
      KindName(std::get<0>(key)), std::get<1>(key), std::get<2>(key), p.GraphLive(), p.tail.size(),
      took_s, static_cast<double>(ids.size()) / std::max(took_s, 1e-9));
  return true;
}

size_t SemanticIndex::IndexSome(size_t budget) {
  WriterLock lock(mu_);
  const PublishPending publish(*this);
  size_t moved = 0;
  for (auto& [key, slot] : partitions_) {
    Partition& p = *slot;
    if (!p.graph) continue;
    while (moved < budget && p.tail.size() > 0) {
      const int64_t id = p.tail.ids().back();
      p.graph->Add(id, p.tail.Vector(id));
      p.tail.Remove(id);
      p.dirty = true;
      ++moved;
    }
    if (moved >= budget) break;
  }
  return moved;
}

std::string SemanticIndex::SnapshotPath(const Key& key) const {
  // Names from the key's digest: spaces and environments may hold any character.
  uint64_t h = kFnvOffsetBasis;
  for (std::string_view part : {KindName(std::get<0>(key)), std::string_view(std::get<1>(key)),
                                std::string_view(std::get<2>(key))}) {
    const uint64_t n = part.size();
    h = Fnv1a64(&n, sizeof n, h);
    h = Fnv1a64(part.data(), part.size(), h);
  }
  return (fs::path(options_.snapshot_dir) /
          (std::string(KindName(std::get<0>(key))) + "-" + Hex(h)))
      .string();
}

void SemanticIndex::WriteSnapshots() {
  if (options_.snapshot_dir.empty()) return;
  ReaderLock lock(mu_);
  for (auto& [key, p] : partitions_) {
    if (!p->graph || !p->dirty) continue;
    if (Status st = WriteSnapshot(key, *p); !st.ok()) {
      spdlog::warn("event=index_snapshot_failed space={} environment={} reason=\"{}\"",
                   std::get<1>(key), std::get<2>(key), st.ToString());
      continue;
    }
    p->dirty = false;
  }
}

// A snapshot is two files: the hnswlib graph (<base>.hnsw) and its manifest (<base>.json) with
// the graph's checksum. Both are written to temporary names, synced and renamed; a crash
// between the renames leaves a manifest whose checksum does not match, so the graph is rebuilt
// rather than trusted.
Status SemanticIndex::WriteSnapshot(const Key& key, Partition& p) const {
  const std::string base = SnapshotPath(key);
  std::error_code ec;
  fs::create_directories(fs::path(base).parent_path(), ec);
  if (ec) return Status::Unavailable("cannot create " + fs::path(base).parent_path().string());
  const std::string graph_tmp = base + ".hnsw.tmp", manifest_tmp = base + ".json.tmp";
  HIMM_RETURN_IF_ERROR(p.graph->Save(graph_tmp));
  HIMM_RETURN_IF_ERROR(FsyncPath(graph_tmp, false));
  HIMM_ASSIGN_OR_RETURN(uint64_t checksum, FileFnv1a64(graph_tmp));
  const nlohmann::json manifest = {
      {"format", kSnapshotFormat},
      {"kind", KindName(std::get<0>(key))},
      {"space", std::get<1>(key)},
      {"environment", std::get<2>(key)},
      {"dimension", p.exact.dimension()},
      {"elements", p.graph->elements()},
      {"m", options_.hnsw_m},
      {"fnv1a64", Hex(checksum)},
  };
  {
    std::ofstream out(manifest_tmp, std::ios::trunc);
    out << manifest.dump(2) << "\n";
    if (!out) return Status::Unavailable("cannot write " + manifest_tmp);
  }
  HIMM_RETURN_IF_ERROR(FsyncPath(manifest_tmp, false));
  fs::rename(graph_tmp, base + ".hnsw", ec);
  if (!ec) fs::rename(manifest_tmp, base + ".json", ec);
  if (ec) return Status::Unavailable("cannot rename snapshot files: " + ec.message());
  return FsyncPath(fs::path(base).parent_path().string(), true);
}

void SemanticIndex::LoadSnapshot(const Key& key, Partition& p) const {
  if (options_.snapshot_dir.empty()) return;
  const std::string base = SnapshotPath(key);
  if (!fs::exists(base + ".json") || !fs::exists(base + ".hnsw")) return;
  auto reject = [&](const std::string& why) {
    spdlog::warn(
        "event=index_snapshot_ignored space={} environment={} file={} reason=\"{}\" (the graph is "
        "rebuilt)",
        std::get<1>(key), std::get<2>(key), base + ".hnsw", why);
  };
  nlohmann::json manifest;
  try {
    std::ifstream in(base + ".json");
    manifest = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    return reject(std::string("manifest unreadable: ") + e.what());
  }
  if (manifest.value("format", 0) != kSnapshotFormat ||
      manifest.value("kind", "") != KindName(std::get<0>(key)) ||
      manifest.value("space", "") != std::get<1>(key) ||
      manifest.value("environment", "") != std::get<2>(key) ||
      manifest.value("dimension", 0u) != p.exact.dimension()) {
    return reject("manifest is for another partition or format");
  }
  auto checksum = FileFnv1a64(base + ".hnsw");
  if (!checksum.ok() || Hex(*checksum) != manifest.value("fnv1a64", "")) {
    return reject("checksum mismatch");
  }
  auto graph = HnswGraph::Load(base + ".hnsw", p.exact.dimension(), p.exact.size() + 1024);
  if (!graph.ok()) return reject(graph.status().message());
  p.graph = std::move(graph).value();
  p.graph->SetEf(options_.hnsw_ef_search);
  p.dirty = p.Reconcile();
}

}  // namespace himm::server
