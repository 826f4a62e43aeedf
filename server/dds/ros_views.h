#pragma once

// himmd's live views for ROS 2 tools (docs/ros2.md, "The fleet's memory in RViz"), internal
// to server/dds. An environment's views are published once a reader asks for them — a
// subscriber to /himm/views/<env>/map or /himm/views/<env>/objects appears on the domain,
// <env> the environment id as a ROS 2 name token (wire::RosNameToken) — or from the start
// for the environments himmd.yaml lists (views.environments):
//
//   /himm/views/<env>/map      nav_msgs/OccupancyGrid: the map of its latest episode
//   /himm/views/<env>/objects  visualization_msgs/MarkerArray: its object instances
//
// RELIABLE and TRANSIENT_LOCAL, depth 1: RViz's map display and a late `ros2 topic echo`
// get the last one. A thread of its own looks every `period` for what changed and publishes
// only that; the requests' names are resolved there too, off the discovery thread.

#include <spdlog/spdlog.h>

#include <chrono>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "edge.h"
#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/server/memory_service.h"
#include "himm/wire/ros_views.h"
#include "ros2/nav_msgsPubSubTypes.h"
#include "ros2/visualization_msgsPubSubTypes.h"

namespace himm::server::edge {

class ViewTopics {
 public:
  static constexpr const char* kPrefix = "rt/himm/views/";

  Status Create(dds::DomainParticipant* participant, dds::Publisher* publisher,
                const wire::DdsOptions& dds, const wire::ViewOptions& options,
                MemoryService& service, const Clock& clock) {
    participant_ = participant;
    publisher_ = publisher;
    qos_ = wire::TopicWriterQos(dds, 1);
    options_ = options;
    {
      MutexLock lock(mu_);
      for (const std::string& e : options.environments) requested_.push_back(e);
    }
    thread_ = std::thread([this, &service, &clock] { Loop(service, clock); });
    return Status::Ok();
  }

  // A remote reader of `topic` appeared: when it is a view's, that environment's views are
  // published from the next look on. Cheap: called on discovery's thread.
  void ReaderDiscovered(const std::string& topic) {
    if (!topic.starts_with(kPrefix)) return;
    const std::string rest = topic.substr(std::string_view(kPrefix).size());
    const size_t slash = rest.find('/');
    if (slash == std::string::npos) return;
    const std::string kind = rest.substr(slash + 1);
    if (kind != "map" && kind != "objects") return;
    {
      MutexLock lock(mu_);
      if (requested_.size() >= kMaxRequested) return;
      requested_.push_back(kTokenMark + rest.substr(0, slash));
    }
    cv_.NotifyAll();
  }

  void Close() {
    {
      MutexLock lock(mu_);
      stopping_ = true;
    }
    cv_.NotifyAll();
    if (thread_.joinable()) thread_.join();
    for (auto& [environment, view] : views_) {
      view->map.Close();
      view->objects.Close();
    }
    views_.clear();
  }

 private:
  // A request by a topic's token, not by an environment id (which cannot start with it).
  static constexpr char kTokenMark = '\x01';
  static constexpr size_t kMaxRequested = 1024;
  static constexpr size_t kMaxViews = 256;

  struct View {
    PublishedTopic map, objects;
    std::string map_episode;  // what the last map was of
    uint32_t map_observations = 0;
    std::optional<std::vector<ObjectReport>> objects_sent;
  };

  void Loop(MemoryService& service, const Clock& clock) {
    MutexLock lock(mu_);
    while (!stopping_) {
      std::deque<std::string> requested;
      requested.swap(requested_);
      lock.Unlock();
      for (const std::string& r : requested) Open(service, r);
      for (auto& [environment, view] : views_) Refresh(service, clock, environment, *view);
      lock.Lock();
      cv_.WaitFor(lock, std::chrono::milliseconds(options_.period_ms),
                  [&]() HIMM_REQUIRES(mu_) { return stopping_ || !requested_.empty(); });
    }
  }

