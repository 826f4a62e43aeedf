#pragma once

// The core of himmd: every service operation on domain types, validated, against the
// store. Ingest, episodes and maps are its own; recall, pruning and the goal query are
// episodic memory's, rules semantic memory's. It knows nothing of DDS; the endpoints in
// dds_server convert at the edge.

#include <functional>
#include <map>
#include <string>
#include <unordered_map>

#include "himm/common/clock.h"
#include "himm/common/health.h"
#include "himm/common/mutex.h"
#include "himm/common/services.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/common/validation.h"
#include "himm/server/access_policy.h"
#include "himm/server/episodic_memory.h"
#include "himm/server/mapper.h"
#include "himm/server/reasoner.h"
#include "himm/server/region_proposer.h"
#include "himm/server/semantic_index.h"
#include "himm/server/semantic_options.h"
#include "himm/server/semantic_service.h"
#include "himm/server/space_embedders.h"
#include "himm/server/store.h"

namespace himm::server {

// The parts of himmd the service drives besides the store. Each may be absent.
struct ServiceParts {
  Mapper* mapper = nullptr;                   // told about new observations; serves GetMap
  SemanticIndex* index = nullptr;             // told about writes and deletions; serves searches
  Reasoner* reasoner = nullptr;               // decomposition, recall verification, pruning
  const SpaceEmbedders* embedders = nullptr;  // embeds images, region labels, query parts
  RegionProposer* proposer = nullptr;         // regions for observations that came without
};

// Thread-safe: every operation may run on any worker thread.
class MemoryService {
 public:
  MemoryService(Store& store, ValidationLimits limits, ServiceParts parts = {},
                SemanticOptions semantic = {}, const Clock& clock = SystemClock());

  Result<BeginResult> BeginEpisode(const Episode& episode);
  Result<bool> EndEpisode(const std::string& episode_id, int64_t end_ns, const Outcome& outcome);
  Result<IngestResult> IngestObservation(const Observation& obs);
  Result<Episode> GetEpisode(const std::string& episode_id);
  Result<EpisodePage> ListEpisodes(const EpisodeFilter& filter);
  Result<StoredObservation> GetObservation(const std::string& episode_id, uint32_t step,
                                           bool include_images, bool at_or_after = false);
  Result<uint32_t> DeleteEpisode(const std::string& episode_id);
  // Version, uptime, store counts and the queues behind the service ("store_writes",
  // "map_updates", "index_pending"); the integrity check only when asked (it reads the whole
  // database).
  Result<ServerInfo> ServerStatus(bool check_integrity);
  // How each part is doing, for /diagnostics: "store", "queues", "mapper", "index",
  // "reasoner" and one "embedder <space>" per embedded space, each OK, WARN or ERROR with
  // the figures behind it (docs/operations.md, "Diagnostics"). `edge_queues` (the DDS
  // edge's request queue) are judged with the service's own.
  std::vector<ComponentHealth> Diagnose(const std::vector<ServerInfo::Queue>& edge_queues = {});
  // Online backup of the database into `path` on this host (Store::Backup).
  Result<BackupResult> BackupDatabase(const std::string& path);
  // The episode's occupancy map with every observation stored so far.
  Result<MapView> GetMap(const MapQuery& query);
  // The object instances of an environment (the map builder keeps them: as current as the
  // maps, so behind the acknowledged observations by the "map_updates" queue), assessed now.
  Result<ObjectList> ListObjects(const ObjectFilter& filter);
  // One instance with its sightings and absences, and optionally the map of the episode of
  // its latest evidence with the poses of its history drawn in red.
  Result<ObjectHistory> GetObject(const ObjectQuery& query);
  // Episodic memory (EpisodicMemory).
  Result<Decomposition> Decompose(const std::string& text) { return episodic_.Decompose(text); }
  Result<RecallResult> Recall(const RecallQuery& q) { return episodic_.Recall(q); }
  Result<PruneResult> PruneFrontiers(const PruneQuery& q) { return episodic_.PruneFrontiers(q); }
  Result<GoalQueryResult> QueryRegions(const GoalQuery& q) { return episodic_.QueryRegions(q); }

  // Semantic memory (SemanticMemory).
  Result<ExtractionResult> ExtractRules(const std::string& episode_id);
  Result<RuleQueryResult> QueryRules(const RuleQuery& q) { return semantic_memory_.QueryRules(q); }
  Result<std::vector<Rule>> ListRules(const std::string& category, const std::string& key) {
    return semantic_memory_.ListRules(category, key);
  }
  Result<Rule> GetRule(const std::string& rule_id) { return semantic_memory_.GetRule(rule_id); }
  Result<bool> DeleteRule(const std::string& rule_id);
  Result<uint32_t> ImportRules(const std::vector<Rule>& rules);

