#pragma once

// The core of himmd: every service operation on domain types, validated, against the
// store. It knows nothing of DDS; the endpoints in dds_server convert at the edge.

#include <map>
#include <mutex>
#include <string>
#include <unordered_map>

#include "himm/common/clock.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/common/validation.h"
#include "himm/server/decomposition.h"
#include "himm/server/mapper.h"
#include "himm/server/reasoner.h"
#include "himm/server/semantic_index.h"
#include "himm/server/space_embedders.h"
#include "himm/server/store.h"

namespace himm::server {

// What the server adds to an observation the client sent without it.
struct SemanticOptions {
  // A global embedding in image_space when the client sent none. Default: true.
  bool embed_images = true;
  // The space observations' images are embedded into; its provider must embed images
  // (builtin himm-image-v1, or an endpoint with images: true). Default: himm-image-v1.
  std::string image_space = "himm-image-v1";
  // Region embeddings from the label text, standing in for CLIP region embeddings, when the
  // region has none. Default: true.
  bool embed_region_labels = true;
  // Region 3D boxes from depth inside the mask (or 2D box) and the pose. Default: true.
  bool compute_region_boxes = true;
  // The space region labels are embedded into, and goal queries search by default. Its
  // provider must embed text (builtin himm-text-v1 or an endpoint). Default: himm-text-v1.
  std::string region_label_space = "himm-text-v1";
  // Goal-query evidence below this cosine similarity is left out. Default: 0.5 (with
  // himm-text-v1, a label sharing the component's head word scores 0.6 to 1).
  double min_region_similarity = 0.5;
  // The space rules' questions are embedded into for retrieval (MiniLM through an endpoint
  // when configured). Default: himm-text-v1.
  std::string rule_space = "himm-text-v1";
  // A new rule whose text is at least this similar (himm-text-v1 cosine) to a stored rule with
  // the same key and form is merged into it. Default: 0.9.
  double rule_merge_similarity = 0.9;
};

// The parts of himmd the service drives besides the store. Each may be absent.
struct ServiceParts {
  Mapper* mapper = nullptr;                   // told about new observations; serves GetMap
  SemanticIndex* index = nullptr;             // told about writes and deletions; serves searches
  Reasoner* reasoner = nullptr;               // decomposition, recall verification, pruning
  const SpaceEmbedders* embedders = nullptr;  // embeds images, region labels, query parts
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
  // The episode's occupancy map with every observation stored so far.
  Result<MapView> GetMap(const MapQuery& query);
  // Splits an instruction into target object, relative objects and relative areas (with the
  // reasoner when there is one, else the built-in parser).
  Result<Decomposition> Decompose(const std::string& text);
  // Episodic recall: similar past views of the environment, verified, the episode that saw
  // the target most, and whether exploring is still needed (I_explore).
  Result<RecallResult> Recall(const RecallQuery& query);
  // Frontier pruning against a recall result.
  Result<PruneResult> PruneFrontiers(const PruneQuery& query);

  // Semantic memory. Extracts the rules of one ended episode with ground truth, once: a
  // second call returns the first extraction's record and changes nothing.
  Result<ExtractionResult> ExtractRules(const std::string& episode_id);
  // The top-k rules for a question (cosine of question embeddings), counted as retrieved.
  Result<RuleQueryResult> QueryRules(const RuleQuery& query);
  Result<std::vector<Rule>> ListRules(const std::string& category, const std::string& key);
  Result<Rule> GetRule(const std::string& rule_id);
  Result<bool> DeleteRule(const std::string& rule_id);
  // Stores rules from elsewhere (an export); near-duplicates merge as in extraction. Returns
  // how many were added (the rest merged).
  Result<uint32_t> ImportRules(const std::vector<Rule>& rules);
  // Embeds each component of the (decomposed) instruction and returns the stored regions
  // that match it, target first, then relative objects, then relative areas.
  Result<GoalQueryResult> QueryRegions(const GoalQuery& query);

  const ValidationLimits& limits() const { return limits_; }

 private:
  // Recall's steps (episodic.cc): the query checked and, when replaying, filled from the
  // stored step; the candidates verified; the recalled episode chosen; I_explore decided.
  Result<RecallQuery> ResolveRecall(const RecallQuery& in, uint32_t* current_step) const;
  Result<std::map<std::string, int>> RecallCandidates(const RecallQuery& q, uint32_t current_step,
                                                      RecallResult& out);
  Status SelectRecalledEpisode(const RecallQuery& q, const std::map<std::string, int>& verified,
                               RecallResult& out);
  Status DecideExplore(const RecallQuery& q, RecallResult& out);
  // INVALID_ARGUMENT when the observation's camera lies farther than
  // limits.max_map_radius_m from where its episode's first stored observation was taken.
  Status CheckMapRadius(const Observation& obs);
  Store& store_;
  // Fills in the embeddings and boxes the client left out (see SemanticOptions).
  void Enrich(Observation& obs, const DecodedImages& images) const;
  void EmbedRegionLabels(Observation& obs) const;
  // The writes storing `rules` (new rules, or sources merged into near-duplicates).
  Result<std::vector<RuleWrite>> RuleWrites(std::vector<Rule> rules, uint32_t* added,
                                            uint32_t* merged);
  std::mutex rules_mu_;  // one extraction or import at a time: merging reads then writes
  Status ValidateQueryText(const std::string& text) const;

  Mapper* const mapper_;
  SemanticIndex* const index_;
  Reasoner* const reasoner_;
  const SpaceEmbedders* const embedders_;
  const SemanticOptions semantic_;
  const ValidationLimits limits_;
  // Where each episode's first stored observation was taken, as CheckMapRadius needs it.
  std::mutex anchors_mu_;
  std::unordered_map<std::string, Eigen::Vector2d> anchors_;  // GUARDED_BY(anchors_mu_)
  const Clock& clock_;
  const int64_t started_ns_;
};

// himm's version string ("0.1.0").
std::string_view Version();

}  // namespace himm::server
