#pragma once

// Episodic memory (HIMM, "Episodic Memory: Visual Reasoning for Episodic Recall"): past views
// recalled by similarity and verified by the reasoner, the episode that saw the target, the
// explore decision I_explore, frontier pruning against the recalled map, and the goal query
// over stored regions. docs/episodic.md walks through the steps.

#include <map>
#include <optional>
#include <string>

#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/validation.h"
#include "himm/server/mapper.h"
#include "himm/server/reasoner.h"
#include "himm/server/render_gate.h"
#include "himm/server/semantic_index.h"
#include "himm/server/semantic_options.h"
#include "himm/server/space_embedders.h"
#include "himm/server/store.h"

namespace himm::server {

// What episodic memory reads. Any pointer may be null; the calls that need it then fail
// with UNIMPLEMENTED.
struct EpisodicParts {
  Mapper* mapper = nullptr;
  SemanticIndex* index = nullptr;
  Reasoner* reasoner = nullptr;
  const SpaceEmbedders* embedders = nullptr;
  // The environments' object instances (kept by `mapper` when it tracks objects), and the
  // time their states are assessed at; without either, evidence carries no instance.
  const MapStore* maps = nullptr;
  const Clock* clock = nullptr;
  // Where the map pictures are drawn; without one, each within the default pixel budget.
  RenderGate* render = nullptr;
};

// Thread-safe: every operation may run on any worker thread. Reads only.
class EpisodicMemory {
 public:
  EpisodicMemory(const EpisodeStore& episodes, const VectorStore& vectors, EpisodicParts parts,
                 const ValidationLimits& limits, const SemanticOptions& options);

  // Similar past views of the environment, verified, the episode that saw the target most,
  // and whether exploring is still needed (I_explore).
  Result<RecallResult> Recall(const RecallQuery& query) const;
  // Frontier pruning against a recall result.
  Result<PruneResult> PruneFrontiers(const PruneQuery& query) const;
  // Embeds each component of the (decomposed) instruction and returns the stored regions
  // that match it, target first, then relative objects, then relative areas.
  Result<GoalQueryResult> QueryRegions(const GoalQuery& query) const;
  // The instruction split into target, relative objects and areas (DecomposeWith).
  Result<Decomposition> Decompose(const std::string& text) const;

 private:
  // What a call may see: everything stored (before_ns 0, object states assessed now), or for
  // a replay what was stored before the replayed step's stamp, assessed then.
  struct Seen {
    uint32_t current_step = 0;
    int64_t before_ns = 0;
  };
  // The stamp of a replayed step, unless the replay sees later: the replay's Seen.
  Result<Seen> ReplaySeen(const std::string& episode_id, std::optional<uint32_t> step,
                          bool sees_later) const;
  // The time object states are assessed at.
  int64_t AssessedAt(const Seen& seen) const;
  // An episode's map as `seen` allows: the live map, or as it was before the time.
  Result<MapSnapshot> MapSeen(const std::string& episode_id, const Seen& seen) const;

  // Recall's steps: the query checked and, when replaying, filled from the stored step; the
  // candidates verified; the recalled episode chosen; I_explore decided.
  Result<RecallQuery> ResolveRecall(const RecallQuery& in, Seen* seen) const;
  Result<std::map<std::string, int>> RecallCandidates(const RecallQuery& q, const Seen& seen,
                                                      RecallResult& out) const;
  Status SelectRecalledEpisode(const RecallQuery& q, const std::map<std::string, int>& verified,
                               const Seen& seen, RecallResult& out) const;
  Status DecideExplore(const RecallQuery& q, RecallResult& out) const;
  // Goal-query evidence, each with the instance it was a sighting of (assessed now), split
  // into what memory trusts (left in `evidence`, at most `k` per component) and what it no
  // longer does (moved to `stale` with the reason).
  Status JudgeEvidence(const Decomposition& d, uint32_t k, const Seen& seen,
                       std::vector<Evidence>& evidence, std::vector<Evidence>& stale) const;
  // QueryRegions without following moved targets (Recall follows them in the episode it
  // recalled).
  Result<GoalQueryResult> JudgedRegions(const GoalQuery& query, const Seen& seen) const;
  // Target evidence whose instance moved (MovedTo): trusted evidence goes to `stale` with the
  // reason (stale evidence gets it added), and the last sighting of the instance it moved to
  // joins `evidence` in its place, once per instance.
  Status FollowMoves(const Seen& seen, std::vector<Evidence>& evidence,
                     std::vector<Evidence>& stale) const;
  // Whether the environment's instances say the object at `target` has been seen absent
  // since it was seen there, and nothing like it is there now: the reason, or empty.
  Result<std::string> TargetSeenAbsent(const std::string& episode_id, const Eigen::Vector3d& target,
                                       const Seen& seen) const;
  const ObjectOptions* object_options() const;
  // `map` as a PNG, through the render gate.
  Result<std::vector<uint8_t>> Png(const OccupancyMap& map, const RenderOptions& options) const;

  const EpisodeStore& episodes_;
  const VectorStore& vectors_;
  Mapper* const mapper_;
  SemanticIndex* const index_;
  Reasoner* const reasoner_;
  const SpaceEmbedders* const embedders_;
  const MapStore* const maps_;
  const Clock* const clock_;
  RenderGate* const render_;
  const ValidationLimits limits_;
  const SemanticOptions options_;
};

}  // namespace himm::server