  // The long operations (the actions /himm/distill_rules and /himm/import_rule_set). Each
  // reports after every step and checks `canceled` before the next; a cancel keeps what the
  // finished steps stored. `progress` and `canceled` may be empty.
  //
  // DistillRules runs ExtractRules over the goal's episodes in turn (the ended ones of its
  // split, when it names none); an episode that fails is counted and the others go on.
  // INVALID_ARGUMENT / NOT_FOUND only for the goal itself.
  using Canceled = std::function<bool()>;
  Result<DistillResult> DistillRules(const DistillGoal& goal,
                                     const std::function<void(const DistillProgress&)>& progress,
                                     const Canceled& canceled);
  // ImportRules in batches of kImportBatch rules, each one transaction, after every rule's
  // own fields are checked (a bad one refuses the set, nothing stored). Stops at the first
  // batch that fails to store (its error; the batches before stay).
  static constexpr size_t kImportBatch = 64;
  Result<ImportProgress> ImportRuleSet(const std::vector<Rule>& rules,
                                       const std::function<void(const ImportProgress&)>& progress,
                                       const Canceled& canceled);

  // Told of every committed change — an episode begun, ended or deleted, rules added or
  // deleted; duplicates and failures are not changes — on the thread that made it, after
  // the commit, with `stamp_ns` set; `sequence` and `server_start_ns` are the sink's to
  // fill. Set it before serving; an empty one tells no one.
  using EventSink = std::function<void(MemoryEvent)>;
  void SetEventSink(EventSink sink) { events_ = std::move(sink); }

  // The service table: one handler per row of himm/common/services.h, as the DDS edge calls
  // it after the row's access check. Each is defined beside its behaviour (most forward to
  // the members above, in memory_service.cc).
#define HIMM_SERVICE_HANDLER(Name, ...)                                                 \
  Result<service::Name::Reply> Handle(service::Name, const service::Name::Query& query, \
                                      const CallContext& call);
  HIMM_SERVICES(HIMM_SERVICE_HANDLER)
#undef HIMM_SERVICE_HANDLER

  const ValidationLimits& limits() const { return limits_; }
  // Who may write which episodes; the DDS edge asks it per request.
  const AccessPolicy& access() const { return access_; }

 private:
  // INVALID_ARGUMENT when the observation's camera lies farther than
  // limits.max_map_radius_m from where its episode's first stored observation was taken.
  Status CheckMapRadius(const Observation& obs);
  Store& store_;
  // Fills in the embeddings and boxes the client left out (see SemanticOptions).
  void Enrich(Observation& obs, const DecodedImages& images) const;
  // Whether Enrich embeds the observation's image (it came without a global embedding).
  bool WillEmbedImage(const Observation& obs) const;
  void EmbedRegionLabels(Observation& obs) const;
  // The 3D boxes of obs.regions from `depth` (metres; empty: none) and their masks.
  void ComputeRegionBoxes(Observation& obs, const cv::Mat& depth,
                          const std::vector<cv::Mat>& masks) const;
  // A proposer's regions for a stored observation: embedded and boxed as a robot's are,
  // then stored after the observation's own.
  Status StoreProposedRegions(const ProposalJob& job, std::vector<Region> regions);

  // Tells the sink about a change, stamped now; ForEpisode adds the robot and environment
  // of e.episode_id, from `episode` or else the store.
  void Emit(MemoryEvent e) const;
  void EmitForEpisode(MemoryEvent e, const Episode* episode = nullptr);

  EventSink events_;
  Reasoner* const reasoner_;
  Mapper* const mapper_;
  SemanticIndex* const index_;
  const SpaceEmbedders* const embedders_;
  RegionProposer* const proposer_;
  const SemanticOptions semantic_;
  const ValidationLimits limits_;
  RenderGate render_;  // before episodic_, which draws through it
  EpisodicMemory episodic_;
  SemanticMemory semantic_memory_;
  AccessPolicy access_;
  // Where each episode's first stored observation was taken, as CheckMapRadius needs it.
  Mutex anchors_mu_;
  std::unordered_map<std::string, Eigen::Vector2d> anchors_ HIMM_GUARDED_BY(anchors_mu_);
  const Clock& clock_;
  const int64_t started_ns_;
};

// himm's version string ("0.1.0").
std::string_view Version();

}  // namespace himm::server
