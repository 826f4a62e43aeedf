#include "himm/server/semantic_index.h"

#include <hnswlib/hnswlib.h>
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

Result<uint64_t> FileChecksum(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound("cannot read " + path);
  std::vector<char> buf(1 << 20);
  uint64_t h = kFnvOffsetBasis;
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h = Fnv1a64(buf.data(), static_cast<size_t>(in.gcount()), h);
  }
  return h;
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
  Partition(uint32_t dim, Precision precision)
      : exact(dim, precision), tail(dim, precision), metric(dim) {}

  // An empty tail of the partition's dimension and precision.
  ExactIndex EmptyTail() const { return ExactIndex(exact.dimension(), exact.precision()); }

  size_t GraphLive() const { return graph ? graph->cur_element_count - graph->num_deleted_ : 0; }
  bool GraphHolds(int64_t id) const {
    if (!graph) return false;
    auto it = graph->label_lookup_.find(static_cast<hnswlib::labeltype>(id));
    return it != graph->label_lookup_.end() && !graph->isMarkedDeleted(it->second);
  }
  void GraphForget(int64_t id) {
    if (GraphHolds(id)) {
      graph->markDelete(static_cast<hnswlib::labeltype>(id));
      dirty = true;
    }
  }
  // Queues every exact vector the graph does not hold (with the same vector) for insertion.
  void QueueMissing() {
    for (int64_t id : exact.ids()) {
      if (GraphHolds(id)) {
        const auto stored = graph->getDataByLabel<float>(static_cast<hnswlib::labeltype>(id));
        const auto want = exact.Vector(id);
        if (std::equal(stored.begin(), stored.end(), want.begin(), want.end())) continue;
      }
      (void)tail.Add(id, exact.Vector(id), *exact.Tags(id));
    }
  }

  ExactIndex exact;  // every vector of the partition
  ExactIndex tail;   // vectors waiting for the graph (used only while a graph exists)
  hnswlib::InnerProductSpace metric;  // must outlive the graph
  std::unique_ptr<hnswlib::HierarchicalNSW<float>> graph;
  bool dirty = false;  // the graph changed since its snapshot
  Clock::time_point build_started{};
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
    std::unique_lock lock(mu_);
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
  std::lock_guard lock(indexer_mu_);
  started_ = true;
  stopping_ = false;
  indexer_ = std::thread([this] { IndexerLoop(); });
  return Status::Ok();
}

void SemanticIndex::Stop() {
  {
    std::lock_guard lock(indexer_mu_);
    if (!started_) return;
    started_ = false;
    stopping_ = true;
  }
  indexer_cv_.notify_all();
  if (indexer_.joinable()) indexer_.join();
  WriteSnapshots();
}

void SemanticIndex::Notify() {
  committed_.fetch_add(1);
  indexer_cv_.notify_one();
}

