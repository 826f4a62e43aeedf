#pragma once

// Keeps every episode's occupancy exploration map up to date with its stored observations.
//
// After each newly stored observation the service calls Notify(); a background thread then
// integrates the observations the map does not hold yet in step order, each exactly once, and
// persists the map with the step and the observation id it has reached. The map, its
// trajectory and its frontiers follow step order whatever order the observations arrived
// in: in the background a step waits for the steps before it (the ingest window delivers a
// few out of order), and an observation stored after the map passed its step makes the map
// rebuild in step order (its object evidence is taken once). At start, episodes whose map is
// behind (himmd stopped before it caught up) are queued. Get() catches up synchronously
// first, so a reader always sees every acknowledged observation.

#include <deque>
#include <list>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include <opencv2/core.hpp>

#include "himm/common/mutex.h"
#include "himm/common/occupancy_map.h"
#include "himm/common/status.h"
#include "himm/server/object_tracker.h"
#include "himm/server/store.h"

namespace himm::server {

struct MapperOptions {
  MapOptions map;
  // Observations integrated between two writes of the map. Default: 16.
  uint32_t batch = 16;
  // Maps kept in memory. Default: 64.
  size_t cache_size = 64;
  // Depth images decoded at ingest, held for the map builder so that it need not decode the
  // stored PNG again (a full inflate, the largest cost of an observation). Beyond this many
  // bytes an offered image is not kept, and the builder decodes that row as before.
  // Default: 64 MiB (about 50 VGA depth images).
  size_t decoded_depth_bytes = size_t{64} << 20;
  // Whether the builder also keeps the environments' object instances (object_tracker.h),
  // from the same observations and depth, stored with the map. Default: true.
  bool track_objects = true;
  ObjectOptions objects;
};

struct MapperStats {
  uint64_t depth_reused = 0;   // observations integrated from the depth decoded at ingest
  uint64_t depth_decoded = 0;  // observations whose stored depth the builder decoded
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
  // The depth (metres, CV_32F) of the stored observation `observation_id` of `episode_id`, as
  // validation decoded it from that row's image: used instead of decoding the row again. An
  // offer that comes after its row was integrated is dropped at the episode's next catch-up.
  void OfferDepth(const std::string& episode_id, int64_t observation_id, const cv::Mat& depth_m);
  MapperStats stats() const;
  const MapperOptions& options() const { return options_; }
  // The map with every observation stored so far. NOT_FOUND for unknown episodes.
  Result<MapSnapshot> Get(const std::string& episode_id);
  // The map as it was at a time of the episode, built apart (nothing cached or stored): from
  // its observations up to `last_step` (none: all) stamped before `before_ns` (0: any), in
  // step order with the frontiers Get() gave then. For replays. NOT_FOUND for unknown
  // episodes.
  Result<MapSnapshot> GetAt(const std::string& episode_id, std::optional<uint32_t> last_step,
                            int64_t before_ns);
  size_t pending() const;
  // Maps built again in step order since the start (observations that arrived late).
  uint64_t rebuilds() const;

 private:
  struct Entry {
    OccupancyMap map;
    StoredMap stored;  // last_observation_id, last_step and count of `map` (no state)
    // `map` with the frontiers of the observations since the last batch, for readers.
    std::optional<OccupancyMap> view;
  };
  void Run();
  // Integrates what `episode_id`'s map misses in step order and persists it; in the
  // background (`everything` false) steps after a gap wait for it.
  Result<Entry*> CatchUp(const std::string& episode_id, bool everything) HIMM_REQUIRES(work_mu_);
  // Builds the map again from every stored observation in step order.
  Result<Entry*> Rebuild(const std::string& episode_id, Entry* e) HIMM_REQUIRES(work_mu_);
  // One observation into `e`; its object evidence into `evidence` unless null. The depth
  // decoded at ingest is taken when `take_offer` (a map built apart leaves it).
  void Integrate(const std::string& episode_id, Entry& e, const MapInput& in,
                 ObjectEvidence* evidence, bool take_offer = true);
  Status Persist(const std::string& episode_id, Entry& e, ObjectEvidence* evidence,
                 const std::string& environment_id) HIMM_REQUIRES(work_mu_);
  uint32_t Batch() const;
  // Observations a map has taken, refused ones included.
  static size_t Consumed(const OccupancyMap& map);
  Result<Entry*> Load(const std::string& episode_id) HIMM_REQUIRES(work_mu_);
  // The object instances of an environment as tracked so far (loaded from the store on first
  // use).
  Result<std::vector<ObjectInstance>*> EnvironmentObjects(const std::string& environment_id)
      HIMM_REQUIRES(work_mu_);
  // What the observation `in`, its map integrated from `depth_m`, says about the instances of
  // its environment: appended to `evidence`.
  void TrackObjects(const MapInput& in, const cv::Mat& depth_m, ObjectEvidence& evidence) const;

  MapStore& store_;
  const MapperOptions options_;

  mutable Mutex work_mu_;  // serialises map updates
  uint64_t rebuilds_ HIMM_GUARDED_BY(work_mu_) = 0;
  std::map<std::string, Entry> cache_ HIMM_GUARDED_BY(work_mu_);
  std::list<std::string> lru_ HIMM_GUARDED_BY(work_mu_);
  std::map<std::string, std::vector<ObjectInstance>> objects_
      HIMM_GUARDED_BY(work_mu_);  // by environment

  struct OfferedDepth {
    std::string episode_id;
    cv::Mat depth_m;
  };
  // The depth decoded at ingest, taken when its observation is integrated.
  cv::Mat TakeDepth(int64_t observation_id);
  // Drops the offers of `episode_id` up to `last_observation_id` (integrated already).
  void DropDepthUpTo(const std::string& episode_id, int64_t last_observation_id);

  mutable Mutex depth_mu_;
  std::map<int64_t, OfferedDepth> depth_ HIMM_GUARDED_BY(depth_mu_);  // by observation id
  size_t depth_bytes_ HIMM_GUARDED_BY(depth_mu_) = 0;
  MapperStats stats_ HIMM_GUARDED_BY(depth_mu_);

  mutable Mutex queue_mu_;
  CondVar queue_cv_;
  std::deque<std::string> queue_ HIMM_GUARDED_BY(queue_mu_);
  std::set<std::string> queued_ HIMM_GUARDED_BY(queue_mu_);
  bool stopping_ HIMM_GUARDED_BY(queue_mu_) = false;
  std::thread thread_;
};

}  // namespace himm::server
