#include "himm/server/hnsw_graph.h"

#include <hnswlib/hnswlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <random>
#include <thread>
#include <utility>
#include <vector>

namespace himm::server {
namespace {

using Clock = std::chrono::steady_clock;

// Rows a thread takes at a time: few enough that stop is heard within a fraction of a second.
constexpr size_t kBatch = 64;

// The graph levels of n nodes as hnswlib draws them (getRandomLevel: floor(-ln U * mult)),
// from a fixed seed so that a build's layers do not depend on which thread inserts first.
std::vector<int> DrawLevels(size_t n, double mult) {
  std::mt19937_64 rng(100);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<int> levels(n);
  for (int& level : levels) {
    // U = 0 would be an infinite level; 1 - U is in (0, 1].
    level = static_cast<int>(-std::log(1.0 - uniform(rng)) * mult);
  }
  return levels;
}

}  // namespace

struct HnswGraph::Impl {
  explicit Impl(uint32_t dim) : space(dim) {}
  hnswlib::InnerProductSpace space;  // must outlive the graph
  std::unique_ptr<hnswlib::HierarchicalNSW<float>> graph;
};

HnswGraph::HnswGraph(uint32_t dimension)
    : dim_(dimension), impl_(std::make_unique<Impl>(dimension)) {}

HnswGraph::HnswGraph(uint32_t dimension, const HnswOptions& options) : HnswGraph(dimension) {
  impl_->graph = std::make_unique<hnswlib::HierarchicalNSW<float>>(
      &impl_->space, std::max<size_t>(options.capacity, 1), options.m, options.ef_construction);
}

HnswGraph::~HnswGraph() = default;

unsigned HnswBuildThreads(unsigned requested) {
  if (requested > 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

Result<std::unique_ptr<HnswGraph>> HnswGraph::Load(const std::string& path, uint32_t dimension,
                                                   size_t capacity) {
  std::unique_ptr<HnswGraph> g(new HnswGraph(dimension));
  try {
    // Not the loading constructor: hnswlib 0.6.2's loadIndex counts deleted elements into
    // num_deleted_ without zeroing it first, and that constructor leaves it uninitialised
    // (seen under ASan as a live count of 9e18).
    g->impl_->graph = std::make_unique<hnswlib::HierarchicalNSW<float>>(&g->impl_->space);
    g->impl_->graph->num_deleted_ = 0;
    g->impl_->graph->loadIndex(path, &g->impl_->space, capacity);
  } catch (const std::exception& e) {
    return Status::Unavailable(std::string("hnswlib: ") + e.what());
  }
  return g;
}

Status HnswGraph::Save(const std::string& path) const {
  try {
    impl_->graph->saveIndex(path);
  } catch (const std::exception& e) {
    return Status::Unavailable(std::string("saving the graph failed: ") + e.what());
  }
  return Status::Ok();
}

size_t HnswGraph::elements() const { return impl_->graph->cur_element_count; }
size_t HnswGraph::deleted() const { return impl_->graph->num_deleted_; }

bool HnswGraph::Holds(int64_t id) const {
  const auto& g = *impl_->graph;
  auto it = g.label_lookup_.find(static_cast<hnswlib::labeltype>(id));
  return it != g.label_lookup_.end() && !g.isMarkedDeleted(it->second);
}

std::vector<int64_t> HnswGraph::Labels() const {
  const auto& g = *impl_->graph;
  std::vector<int64_t> out;
  out.reserve(g.label_lookup_.size());
  for (const auto& [label, internal] : g.label_lookup_) {
    if (!g.isMarkedDeleted(internal)) out.push_back(static_cast<int64_t>(label));
  }
  return out;
}

std::vector<float> HnswGraph::Values(int64_t id) const {
  if (!Holds(id)) return {};
  return impl_->graph->getDataByLabel<float>(static_cast<hnswlib::labeltype>(id));
}

void HnswGraph::Add(int64_t id, std::span<const float> vector) {
  auto& g = *impl_->graph;
  if (g.cur_element_count >= g.max_elements_)
    g.resizeIndex(std::max<size_t>(g.max_elements_ * 2, 1024));
  g.addPoint(vector.data(), static_cast<hnswlib::labeltype>(id));
}

bool HnswGraph::Forget(int64_t id) {
  if (!Holds(id)) return false;
  impl_->graph->markDelete(static_cast<hnswlib::labeltype>(id));
  return true;
}

void HnswGraph::SetEf(size_t ef) { impl_->graph->setEf(ef); }

std::vector<SearchHit> HnswGraph::Search(std::span<const float> query, size_t k) const {
  auto found = impl_->graph->searchKnn(query.data(), k);
  std::vector<SearchHit> hits(found.size());
  // The queue pops the farthest first; hnswlib's inner-product distance is 1 - cosine.
  for (size_t i = hits.size(); i-- > 0; found.pop()) {
    hits[i] = {static_cast<int64_t>(found.top().second), 1.0f - found.top().first};
  }
  return hits;
}

std::unique_ptr<HnswGraph> HnswGraph::Build(uint32_t dimension, std::span<const int64_t> ids,
                                            std::span<const float> vectors,
                                            const HnswOptions& options,
                                            const std::function<bool()>& stop,
                                            const std::function<void(size_t, size_t)>& progress) {
  const size_t n = ids.size();
  HnswOptions sized = options;
  sized.capacity = std::max(options.capacity, n);
  auto graph = std::make_unique<HnswGraph>(dimension, sized);
  if (n == 0) return graph;
  auto& g = *graph->impl_->graph;
  // hnswlib reads its entry point without its lock while a concurrent insert that drew a new
  // top level may be replacing it (addPoint, hnswalg.h:1040). So the levels are drawn here,
  // from hnswlib's distribution, and the node of the highest level goes in first and alone:
  // no later insert can raise the top level, and the entry point stays put while threads
  // insert. hnswlib takes a level passed to addPoint only when it is above 0, so for the
  // build its own draw is scaled to 0 (mult_), and restored for the inserts that follow.
  const std::vector<int> levels = DrawLevels(n, g.mult_);
  const size_t top =
      static_cast<size_t>(std::max_element(levels.begin(), levels.end()) - levels.begin());
  const double mult = std::exchange(g.mult_, 0.0);
  auto insert = [&](size_t k) {
    const size_t i = k == 0 ? top : (k == top ? 0 : k);  // the top node swaps places with 0
    g.addPoint(vectors.data() + i * dimension, static_cast<hnswlib::labeltype>(ids[i]),
               levels[i] > 0 ? levels[i] : -1);
  };
  struct RestoreMult {
    hnswlib::HierarchicalNSW<float>& g;
    double mult;
    ~RestoreMult() { g.mult_ = mult; }
  } restore{g, mult};
  insert(0);
  std::atomic<size_t> next{1}, done{1};
  std::atomic<bool> ending{false};
  std::exception_ptr failure;
  unsigned running = HnswBuildThreads(options.threads);
  std::mutex mu;  // guards failure and running
  std::condition_variable finished;
  auto work = [&] {
    try {
      while (!ending.load(std::memory_order_relaxed)) {
        const size_t begin = next.fetch_add(kBatch);
        if (begin >= n) break;
        const size_t end = std::min(n, begin + kBatch);
        for (size_t i = begin; i < end; ++i) insert(i);
        done.fetch_add(end - begin);
      }
    } catch (...) {
      std::lock_guard lock(mu);
      if (!failure) failure = std::current_exception();
      ending = true;
    }
    std::lock_guard lock(mu);
    if (--running == 0) finished.notify_all();
  };
  std::vector<std::thread> workers;
  for (unsigned t = running; t > 0; --t) workers.emplace_back(work);
  // This thread watches: stop requests and progress, without inserting itself.
  auto last_report = Clock::now();
  bool stopped = false;
  {
    std::unique_lock lock(mu);
    while (!finished.wait_for(lock, std::chrono::milliseconds(50), [&] { return running == 0; })) {
      lock.unlock();
      if (!stopped && stop && stop()) {
        stopped = true;
        ending = true;
      }
      if (progress && Clock::now() - last_report >= std::chrono::seconds(1)) {
        progress(std::min(done.load(), n), n);
        last_report = Clock::now();
      }
      lock.lock();
    }
  }
  for (auto& w : workers) w.join();
  if (failure) std::rethrow_exception(failure);
  if (stopped) return nullptr;
  return graph;
}

}  // namespace himm::server