Status SemanticIndex::CatchUp() {
  std::lock_guard lock(catch_up_mu_);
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
  std::unique_lock lock(mu_);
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
  std::lock_guard catch_up(catch_up_mu_);
  std::unique_lock lock(mu_);
  int64_t max_id[2] = {0, 0};
  for (auto& [key, p] : partitions_) {
    for (int64_t id : p->exact.RemoveEpisode(episode_id)) {
      p->tail.Remove(id);
      p->GraphForget(id);
    }
    // Graphs with many deleted nodes search slower and hold dead memory: rebuild them.
    if (p->graph && p->graph->num_deleted_ > 1000 &&
        p->graph->num_deleted_ * 4 > p->graph->cur_element_count) {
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
    std::shared_lock lock(mu_);
    auto search_partition = [&](const Partition& p) {
      // A selective filter (named episodes) or a small graph: the exact scan is right and fast.
      const size_t fetch = std::max(want * 4, options_.hnsw_ef_search);
      if (!p.graph || !filter.episode_ids.empty() || p.GraphLive() <= fetch) {
        MergeTop(best, p.exact.Search(q, want, filter), want);
        return;
      }
      auto found = p.graph->searchKnn(q.data(), fetch);
      std::vector<SearchHit> hits;
      hits.reserve(found.size());
      for (; !found.empty(); found.pop()) {
        hits.push_back({static_cast<int64_t>(found.top().second), 1.0f - found.top().first});
      }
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

IndexStats SemanticIndex::Stats() const {
  std::shared_lock lock(mu_);
  IndexStats s;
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
      s.pending += p->tail.size();
    } else if (WantsGraph(*p)) {
      s.pending += p->exact.size();
    }
  }
  return s;
}

bool SemanticIndex::WaitIndexed(int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (Clock::now() < deadline) {
    if (applied_.load() == committed_.load() && Stats().pending == 0) return true;
    indexer_cv_.notify_one();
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
      std::unique_lock lock(indexer_mu_);
      if (stopping_) return;
    }
    if (applied_.load() != committed_.load()) {
      if (Status st = CatchUp(); !st.ok())
        spdlog::warn("event=index_catch_up_failed reason=\"{}\"", st.ToString());
    }
    const size_t moved = IndexSome(kInsertsPerLock);
    if (Clock::now() >= next_snapshot) {
      WriteSnapshots();
      next_snapshot = Clock::now() + std::chrono::seconds(options_.snapshot_interval_s);
    }
    if (moved > 0) continue;  // more may be waiting; the lock was released in between
    std::unique_lock lock(indexer_mu_);
    indexer_cv_.wait_for(lock, std::chrono::seconds(1),
                         [&] { return stopping_ || applied_.load() != committed_.load(); });
  }
}

size_t SemanticIndex::IndexSome(size_t budget) {
  std::unique_lock lock(mu_);
  size_t moved = 0;
  for (auto& [key, slot] : partitions_) {
    Partition& p = *slot;
    if (!p.graph && WantsGraph(p)) {
      const size_t capacity = std::max<size_t>(1024, p.exact.size() + p.exact.size() / 4);
      p.graph = std::make_unique<hnswlib::HierarchicalNSW<float>>(
          &p.metric, capacity, options_.hnsw_m, options_.hnsw_ef_construction);
      p.graph->setEf(options_.hnsw_ef_search);
      p.tail = p.EmptyTail();
      p.QueueMissing();
      p.build_started = Clock::now();
      spdlog::info("event=index_graph_building kind={} space={} environment={} vectors={}",
                   KindName(std::get<0>(key)), std::get<1>(key), std::get<2>(key), p.exact.size());
    }
    if (!p.graph) continue;
    while (moved < budget && p.tail.size() > 0) {
      const int64_t id = p.tail.ids().back();
      if (p.graph->cur_element_count >= p.graph->max_elements_) {
        p.graph->resizeIndex(p.graph->max_elements_ * 2);
      }
      p.graph->addPoint(p.tail.Vector(id).data(), static_cast<hnswlib::labeltype>(id));
      p.tail.Remove(id);
      p.dirty = true;
      ++moved;
      if (p.tail.size() == 0 && p.build_started != Clock::time_point{}) {
        spdlog::info(
            "event=index_graph_ready kind={} space={} environment={} vectors={} took_s={:.1f}",
            KindName(std::get<0>(key)), std::get<1>(key), std::get<2>(key), p.GraphLive(),
            std::chrono::duration<double>(Clock::now() - p.build_started).count());
        p.build_started = {};
      }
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
  std::shared_lock lock(mu_);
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
  try {
    p.graph->saveIndex(graph_tmp);
  } catch (const std::exception& e) {
    return Status::Unavailable(std::string("saving the graph failed: ") + e.what());
  }
  HIMM_RETURN_IF_ERROR(FsyncPath(graph_tmp, false));
  HIMM_ASSIGN_OR_RETURN(uint64_t checksum, FileChecksum(graph_tmp));
  const nlohmann::json manifest = {
      {"format", kSnapshotFormat},
      {"kind", KindName(std::get<0>(key))},
      {"space", std::get<1>(key)},
      {"environment", std::get<2>(key)},
      {"dimension", p.exact.dimension()},
      {"elements", p.graph->cur_element_count},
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
  auto checksum = FileChecksum(base + ".hnsw");
  if (!checksum.ok() || Hex(*checksum) != manifest.value("fnv1a64", "")) {
    return reject("checksum mismatch");
  }
  try {
    // Not the loading constructor: hnswlib 0.6.2's loadIndex counts deleted elements into
    // num_deleted_ without zeroing it first, and that constructor leaves it uninitialised
    // (seen under ASan as a live count of 9e18).
    p.graph = std::make_unique<hnswlib::HierarchicalNSW<float>>(&p.metric);
    p.graph->num_deleted_ = 0;
    p.graph->loadIndex(base + ".hnsw", &p.metric, p.exact.size() + 1024);
  } catch (const std::exception& e) {
    p.graph.reset();
    return reject(std::string("hnswlib: ") + e.what());
  }
  p.graph->setEf(options_.hnsw_ef_search);
  // Reconcile with the rows: forget what was deleted since, queue what came after.
  std::vector<int64_t> gone;
  for (const auto& [label, internal] : p.graph->label_lookup_) {
    if (!p.exact.Contains(static_cast<int64_t>(label)) && !p.graph->isMarkedDeleted(internal)) {
      gone.push_back(static_cast<int64_t>(label));
    }
  }
  for (int64_t id : gone) p.GraphForget(id);
  p.tail = p.EmptyTail();
  p.QueueMissing();
  p.dirty = !gone.empty() || p.tail.size() > 0;
}

}  // namespace himm::server
