#include "himm/server/memory_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <set>

#include "himm/common/image_codec.h"
#include "himm/common/occupancy_grid.h"
#include "himm/server/embedders.h"
#include "himm/server/worker_pool.h"

namespace himm::server {

std::string_view Version() { return HIMM_VERSION; }

MemoryService::MemoryService(Store& store, ValidationLimits limits, ServiceParts parts,
                             SemanticOptions semantic, const Clock& clock)
    : store_(store),
      reasoner_(parts.reasoner),
      mapper_(parts.mapper),
      index_(parts.index),
      embedders_(parts.embedders),
      proposer_(parts.proposer),
      semantic_(semantic),
      limits_(limits),
      render_(limits_.max_render_pixels, limits_.max_concurrent_renders),
      episodic_(store.episodes(), store.vectors(),
                {parts.mapper, parts.index, parts.reasoner, parts.embedders, &store.maps(), &clock,
                 &render_},
                limits_, semantic_),
      semantic_memory_(store.rules(), store.episodes(), parts.reasoner, parts.embedders, limits_,
                       semantic_),
      access_(store.episodes()),
      clock_(clock),
      started_ns_(clock.MonotonicNs()) {
  if (proposer_ != nullptr) {
    proposer_->SetSink([this](const ProposalJob& job, Result<std::vector<Region>> regions) {
      // Nothing to store for a failed or empty proposal: the proposer logged and counted it.
      if (!regions.ok() || regions->empty()) return Status::Ok();
      return StoreProposedRegions(job, std::move(regions).value());
    });
  }
}

Result<BeginResult> MemoryService::BeginEpisode(const Episode& episode) {
  HIMM_RETURN_IF_ERROR(ValidateNewEpisode(episode, limits_));
  if (episode.ended()) {
    return Status::InvalidArgument("a new episode cannot carry end_ns; call EndEpisode");
  }
  HIMM_ASSIGN_OR_RETURN(BeginResult r, store_.episodes().BeginEpisode(episode));
  if (!r.duplicate)
    EmitForEpisode({.kind = EventKind::kEpisodeBegun, .episode_id = r.episode_id}, &episode);
  return r;
}

Result<bool> MemoryService::EndEpisode(const std::string& episode_id, int64_t end_ns,
                                       const Outcome& outcome) {
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  if (end_ns < 0) return Status::InvalidArgument("end_ns is negative");
  HIMM_RETURN_IF_ERROR(ValidateOutcome(outcome, limits_));
  HIMM_ASSIGN_OR_RETURN(bool already_ended,
                        store_.episodes().EndEpisode(episode_id, end_ns, outcome));
  if (!already_ended) EmitForEpisode({.kind = EventKind::kEpisodeEnded, .episode_id = episode_id});
  return already_ended;
}

void MemoryService::Emit(MemoryEvent e) const {
  if (!events_) return;
  e.stamp_ns = clock_.NowNs();
  events_(std::move(e));
}

void MemoryService::EmitForEpisode(MemoryEvent e, const Episode* episode) {
  if (!events_) return;
  Result<Episode> read = Status::NotFound("");
  if (episode == nullptr && (read = store_.episodes().GetEpisode(e.episode_id)).ok()) {
    episode = &*read;
  }
  if (episode != nullptr) {
    e.environment_id = episode->environment_id;
    e.robot_id = episode->robot_id;
  }
  Emit(std::move(e));
}

bool MemoryService::WillEmbedImage(const Observation& o) const {
  const std::string& space = semantic_.image_space;
  return semantic_.embed_images && o.global_embedding.empty() && embedders_ != nullptr &&
         embedders_->CanEmbedImages(space) && store_.vectors().SpaceDimension(space);
}

void MemoryService::Enrich(Observation& o, const DecodedImages& images) const {
  const std::string& image_space = semantic_.image_space;
  if (WillEmbedImage(o)) {
    if (auto v = embedders_->EmbedImage(image_space, o.rgb, images.bgr); v.ok()) {
      o.global_embedding = Embedding{image_space, std::move(v).value()};
    } else {
      spdlog::warn("event=image_embedding_failed episode={} step={} space={} reason=\"{}\"",
                   o.episode_id, o.step, image_space, v.status().ToString());
    }
  }
  EmbedRegionLabels(o);
  ComputeRegionBoxes(o, images.depth, images.masks);
}

void MemoryService::ComputeRegionBoxes(Observation& o, const cv::Mat& depth,
                                       const std::vector<cv::Mat>& masks) const {
  if (!semantic_.compute_region_boxes || depth.empty()) return;
  for (size_t i = 0; i < o.regions.size(); ++i) {
    Region& r = o.regions[i];
    if (r.box_3d) continue;
    const cv::Mat mask = i < masks.size() ? masks[i] : cv::Mat();
    r.box_3d = RegionBox3D(depth, o.intrinsics, o.pose, r.box, mask);
  }
}

Status MemoryService::StoreProposedRegions(const ProposalJob& job, std::vector<Region> regions) {
  HIMM_ASSIGN_OR_RETURN(std::vector<StoredObservation> stored,
                        store_.episodes().GetObservations({job.observation_id}, true));
  if (stored.empty()) {
    return Status::NotFound("observation " + std::to_string(job.observation_id) +
                            " is no longer stored");
  }
  Observation& o = stored.front().observation;
  o.regions = std::move(regions);
  EmbedRegionLabels(o);
  if (!o.depth.data.empty()) {
    HIMM_ASSIGN_OR_RETURN(
        cv::Mat depth, DecodeDepth(o.depth, static_cast<int>(o.intrinsics.width),
                                   static_cast<int>(o.intrinsics.height), limits_.max_image_side));
    ComputeRegionBoxes(o, depth, {});
  }
  HIMM_RETURN_IF_ERROR(store_.episodes().AddRegions(job.observation_id, o.regions));
  if (index_ != nullptr) index_->Notify();
  return Status::Ok();
}

void MemoryService::EmbedRegionLabels(Observation& o) const {
  const std::string& space = semantic_.region_label_space;
  if (!semantic_.embed_region_labels || embedders_ == nullptr || !embedders_->CanEmbedText(space) ||
      !store_.vectors().SpaceDimension(space)) {
    return;
  }
  std::vector<Region*> todo;
  std::vector<std::string> labels;
  for (Region& r : o.regions) {
    if (r.embedding.empty() && !r.label.empty()) {
      todo.push_back(&r);
      // The category's embedding: attributes ("red armchair") are compared as words (the
      // goal query's attribute rule), so the region answers "armchair" as a plain one would.
      labels.push_back(SplitLabel(r.label).first);
    }
  }
  if (todo.empty()) return;
  auto vectors = embedders_->EmbedTexts(space, labels);
  if (!vectors.ok()) {
    // The observation is worth more than its label embeddings: store it without them.
    spdlog::warn("event=label_embedding_failed episode={} step={} space={} reason=\"{}\"",
                 o.episode_id, o.step, space, vectors.status().ToString());
    return;
  }
  for (size_t i = 0; i < todo.size(); ++i) {
    todo[i]->embedding = Embedding{space, std::move((*vectors)[i])};
  }
}

Result<IngestResult> MemoryService::IngestObservation(const Observation& sent) {
  DecodedImages images;
  if (WillEmbedImage(sent))
    images.bgr_at_least = embedders_->DecodedImageSize(semantic_.image_space);
  HIMM_RETURN_IF_ERROR(ValidateObservation(
      sent, limits_,
      [this](std::string_view space) { return store_.vectors().SpaceDimension(space); }, &images));
  HIMM_RETURN_IF_ERROR(CheckMapRadius(sent));
  Observation obs = sent;
  Enrich(obs, images);
  HIMM_ASSIGN_OR_RETURN(IngestResult r, store_.episodes().PutObservation(obs));
  if (!r.duplicate && proposer_ != nullptr && obs.regions.empty() && !obs.rgb.data.empty()) {
    proposer_->Offer({r.observation_id, obs.episode_id, obs.step, obs.intrinsics, obs.rgb});
  }
  if (!r.duplicate) {
    if (mapper_ != nullptr) {
      mapper_->OfferDepth(obs.episode_id, r.observation_id, images.depth);
      mapper_->Notify(obs.episode_id);
    }
    if (index_ != nullptr) index_->Notify();
  }
  return r;
}

Status MemoryService::CheckMapRadius(const Observation& obs) {
  const Eigen::Vector2d here = obs.pose.position.head<2>();
  std::optional<Eigen::Vector2d> anchor;
  {
    MutexLock lock(anchors_mu_);
    if (auto it = anchors_.find(obs.episode_id); it != anchors_.end()) anchor = it->second;
  }
  if (!anchor) {
    auto first = store_.episodes().GetObservation(obs.episode_id, 0, false, /*at_or_after=*/true);
    if (!first.ok()) return first.status().IsNotFound() ? Status::Ok() : first.status();
    anchor = first->observation.pose.position.head<2>();
    MutexLock lock(anchors_mu_);
    if (anchors_.size() >= 4096) anchors_.clear();  // a cache; entries are cheap to refetch
    anchors_.emplace(obs.episode_id, *anchor);
  }
  const double distance = (here - *anchor).norm();
  if (distance > limits_.max_map_radius_m) {
    char msg[256];
    std::snprintf(msg, sizeof msg,
                  "pose.position is %.1f m from where episode '%s' began (%.1f, %.1f); "
                  "limits.max_map_radius_m is %.1f m",
                  distance, obs.episode_id.c_str(), anchor->x(), anchor->y(),
                  limits_.max_map_radius_m);
    return Status::InvalidArgument(msg);
  }
  return Status::Ok();
}

Result<MapView> MemoryService::GetMap(const MapQuery& query) {
  HIMM_RETURN_IF_ERROR(ValidateStoredId(query.episode_id, "episode_id", limits_));
  if (mapper_ == nullptr) return Status(Code::kUnimplemented, "this server builds no maps");
  HIMM_ASSIGN_OR_RETURN(MapSnapshot snap, mapper_->Get(query.episode_id));
  const OccupancyMap& m = snap.map;
  const MapRequest& want = query.options;
  MapView v;
  v.cell_size = m.options().cell_size;
  v.origin = m.origin();
  v.width = static_cast<uint32_t>(m.width());
  v.height = static_cast<uint32_t>(m.height());
  if (const OccupancyGrid& grid = m.grid(); want.include_grid && !grid.cells().empty()) {
    v.cells.assign(grid.cells().datastart, grid.cells().dataend);
    v.explored.assign(grid.explored().datastart, grid.explored().dataend);
  }
  v.frontiers = m.frontiers();
  v.observations = snap.observations;
  if (want.include_png) {
    RenderOptions ro;
    ro.pixels_per_cell = std::clamp(want.pixels_per_cell, 1, kMaxPixelsPerCell);
    ro.frontiers = want.draw_frontiers;
    ro.highlighted = want.highlight;
    ro.marks = want.marks;
    HIMM_ASSIGN_OR_RETURN(RenderedPng rendered, render_.Render(m, ro));
    v.png = std::move(rendered.png);
    v.png_pixels_per_cell = rendered.pixels_per_cell;
  }
  return v;
}

Result<ObjectList> MemoryService::ListObjects(const ObjectFilter& filter) {
  HIMM_RETURN_IF_ERROR(ValidateId(filter.environment_id, "environment_id", limits_));
  if (!filter.label.empty()) HIMM_RETURN_IF_ERROR(ValidateQueryText(filter.label, limits_));
  if (mapper_ == nullptr || !mapper_->options().track_objects) {
    return Status(Code::kUnimplemented, "this server keeps no object instances (objects.track)");
  }
  // "red sofa": sofas whose attributes include red.
  const auto [category, attributes] = SplitLabel(filter.label);
  HIMM_ASSIGN_OR_RETURN(std::vector<ObjectInstance> all,
                        store_.maps().Objects(filter.environment_id, ""));
  ObjectList out;
  out.assessed_ns = clock_.NowNs();
  for (ObjectInstance& o : all) {
    if (!category.empty() && o.label != category) continue;
    if (!std::includes(o.attributes.begin(), o.attributes.end(), attributes.begin(),
                       attributes.end())) {
      continue;
    }
    ObjectReport r = ReportOn(std::move(o), out.assessed_ns, mapper_->options().objects);
    if (filter.state && r.state != *filter.state) continue;
    out.objects.push_back(std::move(r));
  }
  return out;
}

Result<ObjectHistory> MemoryService::GetObject(const ObjectQuery& query) {
  if (mapper_ == nullptr || !mapper_->options().track_objects) {
    return Status(Code::kUnimplemented, "this server keeps no object instances (objects.track)");
  }
  HIMM_ASSIGN_OR_RETURN(auto found, store_.maps().ObjectHistory(query.object_id));
  ObjectHistory h;
  h.assessed_ns = clock_.NowNs();
  h.object = ReportOn(std::move(found.first), h.assessed_ns, mapper_->options().objects);
  h.events = std::move(found.second);
  if (query.include_png && !h.events.empty()) {
    // The newest evidence's episode: its map, with every pose of the history drawn.
    h.map_episode_id = h.events.back().episode_id;
    HIMM_ASSIGN_OR_RETURN(MapSnapshot snap, mapper_->Get(h.map_episode_id));
    RenderOptions ro;
    for (const ObjectEvent& e : h.events) ro.highlighted.push_back(e.pose);
    const ObjectInstance& o = h.object.instance;
    ro.marks.push_back({o.box.centre(), o.label + " (object " + std::to_string(o.id) + ", " +
                                            std::string(ToString(h.object.state)) + ")"});
    HIMM_ASSIGN_OR_RETURN(RenderedPng rendered, render_.Render(snap.map, ro));
    h.png = std::move(rendered.png);
  }
  return h;
}

Result<Episode> MemoryService::GetEpisode(const std::string& episode_id) {
  HIMM_RETURN_IF_ERROR(ValidateStoredId(episode_id, "episode_id", limits_));
  return store_.episodes().GetEpisode(episode_id);
}

Result<EpisodePage> MemoryService::ListEpisodes(const EpisodeFilter& filter) {
  if (filter.started_after_ns < 0 || filter.started_before_ns < 0) {
    return Status::InvalidArgument("time range bounds must not be negative");
  }
  return store_.episodes().ListEpisodes(filter);
}

Result<StoredObservation> MemoryService::GetObservation(const std::string& episode_id,
                                                        uint32_t step, bool include_images,
                                                        bool at_or_after) {
  HIMM_RETURN_IF_ERROR(ValidateStoredId(episode_id, "episode_id", limits_));
  return store_.episodes().GetObservation(episode_id, step, include_images, at_or_after);
}

Result<uint32_t> MemoryService::DeleteEpisode(const std::string& episode_id) {
  HIMM_RETURN_IF_ERROR(ValidateStoredId(episode_id, "episode_id", limits_));
  // Read first when someone listens: the event names the episode's robot and environment.
  Result<Episode> before = Status::NotFound("no event sink");
  if (events_) before = store_.episodes().GetEpisode(episode_id);
  HIMM_ASSIGN_OR_RETURN(uint32_t deleted, store_.episodes().DeleteEpisode(episode_id));
  if (index_ != nullptr) index_->EpisodeDeleted(episode_id);
  {
    MutexLock lock(anchors_mu_);
    anchors_.erase(episode_id);
  }
  if (before.ok()) {
    EmitForEpisode({.kind = EventKind::kEpisodeDeleted, .episode_id = episode_id, .count = deleted},
                   &*before);
  }
  return deleted;
}

Result<ExtractionResult> MemoryService::ExtractRules(const std::string& episode_id) {
  HIMM_ASSIGN_OR_RETURN(ExtractionResult r, semantic_memory_.ExtractRules(episode_id));
  if (!r.already_extracted && !r.added.empty()) {
    MemoryEvent e{.kind = EventKind::kRulesAdded,
                  .episode_id = episode_id,
                  .count = static_cast<uint32_t>(r.added.size())};
    for (const Rule& rule : r.added) e.rule_ids.push_back(rule.rule_id);
    EmitForEpisode(std::move(e));
  }
  return r;
}

Result<bool> MemoryService::DeleteRule(const std::string& rule_id) {
  HIMM_ASSIGN_OR_RETURN(bool deleted, semantic_memory_.DeleteRule(rule_id));
  if (deleted) Emit({.kind = EventKind::kRuleDeleted, .rule_ids = {rule_id}, .count = 1});
  return deleted;
}

Result<uint32_t> MemoryService::ImportRules(const std::vector<Rule>& rules) {
  HIMM_ASSIGN_OR_RETURN(uint32_t added, semantic_memory_.ImportRules(rules));
  if (added > 0) Emit({.kind = EventKind::kRulesAdded, .count = added});
  return added;
}

Result<DistillResult> MemoryService::DistillRules(
    const DistillGoal& goal, const std::function<void(const DistillProgress&)>& progress,
    const Canceled& canceled) {
  std::vector<std::string> ids = goal.episode_ids;
  for (const std::string& id : ids) {
    HIMM_RETURN_IF_ERROR(ValidateId(id, "goal.episode_ids", limits_));
  }
  if (ids.empty()) {
    EpisodeFilter f;
    f.split = goal.split;
    f.environment_id = goal.environment_id;
    f.page_size = 1000;
    do {
      HIMM_ASSIGN_OR_RETURN(EpisodePage page, ListEpisodes(f));
      for (const Episode& e : page.episodes) {
        if (e.ended()) ids.push_back(e.episode_id);
      }
      f.page_token = page.next_page_token;
    } while (!f.page_token.empty());
  }
  DistillResult result;
  DistillProgress p{.total = static_cast<uint32_t>(ids.size())};
  for (const std::string& id : ids) {
    if (canceled && canceled()) {
      result.canceled = true;
      break;
    }
    EpisodeExtraction e{.episode_id = id};
    Result<ExtractionResult> r = ExtractRules(id);
    if (!r.ok()) {
      e.status = r.status();
    } else {
      e.already_extracted = r->already_extracted;
      e.record = std::move(r->record);
      e.added = static_cast<uint32_t>(r->added.size());
      e.merged = static_cast<uint32_t>(r->merged.size());
    }
    result.tally.Count(e);
    ++p.done;
    p.tally = result.tally;
    p.last = e;
    result.episodes.push_back(std::move(e));
    if (progress) progress(p);
  }
  return result;
}

Result<ImportProgress> MemoryService::ImportRuleSet(
    const std::vector<Rule>& rules, const std::function<void(const ImportProgress&)>& progress,
    const Canceled& canceled) {
  // Every rule is checked first, so that a bad one refuses the set before any batch stays.
  HIMM_RETURN_IF_ERROR(SemanticMemory::CheckRules(rules, limits_));
  ImportProgress p{.total = static_cast<uint32_t>(rules.size())};
  for (size_t at = 0; at < rules.size(); at += kImportBatch) {
    if (canceled && canceled()) {
      p.canceled = true;
      break;
    }
    const auto first = rules.begin() + static_cast<std::ptrdiff_t>(at);
    const std::vector<Rule> batch(
        first, first + static_cast<std::ptrdiff_t>(std::min(kImportBatch, rules.size() - at)));
    Result<uint32_t> added = ImportRules(batch);
    if (!added.ok()) {
      return added.status().WithContext("rules " + std::to_string(at) + ".." +
                                        std::to_string(at + batch.size() - 1) + " (the " +
                                        std::to_string(p.done) + " before are stored)");
    }
    p.done += static_cast<uint32_t>(batch.size());
    p.added += *added;
    p.merged += static_cast<uint32_t>(batch.size()) - *added;
    if (progress) progress(p);
  }
  return p;
}

std::vector<ComponentHealth> MemoryService::Diagnose(
    const std::vector<ServerInfo::Queue>& edge_queues) {
  std::vector<ComponentHealth> out;
  ComponentHealth store{.name = "store"};
  auto info = ServerStatus(/*check_integrity=*/false);
  if (!info.ok()) {
    store.Raise(HealthLevel::kError, "the store cannot be read: " + info.status().ToString());
    out.push_back(std::move(store));
  } else {
    store.Add("episodes", info->episodes);
    store.Add("open episodes", info->open_episodes);
    store.Add("observations", info->observations);
    store.Add("database bytes", info->database_bytes);
    store.Add("schema version", info->schema_version);
    store.Add("uptime s", static_cast<int64_t>(info->uptime_s));
    out.push_back(std::move(store));
    // A bounded queue at 80 % is a warning: full, it refuses requests RESOURCE_EXHAUSTED.
    ComponentHealth queues{.name = "queues"};
    std::vector<ServerInfo::Queue> all = info->queues;
    all.insert(all.end(), edge_queues.begin(), edge_queues.end());
    for (const ServerInfo::Queue& q : all) {
      queues.Add(q.name, q.capacity > 0 ? std::to_string(q.depth) + "/" + std::to_string(q.capacity)
                                        : std::to_string(q.depth));
      if (q.capacity > 0 && uint64_t{q.depth} * 5 >= uint64_t{q.capacity} * 4) {
        queues.Raise(HealthLevel::kWarn, q.name + " is " + std::to_string(q.depth) + "/" +
                                             std::to_string(q.capacity) +
                                             " full; when full, writes are refused");
      }
    }
    out.push_back(std::move(queues));
  }
  ComponentHealth mapper{.name = "mapper"};
  if (mapper_ == nullptr) {
    mapper.message = "no mapper: maps are not kept";
  } else {
    mapper.Add("pending updates", mapper_->pending());
    const MapperStats ms = mapper_->stats();
    mapper.Add("depth reused", ms.depth_reused);
    mapper.Add("depth decoded", ms.depth_decoded);
  }
  out.push_back(std::move(mapper));
  ComponentHealth regions{.name = "region proposals"};
  if (proposer_ == nullptr) {
    regions.message = "off: observations without regions stay without (regions.propose)";
  } else {
    const RegionProposer::Counts c = proposer_->counts();
    regions.Add("source", proposer_->source());
    regions.Add("observations given regions", c.proposed);
    regions.Add("regions", c.regions);
    regions.Add("answered with none", c.empty);
    regions.Add("failed", c.failed);
    regions.Add("skipped, queue full", c.skipped);
    if (c.failed > 0) regions.Raise(HealthLevel::kWarn, "some proposals failed (see the log)");
  }
  out.push_back(std::move(regions));
  ComponentHealth index{.name = "index"};
  if (index_ == nullptr) {
    index.message = "no index: searches scan the store";
  } else {
    const IndexStats s = index_->Stats();
    index.Add("vectors", s.vectors);
    index.Add("partitions", s.partitions);
    index.Add("graphs", s.graphs);
    index.Add("graph vectors", s.graph_vectors);
    index.Add("pending", s.pending);
    index.Add("int8 vectors", s.int8_vectors);
    index.Add("exact index bytes", s.exact_bytes);
  }
  out.push_back(std::move(index));
  ComponentHealth reasoner{.name = "reasoner"};
  if (reasoner_ == nullptr) {
    reasoner.Raise(HealthLevel::kWarn, "no reasoner: recall is not verified");
  } else {
    reasoner_->Report(reasoner);
  }
  out.push_back(std::move(reasoner));
  if (embedders_ != nullptr) embedders_->Report(out);
  return out;
}

Result<BackupResult> MemoryService::BackupDatabase(const std::string& path) {
  HIMM_ASSIGN_OR_RETURN(BackupResult r, store_.Backup(path));
  spdlog::info("event=backup path={} bytes={} episodes={} observations={} took_s={:.2f}", r.path,
               r.bytes, r.episodes, r.observations, r.seconds);
  return r;
}

Result<ServerInfo> MemoryService::ServerStatus(bool check_integrity) {
  ServerInfo r;
  r.version = std::string(Version());
  r.uptime_s = static_cast<double>(clock_.MonotonicNs() - started_ns_) * 1e-9;
  HIMM_ASSIGN_OR_RETURN(StoreStats store, store_.Stats());
  r.episodes = store.episodes;
  r.open_episodes = store.open_episodes;
  r.observations = store.observations;
  r.database_bytes = store.database_bytes;
  r.schema_version = store.schema_version;
  r.queues.push_back({"store_writes", store.write_queue_depth, store.write_queue_capacity});
  // Capacity 0: unbounded (one entry per episode at most; one per vector not yet in a graph).
  const auto maps = mapper_ != nullptr ? static_cast<uint32_t>(mapper_->pending()) : 0u;
  r.queues.push_back({"map_updates", maps, 0});
  const auto vectors = index_ != nullptr ? static_cast<uint32_t>(index_->Pending()) : 0u;
  r.queues.push_back({"index_pending", vectors, 0});
  if (proposer_ != nullptr) {
    const RegionProposer::Counts c = proposer_->counts();
    r.queues.push_back(
        {"region_proposals", static_cast<uint32_t>(c.queued), static_cast<uint32_t>(c.capacity)});
  }
  if (check_integrity) {
    HIMM_ASSIGN_OR_RETURN(r.integrity, store_.IntegrityCheck());
  }
  return r;
}

// --- The service table (himm/common/services.h) -----------------------------------------

Result<BeginResult> MemoryService::Handle(service::BeginEpisode, const Episode& query,
                                          const CallContext&) {
  return BeginEpisode(query);
}

Result<Duplicate> MemoryService::Handle(service::EndEpisode, const EndEpisodeQuery& query,
                                        const CallContext&) {
  return EndEpisode(query.episode_id, query.end_ns, query.outcome);
}

Result<Episode> MemoryService::Handle(service::GetEpisode, const EpisodeId& query,
                                      const CallContext&) {
  return GetEpisode(query);
}

Result<EpisodePage> MemoryService::Handle(service::ListEpisodes, const EpisodeFilter& query,
                                          const CallContext&) {
  return ListEpisodes(query);
}

Result<Count> MemoryService::Handle(service::DeleteEpisode, const EpisodeId& query,
                                    const CallContext& call) {
  HIMM_ASSIGN_OR_RETURN(Count n, DeleteEpisode(query));
  spdlog::info("event=episode_deleted episode={} observations={} client={} identity=\"{}\"", query,
               n, call.client_id, call.caller.ToString());
  return n;
}

Result<IngestResult> MemoryService::Handle(service::IngestObservation, const Observation& query,
                                           const CallContext&) {
  return IngestObservation(query);
}

Result<StoredObservation> MemoryService::Handle(service::GetObservation,
                                                const ObservationQuery& query, const CallContext&) {
  return GetObservation(query.episode_id, query.step, query.include_images, query.at_or_after);
}

Result<ServerInfo> MemoryService::Handle(service::ServerStatus, const CheckIntegrity& query,
                                         const CallContext& call) {
  HIMM_ASSIGN_OR_RETURN(ServerInfo info, ServerStatus(query));
  if (call.edge_pool != nullptr)
    info.queues.insert(info.queues.begin(), RequestQueue(*call.edge_pool));
  return info;
}

Result<MapView> MemoryService::Handle(service::GetMap, const MapQuery& query, const CallContext&) {
  return GetMap(query);
}

Result<Decomposition> MemoryService::Handle(service::Decompose, const Text& query,
                                            const CallContext&) {
  return Decompose(query);
}

Result<GoalQueryResult> MemoryService::Handle(service::QueryRegions, const GoalQuery& query,
                                              const CallContext&) {
  return QueryRegions(query);
}

Result<RecallResult> MemoryService::Handle(service::Recall, const RecallQuery& query,
                                           const CallContext&) {
  return Recall(query);
}

Result<PruneResult> MemoryService::Handle(service::PruneFrontiers, const PruneQuery& query,
                                          const CallContext&) {
  return PruneFrontiers(query);
}

Result<ExtractionResult> MemoryService::Handle(service::ExtractRules, const EpisodeId& query,
                                               const CallContext&) {
  return ExtractRules(query);
}

Result<ExtractionRecord> MemoryService::Handle(service::GetExtraction, const EpisodeId& query,
                                               const CallContext&) {
  HIMM_RETURN_IF_ERROR(ValidateId(query, "episode_id", limits_));
  HIMM_ASSIGN_OR_RETURN(auto record, store_.rules().GetExtraction(query));
  if (record) return *std::move(record);
  HIMM_RETURN_IF_ERROR(store_.episodes().GetEpisode(query).status());  // NOT_FOUND: unknown
  return Status::NotFound("the rules of episode '" + query +
                          "' were not extracted (himmctl rules extract --episodes " + query + ")");
}

Result<RuleQueryResult> MemoryService::Handle(service::QueryRules, const RuleQuery& query,
                                              const CallContext&) {
  return QueryRules(query);
}

Result<Rules> MemoryService::Handle(service::ListRules, const RuleFilter& query,
                                    const CallContext&) {
  return ListRules(query.category, query.key);
}

Result<Rule> MemoryService::Handle(service::GetRule, const himm::RuleId& query,
                                   const CallContext&) {
  return GetRule(query);
}

Result<Deleted> MemoryService::Handle(service::DeleteRule, const himm::RuleId& query,
                                      const CallContext& call) {
  HIMM_ASSIGN_OR_RETURN(Deleted deleted, DeleteRule(query));
  if (deleted) {
    spdlog::info("event=rule_deleted rule={} client={} identity=\"{}\"", query, call.client_id,
                 call.caller.ToString());
  }
  return deleted;
}

Result<ImportResult> MemoryService::Handle(service::ImportRules, const Rules& query,
                                           const CallContext&) {
  HIMM_ASSIGN_OR_RETURN(Count added, ImportRules(query));
  return ImportResult{added, static_cast<Count>(query.size()) - added};
}

Result<BackupResult> MemoryService::Handle(service::BackupDatabase, const BackupPath& query,
                                           const CallContext&) {
  return BackupDatabase(query);
}

Result<ObjectList> MemoryService::Handle(service::ListObjects, const ObjectFilter& query,
                                         const CallContext&) {
  return ListObjects(query);
}

Result<ObjectHistory> MemoryService::Handle(service::GetObject, const ObjectQuery& query,
                                            const CallContext&) {
  return GetObject(query);
}

}  // namespace himm::server