  // The views of the environment a request names, made when new.
  void Open(MemoryService& service, const std::string& request) {
    std::string environment = request;
    if (request.front() == kTokenMark) {
      const std::string token = request.substr(1);
      std::optional<std::string> found = EnvironmentOfToken(service, token);
      if (!found) {
        spdlog::info("event=view_unknown topic={}{} reason=\"no environment has that name\"",
                     kPrefix, token);
        return;
      }
      environment = *found;
    }
    if (views_.contains(environment)) return;
    if (views_.size() >= kMaxViews) {
      spdlog::warn("event=view_refused environment={} reason=\"{} views are published\"",
                   environment, kMaxViews);
      return;
    }
    auto view = std::make_unique<View>();
    const std::string base = kPrefix + wire::RosNameToken(environment);
    Status st = view->map.Create(participant_, publisher_,
                                 dds::TypeSupport(new nav_msgs::msg::OccupancyGridPubSubType()),
                                 base + "/map", qos_, "map view");
    if (st.ok()) {
      st = view->objects.Create(
          participant_, publisher_,
          dds::TypeSupport(new visualization_msgs::msg::MarkerArrayPubSubType()), base + "/objects",
          qos_, "objects view");
    }
    if (!st.ok()) {
      spdlog::warn("event=view_refused environment={} reason=\"{}\"", environment, st.ToString());
      view->map.Close();
      view->objects.Close();
      return;
    }
    spdlog::info("event=view_published environment={} topics={}/map,{}/objects", environment,
                 base.substr(2), base.substr(2));
    views_.emplace(environment, std::move(view));
  }

  // The stored environment whose name token is `token`; the ids page by page, newest
  // episodes first, so that the environment in use is found soonest.
  static std::optional<std::string> EnvironmentOfToken(MemoryService& service,
                                                       const std::string& token) {
    EpisodeFilter filter;
    filter.page_size = 1000;
    std::set<std::string> seen;
    while (true) {
      Result<EpisodePage> page = service.ListEpisodes(filter);
      if (!page.ok()) return std::nullopt;
      for (const Episode& e : page->episodes) {
        if (seen.insert(e.environment_id).second && wire::RosNameToken(e.environment_id) == token) {
          return e.environment_id;
        }
      }
      if (page->next_page_token.empty()) return std::nullopt;
      filter.page_token = page->next_page_token;
    }
  }

  // Publishes what changed of one environment's views.
  void Refresh(MemoryService& service, const Clock& clock, const std::string& environment,
               View& view) {
    const int64_t now = clock.NowNs();
    EpisodeFilter latest;
    latest.environment_id = environment;
    latest.page_size = 1;
    if (Result<EpisodePage> page = service.ListEpisodes(latest);
        page.ok() && !page->episodes.empty()) {
      // The map's size first; its cells only when it changed.
      MapQuery q;
      q.episode_id = page->episodes.front().episode_id;
      Result<MapView> map = service.GetMap(q);
      const bool changed = map.ok() && (q.episode_id != view.map_episode ||
                                        map->observations != view.map_observations);
      if (changed) {
        q.options.include_grid = true;
        map = service.GetMap(q);
      }
      if (changed && map.ok()) {
        nav_msgs::msg::OccupancyGrid grid = wire::ToOccupancyGrid(*map, options_.frame, now);
        if (view.map.Write(&grid)) {
          view.map_episode = q.episode_id;
          view.map_observations = map->observations;
        }
      }
    }
    ObjectFilter filter;
    filter.environment_id = environment;
    if (Result<ObjectList> list = service.ListObjects(filter);
        list.ok() && (!view.objects_sent || list->objects != *view.objects_sent)) {
      visualization_msgs::msg::MarkerArray markers =
          wire::ToMarkerArray(list->objects, options_.frame, now);
      if (view.objects.Write(&markers)) view.objects_sent = std::move(list->objects);
    }
  }

  dds::DomainParticipant* participant_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::DataWriterQos qos_;
  wire::ViewOptions options_;
  // The thread's alone while it runs; Close takes them after it stopped.
  std::map<std::string, std::unique_ptr<View>> views_;
  Mutex mu_;
  CondVar cv_;
  std::deque<std::string> requested_ HIMM_GUARDED_BY(mu_);
  bool stopping_ HIMM_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace himm::server::edge
