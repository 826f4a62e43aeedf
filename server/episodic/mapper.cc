#include "himm/server/mapper.h"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "himm/common/image_codec.h"
#include "himm/common/occupancy_grid.h"

namespace himm::server {

Mapper::Mapper(MapStore& store, MapperOptions options) : store_(store), options_(options) {}

Mapper::~Mapper() { Stop(); }

Status Mapper::Start() {
  HIMM_ASSIGN_OR_RETURN(auto stale, store_.EpisodesWithStaleMaps());
  for (const auto& id : stale) Notify(id);
  if (!stale.empty()) spdlog::info("event=maps_behind episodes={}", stale.size());
  thread_ = std::thread([this] { Run(); });
  return Status::Ok();
}

void Mapper::Stop() {
  {
    MutexLock lock(queue_mu_);
    stopping_ = true;
  }
  queue_cv_.NotifyAll();
  if (thread_.joinable()) thread_.join();
}

void Mapper::Notify(const std::string& episode_id) {
  {
    MutexLock lock(queue_mu_);
    if (!queued_.insert(episode_id).second) return;
    queue_.push_back(episode_id);
  }
  queue_cv_.NotifyOne();
}

void Mapper::OfferDepth(const std::string& episode_id, int64_t observation_id,
                        const cv::Mat& depth_m) {
  if (depth_m.empty()) return;
  const size_t bytes = depth_m.total() * depth_m.elemSize();
  MutexLock lock(depth_mu_);
  if (depth_bytes_ + bytes > options_.decoded_depth_bytes) return;  // decoded from the row
  if (depth_.emplace(observation_id, OfferedDepth{episode_id, depth_m}).second) {
    depth_bytes_ += bytes;
  }
}

cv::Mat Mapper::TakeDepth(int64_t observation_id) {
  MutexLock lock(depth_mu_);
  auto it = depth_.find(observation_id);
  if (it == depth_.end()) {
    ++stats_.depth_decoded;
    return {};
  }
  cv::Mat m = std::move(it->second.depth_m);
  depth_bytes_ -= m.total() * m.elemSize();
  depth_.erase(it);
  ++stats_.depth_reused;
  return m;
}

void Mapper::DropDepthUpTo(const std::string& episode_id, int64_t last_observation_id) {
  MutexLock lock(depth_mu_);
  for (auto it = depth_.begin(); it != depth_.end() && it->first <= last_observation_id;) {
    if (it->second.episode_id == episode_id) {
      depth_bytes_ -= it->second.depth_m.total() * it->second.depth_m.elemSize();
      it = depth_.erase(it);
    } else {
      ++it;
    }
  }
}

MapperStats Mapper::stats() const {
  MutexLock lock(depth_mu_);
  return stats_;
}

size_t Mapper::pending() const {
  MutexLock lock(queue_mu_);
  return queue_.size();
}

void Mapper::Run() {
  while (true) {
    std::string id;
    {
      MutexLock lock(queue_mu_);
      queue_cv_.Wait(lock, [&]() HIMM_REQUIRES(queue_mu_) { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      id = std::move(queue_.front());
      queue_.pop_front();
      queued_.erase(id);
    }
    MutexLock work(work_mu_);
    Status st;
    try {
      st = CatchUp(id, /*everything=*/false).status();
    } catch (const std::exception& ex) {  // e.g. bad_alloc: drop the cached map, keep serving
      st = Status::Internal(std::string("map update threw: ") + ex.what());
      cache_.erase(id);
      lru_.remove(id);
      objects_.clear();  // reloaded from what is durable
    }
    if (!st.ok() && !st.IsNotFound()) {
      spdlog::warn("event=map_update_failed episode={} reason=\"{}\"", id, st.ToString());
    }
  }
}

Result<Mapper::Entry*> Mapper::Load(const std::string& episode_id) {
  if (auto it = cache_.find(episode_id); it != cache_.end()) {
    lru_.remove(episode_id);
    lru_.push_front(episode_id);
    return &it->second;
  }
  HIMM_ASSIGN_OR_RETURN(auto stored, store_.GetMap(episode_id));
  Entry entry{OccupancyMap(options_.map), StoredMap{}, std::nullopt};
  if (stored) {
    HIMM_ASSIGN_OR_RETURN(entry.map, OccupancyMap::Deserialize(stored->state, options_.map));
    entry.stored = std::move(*stored);
    entry.stored.state.clear();
  }
  while (cache_.size() >= options_.cache_size && !lru_.empty()) {
    cache_.erase(lru_.back());
    lru_.pop_back();
  }
  lru_.push_front(episode_id);
  return &cache_.emplace(episode_id, std::move(entry)).first->second;
}

Result<std::vector<ObjectInstance>*> Mapper::EnvironmentObjects(const std::string& environment) {
  if (auto it = objects_.find(environment); it != objects_.end()) return &it->second;
  HIMM_ASSIGN_OR_RETURN(std::vector<ObjectInstance> stored, store_.Objects(environment, ""));
  return &objects_.emplace(environment, std::move(stored)).first->second;
}

void Mapper::TrackObjects(const MapInput& in, const cv::Mat& depth_m,
                          ObjectEvidence& evidence) const {
  const ViewOutcome said = ObserveView(in, depth_m, *evidence.instances, options_.objects);
  for (const auto& s : said.sightings) {
    if (s.created) evidence.created.push_back(s.instance);
    evidence.sightings.push_back({s.instance, s.region_id});
  }
  for (size_t i : said.absent) evidence.absences.push_back({i, in.observation_id, false});
  for (size_t i : said.missed) evidence.absences.push_back({i, in.observation_id, true});
}

void Mapper::Integrate(const std::string& episode_id, Entry& e, const MapInput& in,
                       ObjectEvidence* evidence, bool take_offer) {
  // Observations without depth move the robot but see nothing.
  cv::Mat depth(static_cast<int>(in.intrinsics.height), static_cast<int>(in.intrinsics.width),
                CV_32FC1, cv::Scalar(0));
  if (!in.depth.empty()) {
    // Decoded once, at ingest, when the offer is still here; else from the row.
    if (cv::Mat offered = take_offer ? TakeDepth(in.observation_id) : cv::Mat();
        !offered.empty() && offered.size() == depth.size() && offered.type() == CV_32FC1) {
      depth = offered;
    } else if (auto decoded = DecodeDepth(in.depth, depth.cols, depth.rows); decoded.ok()) {
      depth = *decoded;
    }
  }
  // An observation the map cannot take (validation refuses such geometry at ingest, but
  // older databases or other limits may hold one) is skipped and counted, never retried:
  // replaying it would fail again at every start.
  Status integrated;
  try {
    integrated = e.map.grid().Integrate(in.pose, in.intrinsics, depth, /*update_frontiers=*/false);
  } catch (const std::exception& ex) {
    integrated = Status::Internal(std::string("map update threw: ") + ex.what());
  }
  if (evidence != nullptr && evidence->instances != nullptr) TrackObjects(in, depth, *evidence);
  if (integrated.ok()) {
    ++e.stored.observations;
  } else {
    e.map.NoteRefused();
    spdlog::warn("event=map_observation_skipped episode={} observation_id={} reason=\"{}\"",
                 episode_id, in.observation_id, integrated.ToString());
  }
  e.stored.last_observation_id = std::max(e.stored.last_observation_id, in.observation_id);
  e.stored.last_step = in.step;
  // Frontiers are found (and their ids matched) after every batch-th observation in step
  // order: so they depend on the steps alone, not on when the observations arrived or were
  // read. Finding them scans the whole grid, most of an observation's map time on a large
  // map. Get() finds them for what came after, on a copy.
  if (Consumed(e.map) % Batch() == 0) e.map.UpdateFrontiers();
}

uint32_t Mapper::Batch() const { return std::max<uint32_t>(1, options_.batch); }

size_t Mapper::Consumed(const OccupancyMap& map) {
  return map.trajectory().size() + map.refused_observations();
}

Status Mapper::Persist(const std::string& episode_id, Entry& e, ObjectEvidence* evidence,
                       const std::string& environment_id) {
  e.view.reset();
  const StoredMap out{e.map.Serialize(), e.stored.last_observation_id, e.stored.observations,
                      e.stored.last_step, true};
  if (Status st = store_.PutMap(episode_id, out, evidence); !st.ok()) {
    cache_.erase(episode_id);  // reload from what is durable next time
    lru_.remove(episode_id);
    objects_.erase(environment_id);
    return st;
  }
  return Status::Ok();
}

Result<Mapper::Entry*> Mapper::Rebuild(const std::string& episode_id, Entry* e) {
  // The observations in the map so far have had their object evidence taken; the rebuild
  // takes only the others'. Nothing is persisted before the end, so a crash half-way leaves
  // the old map (and its evidence) to rebuild from again.
  const int64_t tracked_step = e->stored.last_step, tracked_id = e->stored.last_observation_id;
  Entry fresh{OccupancyMap(options_.map), StoredMap{}, std::nullopt};
  ObjectEvidence evidence;
  std::string environment;
  while (true) {
    HIMM_ASSIGN_OR_RETURN(auto inputs,
                          store_.MapInputs(episode_id, fresh.stored.last_step, Batch()));
    if (inputs.empty()) break;
    environment = inputs.front().environment_id;
    if (options_.track_objects && evidence.instances == nullptr) {
      HIMM_ASSIGN_OR_RETURN(evidence.instances, EnvironmentObjects(environment));
    }
    for (const MapInput& in : inputs) {
      const bool tracked = in.step <= tracked_step && in.observation_id <= tracked_id;
      Integrate(episode_id, fresh, in, tracked ? nullptr : &evidence);
    }
  }
  ++rebuilds_;
  spdlog::debug("event=map_rebuilt episode={} observations={}", episode_id,
                fresh.stored.observations);
  *e = std::move(fresh);
  HIMM_RETURN_IF_ERROR(Persist(episode_id, *e, &evidence, environment));
  DropDepthUpTo(episode_id, e->stored.last_observation_id);
  return e;
}

Result<Mapper::Entry*> Mapper::CatchUp(const std::string& episode_id, bool everything) {
  HIMM_ASSIGN_OR_RETURN(Entry * e, Load(episode_id));
  // A row of a step the map has passed (an observation that arrived after a later one):
  // the map is built again in step order.
  HIMM_ASSIGN_OR_RETURN(bool late, store_.HasLateObservations(episode_id, e->stored.last_step,
                                                              e->stored.last_observation_id));
  if (late || !e->stored.step_ordered) return Rebuild(episode_id, e);
  while (true) {
    HIMM_ASSIGN_OR_RETURN(auto inputs, store_.MapInputs(episode_id, e->stored.last_step, Batch()));
    if (inputs.empty()) {
      DropDepthUpTo(episode_id, e->stored.last_observation_id);
      return e;
    }
    if (!everything) {
      // In the background, observations after a gap in the steps wait for it to fill (the
      // ingest window delivers steps a little out of order), unless a whole batch waits
      // behind it (steps that skip numbers): a reader's Get() takes everything.
      size_t run = 0;
      for (int64_t next = e->stored.last_step + 1;
           run < inputs.size() && static_cast<int64_t>(inputs[run].step) == next; ++run, ++next) {
      }
      if (run == 0 && inputs.size() < Batch()) return e;
      if (run > 0) inputs.resize(run);
    }
    ObjectEvidence evidence;
    if (options_.track_objects) {
      HIMM_ASSIGN_OR_RETURN(evidence.instances, EnvironmentObjects(inputs.front().environment_id));
    }
    for (const MapInput& in : inputs) Integrate(episode_id, *e, in, &evidence);
    HIMM_RETURN_IF_ERROR(Persist(episode_id, *e, &evidence, inputs.front().environment_id));
  }
}

Result<MapSnapshot> Mapper::Get(const std::string& episode_id) {
  MutexLock work(work_mu_);
  HIMM_ASSIGN_OR_RETURN(Entry * e, CatchUp(episode_id, /*everything=*/true));
  if (Consumed(e->map) % Batch() == 0) return MapSnapshot{e->map, e->stored.observations};
  // The frontiers of the observations since the last batch, found on a copy: reading a map
  // changes nothing stored, and the ids the next batch gets do not depend on when it was read.
  if (!e->view) {
    e->view = e->map;
    e->view->UpdateFrontiers();
  }
  return MapSnapshot{*e->view, e->stored.observations};
}

Result<MapSnapshot> Mapper::GetAt(const std::string& episode_id, std::optional<uint32_t> last_step,
                                  int64_t before_ns) {
  Entry at{OccupancyMap(options_.map), StoredMap{}, std::nullopt};
  for (bool more = true; more;) {
    HIMM_ASSIGN_OR_RETURN(auto inputs, store_.MapInputs(episode_id, at.stored.last_step, Batch()));
    more = inputs.size() == Batch();
    for (const MapInput& in : inputs) {
      if (last_step && in.step > *last_step) {
        more = false;
        break;
      }
      if (before_ns == 0 || in.stamp_ns < before_ns) {
        Integrate(episode_id, at, in, nullptr, /*take_offer=*/false);
      } else {
        at.stored.last_step = in.step;  // after the time: passed over
      }
    }
  }
  if (at.stored.last_step < 0) HIMM_RETURN_IF_ERROR(store_.GetMap(episode_id).status());
  if (Consumed(at.map) % Batch() != 0) at.map.UpdateFrontiers();
  return MapSnapshot{std::move(at.map), at.stored.observations};
}

uint64_t Mapper::rebuilds() const {
  MutexLock work(work_mu_);
  return rebuilds_;
}

}  // namespace himm::server
