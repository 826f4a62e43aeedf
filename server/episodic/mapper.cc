#include "himm/server/mapper.h"

#include <spdlog/spdlog.h>

#include "himm/common/image_codec.h"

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
    std::lock_guard lock(queue_mu_);
    stopping_ = true;
  }
  queue_cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Mapper::Notify(const std::string& episode_id) {
  {
    std::lock_guard lock(queue_mu_);
    if (!queued_.insert(episode_id).second) return;
    queue_.push_back(episode_id);
  }
  queue_cv_.notify_one();
}

void Mapper::OfferDepth(const std::string& episode_id, int64_t observation_id,
                        const cv::Mat& depth_m) {
  if (depth_m.empty()) return;
  const size_t bytes = depth_m.total() * depth_m.elemSize();
  std::lock_guard lock(depth_mu_);
  if (depth_bytes_ + bytes > options_.decoded_depth_bytes) return;  // decoded from the row
  if (depth_.emplace(observation_id, OfferedDepth{episode_id, depth_m}).second) {
    depth_bytes_ += bytes;
  }
}

cv::Mat Mapper::TakeDepth(int64_t observation_id) {
  std::lock_guard lock(depth_mu_);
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
  std::lock_guard lock(depth_mu_);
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
  std::lock_guard lock(depth_mu_);
  return stats_;
}

size_t Mapper::pending() const {
  std::lock_guard lock(queue_mu_);
  return queue_.size();
}

void Mapper::Run() {
  while (true) {
    std::string id;
    {
      std::unique_lock lock(queue_mu_);
      queue_cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      id = std::move(queue_.front());
      queue_.pop_front();
      queued_.erase(id);
    }
    std::lock_guard work(work_mu_);
    Status st;
    try {
      st = CatchUp(id).status();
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
  Entry entry{OccupancyMap(options_.map), StoredMap{}};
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

Result<Mapper::Entry*> Mapper::CatchUp(const std::string& episode_id) {
  HIMM_ASSIGN_OR_RETURN(Entry * e, Load(episode_id));
  while (true) {
    HIMM_ASSIGN_OR_RETURN(auto inputs, store_.MapInputs(episode_id, e->stored.last_observation_id,
                                                        std::max<uint32_t>(1, options_.batch)));
    if (inputs.empty()) {
      DropDepthUpTo(episode_id, e->stored.last_observation_id);
      return e;
    }
    ObjectEvidence evidence;
    if (options_.track_objects) {
      HIMM_ASSIGN_OR_RETURN(evidence.instances, EnvironmentObjects(inputs.front().environment_id));
    }
    for (const MapInput& in : inputs) {
      // Observations without depth move the robot but see nothing.
      cv::Mat depth(static_cast<int>(in.intrinsics.height), static_cast<int>(in.intrinsics.width),
                    CV_32FC1, cv::Scalar(0));
      if (!in.depth.empty()) {
        // Decoded once, at ingest, when the offer is still here; else from the row.
        if (cv::Mat offered = TakeDepth(in.observation_id);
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
        integrated = e->map.Integrate(in.pose, in.intrinsics, depth, /*update_frontiers=*/false);
      } catch (const std::exception& ex) {
        integrated = Status::Internal(std::string("map update threw: ") + ex.what());
      }
      if (evidence.instances != nullptr) TrackObjects(in, depth, evidence);
      if (integrated.ok()) {
        ++e->stored.observations;
      } else {
        e->map.NoteRefused();
        spdlog::warn("event=map_observation_skipped episode={} observation_id={} reason=\"{}\"",
                     episode_id, in.observation_id, integrated.ToString());
      }
      e->stored.last_observation_id = in.observation_id;
    }
    // Once per batch: nobody sees the map between its observations, and finding the
    // frontiers scans the whole grid (most of an observation's map time on a large map).
    e->map.UpdateFrontiers();
    StoredMap out{e->map.Serialize(), e->stored.last_observation_id, e->stored.observations};
    if (Status st = store_.PutMap(episode_id, out, &evidence); !st.ok()) {
      cache_.erase(episode_id);  // reload from what is durable next time
      lru_.remove(episode_id);
      objects_.erase(inputs.front().environment_id);
      return st;
    }
  }
}

Result<MapSnapshot> Mapper::Get(const std::string& episode_id) {
  std::lock_guard work(work_mu_);
  HIMM_ASSIGN_OR_RETURN(Entry * e, CatchUp(episode_id));
  return MapSnapshot{e->map, e->stored.observations};
}

}  // namespace himm::server
