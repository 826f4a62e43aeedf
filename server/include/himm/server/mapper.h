#pragma once

// Keeps every episode's occupancy exploration map up to date with its stored observations.
//
// After each newly stored observation the service calls Notify(); a background thread then
// integrates the observations the map does not hold yet (in rowid order, each exactly once)
// and persists the map with the rowid it has reached. At start, episodes whose map is behind
// (himmd stopped before it caught up) are queued, so no episode is ever replayed whole. Get()
// catches up synchronously first, so a reader always sees every acknowledged observation.

#include <condition_variable>
#include <deque>
#include <list>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "himm/common/occupancy_map.h"
#include "himm/common/status.h"
#include "himm/server/store.h"

namespace himm::server {

struct MapperOptions {
  MapOptions map;
  // Observations integrated between two writes of the map. Default: 16.
  uint32_t batch = 16;
  // Maps kept in memory. Default: 64.
  size_t cache_size = 64;
};

struct MapSnapshot {
  OccupancyMap map;
  uint32_t observations = 0;  // observations integrated
};

// Thread-safe.
class Mapper {
 public:
  Mapper(MapStore& store, MapperOptions options);
  ~Mapper();  // Stops the thread; what was not integrated yet is caught up at the next start.

  // Queues every episode whose stored map is behind, and starts the thread.
  Status Start();
  void Stop();
  // The episode has new observations.
  void Notify(const std::string& episode_id);
  // The map with every observation stored so far. NOT_FOUND for unknown episodes.
  Result<MapSnapshot> Get(const std::string& episode_id);
  size_t pending() const;

 private:
  struct Entry {
    OccupancyMap map;
    StoredMap stored;  // last_observation_id and count of `map`
  };
  void Run();
  // Integrates what `episode_id`'s map misses and persists it. Caller holds work_mu_.
  Result<Entry*> CatchUp(const std::string& episode_id);
  Result<Entry*> Load(const std::string& episode_id);

  MapStore& store_;
  const MapperOptions options_;

  std::mutex work_mu_;  // serialises map updates; guards cache_ and lru_
  std::map<std::string, Entry> cache_;
  std::list<std::string> lru_;

  mutable std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::deque<std::string> queue_;  // GUARDED_BY(queue_mu_)
  std::set<std::string> queued_;   // GUARDED_BY(queue_mu_)
  bool stopping_ = false;          // GUARDED_BY(queue_mu_)
  std::thread thread_;
};

}  // namespace himm::server
