#include "himm/server/memory_service.h"

#include <opencv2/imgcodecs.hpp>

#include "himm/server/embedders.h"

namespace himm::server {

std::string_view Version() { return HIMM_VERSION; }

MemoryService::MemoryService(Store& store, ValidationLimits limits, Mapper* mapper,
                             SemanticOptions semantic, const Clock& clock)
    : store_(store),
      mapper_(mapper),
      semantic_(semantic),
      limits_(limits),
      clock_(clock),
      started_ns_(clock.MonotonicNs()) {}

Result<BeginResult> MemoryService::BeginEpisode(const Episode& episode) {
  HIMM_RETURN_IF_ERROR(ValidateNewEpisode(episode, limits_));
  if (episode.ended()) {
    return Status::InvalidArgument("a new episode cannot carry end_ns; call EndEpisode");
  }
  return store_.BeginEpisode(episode);
}

Result<bool> MemoryService::EndEpisode(const std::string& episode_id, int64_t end_ns,
                                       const Outcome& outcome) {
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  if (end_ns < 0) return Status::InvalidArgument("end_ns is negative");
  HIMM_RETURN_IF_ERROR(ValidateOutcome(outcome, limits_));
  return store_.EndEpisode(episode_id, end_ns, outcome);
}

void MemoryService::Enrich(Observation& o, const DecodedImages& images) const {
  if (semantic_.embed_images && o.global_embedding.empty() &&
      store_.SpaceDimension(kBuiltinImageSpace) == kBuiltinImageDimension) {
    if (auto e = EmbedImage(images.bgr); e.ok()) o.global_embedding = std::move(e).value();
  }
  const bool embed_labels = semantic_.embed_region_labels &&
                            store_.SpaceDimension(kBuiltinTextSpace) == kBuiltinTextDimension;
  for (Region& r : o.regions) {
    if (embed_labels && r.embedding.empty() && !r.label.empty()) r.embedding = EmbedText(r.label);
    if (semantic_.compute_region_boxes && !r.box_3d && !images.depth.empty()) {
      cv::Mat mask;
      if (!r.mask_png.empty()) mask = cv::imdecode(r.mask_png, cv::IMREAD_GRAYSCALE);
      r.box_3d = RegionBox3D(images.depth, o.intrinsics, o.pose, r.box, mask);
    }
  }
}

Result<IngestResult> MemoryService::IngestObservation(const Observation& sent) {
  DecodedImages images;
  HIMM_RETURN_IF_ERROR(ValidateObservation(
      sent, limits_, [this](std::string_view space) { return store_.SpaceDimension(space); },
      &images));
  Observation obs = sent;
  Enrich(obs, images);
  HIMM_ASSIGN_OR_RETURN(IngestResult r, store_.PutObservation(obs));
  if (mapper_ != nullptr && !r.duplicate) mapper_->Notify(obs.episode_id);
  return r;
}

Result<MapSnapshot> MemoryService::GetMap(const std::string& episode_id) {
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  if (mapper_ == nullptr) return Status(Code::kUnimplemented, "this server builds no maps");
  return mapper_->Get(episode_id);
}

Result<Episode> MemoryService::GetEpisode(const std::string& episode_id) {
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  return store_.GetEpisode(episode_id);
}

Result<EpisodePage> MemoryService::ListEpisodes(const EpisodeFilter& filter) {
  if (filter.started_after_ns < 0 || filter.started_before_ns < 0) {
    return Status::InvalidArgument("time range bounds must not be negative");
  }
  return store_.ListEpisodes(filter);
}

Result<StoredObservation> MemoryService::GetObservation(const std::string& episode_id,
                                                        uint32_t step, bool include_images,
                                                        bool at_or_after) {
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  return store_.GetObservation(episode_id, step, include_images, at_or_after);
}

Result<uint32_t> MemoryService::DeleteEpisode(const std::string& episode_id) {
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  return store_.DeleteEpisode(episode_id);
}

Result<StatusReport> MemoryService::ServerStatus(bool check_integrity) {
  StatusReport r;
  r.version = std::string(Version());
  r.uptime_s = static_cast<double>(clock_.MonotonicNs() - started_ns_) * 1e-9;
  HIMM_ASSIGN_OR_RETURN(r.store, store_.Stats());
  if (mapper_ != nullptr) r.map_updates_pending = static_cast<uint32_t>(mapper_->pending());
  if (check_integrity) {
    HIMM_ASSIGN_OR_RETURN(r.integrity, store_.IntegrityCheck());
  }
  return r;
}

}  // namespace himm::server
