#pragma once

// Results and queries of the himm services, shared by the server core and the client
// library.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/occupancy_map.h"
#include "himm/common/types.h"

namespace himm {

struct BeginResult {
  std::string episode_id;
  bool duplicate = false;
};

struct IngestResult {
  int64_t observation_id = 0;
  bool duplicate = false;
};

struct EpisodeFilter {
  std::string environment_id;  // empty = any
  std::string robot_id;        // empty = any
  std::optional<Split> split;
  int64_t started_after_ns = 0;   // 0 = unbounded
  int64_t started_before_ns = 0;  // 0 = unbounded
  uint32_t page_size = 100;
  std::string page_token;  // from EpisodePage::next_page_token
};

struct EpisodePage {
  std::vector<Episode> episodes;
  std::string next_page_token;  // empty on the last page
};

// An episode's map as persisted: the OccupancyMap record and how far it got.
struct StoredMap {
  std::vector<uint8_t> state;       // OccupancyMap::Serialize()
  int64_t last_observation_id = 0;  // observations with larger ids are not in it yet
  uint32_t observations = 0;
};

// What map building needs of an observation.
struct MapInput {
  int64_t observation_id = 0;
  Pose pose;
  Intrinsics intrinsics;
  Image depth;
};

// The two kinds of vectors the semantic space indexes: an observation's global embedding
// (id = observation rowid) and a region's embedding (id = region rowid).
enum class VectorKind { kGlobal, kRegion };

// A stored vector with what searches filter on.
struct VectorRow {
  int64_t id = 0;
  std::string space;
  std::string environment_id;
  std::string episode_id;
  int64_t stamp_ns = 0;
  std::vector<float> values;
};

// A stored region with where it was seen: what a goal query returns as evidence.
struct RegionRecord {
  int64_t region_id = 0;
  int64_t observation_id = 0;
  std::string episode_id;
  std::string environment_id;
  uint32_t step = 0;
  int64_t stamp_ns = 0;
  Pose pose;
  std::string label;
  float score = 0;  // detection confidence
  Box2D box;
  std::optional<Box3D> box_3d;
};

// An instruction or question split into what the robot must find (HIMM, "Semantic and
// Physical Space").
struct Decomposition {
  std::string target_object;
  std::vector<std::string> relative_objects;
  std::vector<std::string> relative_areas;
  std::vector<std::string> attributes;  // of the target: "white", "wooden"
};

// Goal-query evidence comes in three tiers, ranked in this order.
enum class EvidenceTier { kTarget, kRelativeObject, kRelativeArea };
inline std::string_view ToString(EvidenceTier t) {
  switch (t) {
    case EvidenceTier::kTarget:
      return "target";
    case EvidenceTier::kRelativeObject:
      return "relative_object";
    case EvidenceTier::kRelativeArea:
      return "relative_area";
  }
  return "target";
}

// Where in memory the parts of an instruction were seen.
struct GoalQuery {
  std::string text;                            // instruction or question
  std::optional<Decomposition> decomposition;  // used instead of decomposing `text`
  std::string environment_id;                  // empty = every environment
  std::vector<std::string> episode_ids;        // empty = every episode
  std::string excluded_episode_id;             // empty = none
  uint32_t k = 5;                              // evidence per component
  std::string space;                           // region space; empty = the server's default
};

struct Evidence {
  EvidenceTier tier = EvidenceTier::kTarget;
  std::string query;     // the component it answers: "fridge", "kitchen"
  float similarity = 0;  // cosine of the component and the region embedding
  RegionRecord region;
};

struct GoalQueryResult {
  Decomposition decomposition;
  std::string space;
  std::vector<Evidence> evidence;  // target first, then relative objects, then areas
};

// Episodic recall (HIMM, "Episodic Memory"): what a robot sees now, where, and what it must
// find; or a stored step to replay recall for.
struct RecallQuery {
  std::string environment_id;  // required unless replaying a stored step
  std::string episode_id;      // the current episode: never recalled from
  Image rgb;                   // the current view (JPEG/PNG); or send global_embedding
  Embedding global_embedding;  // in the server's image space
  std::optional<Pose> pose;    // the current camera pose, when known
  std::string instruction;     // decomposed unless `decomposition` is given
  std::optional<Decomposition> decomposition;
  uint32_t k = 10;          // candidates recalled (top-K)
  uint32_t evidence_k = 5;  // target evidence asked per component
  bool render_map = false;  // the selected episode's map with the evidence poses
  // Replay: take the view, pose, episode, environment and instruction from this stored step
  // of `episode_id` (what `himmctl recall --episode E --step S` does).
  std::optional<uint32_t> replay_step;
};

struct RecallCandidate {
  int64_t observation_id = 0;
  std::string episode_id;
  uint32_t step = 0;
  Pose pose;
  float similarity = 0;   // of the global image embeddings
  bool verified = false;  // taken near the current view (the reasoner's verdict)
  std::string reason;
};

struct RecallResult {
  Decomposition decomposition;
  std::vector<RecallCandidate> candidates;  // most similar first
  std::string selected_episode_id;          // empty when nothing was verified
  std::vector<Evidence> evidence;           // target evidence in the selected episode
  bool explore = true;                      // I_explore
  std::string explore_reason;
  std::optional<Eigen::Vector3d> target;  // where the selected episode saw the target
  std::vector<uint8_t> map_png;           // when asked
};

// Frontier pruning: the current episode's frontiers (the server's, or the client's) judged
// against a recall result.
struct PruneQuery {
  std::string episode_id;           // the current episode; the server has its map
  std::vector<Frontier> frontiers;  // empty = the server's map's frontiers
  std::string instruction;
  bool explore = true;                    // I_explore from recall
  std::string recalled_episode_id;        // empty = nothing recalled
  std::vector<Pose> recalled_poses;       // T^r: the recalled target evidence poses
  std::optional<Eigen::Vector3d> target;  // the recalled target, the goal when I_explore = 0
  bool render = false;                    // return the two rendered maps
};

struct PruneResult {
  std::vector<Frontier> kept;
  std::vector<Frontier> pruned;
  std::string reason;
  std::optional<Eigen::Vector3d> goal;  // navigate here (I_explore = 0)
  std::vector<uint8_t> current_png;     // when asked
  std::vector<uint8_t> recalled_png;
};

// Semantic memory (HIMM, "Program-Style Enhanced Rule Extraction"): a rule keyed to one
// variable or function of the agent's pseudocode P, in one of three canonical forms.
enum class RuleForm { kIfThen, kSituationSuggestion, kProblemSolution };
inline std::string_view ToString(RuleForm f) {
  switch (f) {
    case RuleForm::kIfThen:
      return "if_then";
    case RuleForm::kSituationSuggestion:
      return "situation_suggestion";
    case RuleForm::kProblemSolution:
      return "problem_solution";
  }
  return "if_then";
}

// Accepts the names ToString gives; INVALID_ARGUMENT naming them otherwise.
inline Result<RuleForm> ParseRuleForm(std::string_view s) {
  for (RuleForm f :
       {RuleForm::kIfThen, RuleForm::kSituationSuggestion, RuleForm::kProblemSolution}) {
    if (s == ToString(f)) return f;
  }
  return Status::InvalidArgument("rule form '" + std::string(s) +
                                 "' is not if_then, situation_suggestion or problem_solution");
}

// Where a rule came from: an episode and the deviation steps it explains.
struct RuleSource {
  std::string episode_id;
  std::vector<uint32_t> steps;
};

struct Rule {
  std::string rule_id;  // stable: derived from key, form and text
  std::string key;      // the variable or function of P ("select_frontier")
  RuleForm form = RuleForm::kIfThen;
  std::string when;      // condition (if), situation or problem
  std::string then;      // action (then), suggestion or solution
  std::string category;  // of the question it came from ("object localization")
  std::string question;
  Embedding question_embedding;
  std::vector<RuleSource> sources;
  uint32_t support = 1;    // episodes it was extracted from
  uint32_t retrieved = 0;  // times a query returned it
  int64_t created_ns = 0, updated_ns = 0;
};

// "IF ... THEN ...", "SITUATION: ... SUGGESTION: ...", "PROBLEM: ... SOLUTION: ...".
inline std::string RuleText(const Rule& r) {
  switch (r.form) {
    case RuleForm::kIfThen:
      return "IF " + r.when + " THEN " + r.then;
    case RuleForm::kSituationSuggestion:
      return "SITUATION: " + r.when + ". SUGGESTION: " + r.then + ".";
    case RuleForm::kProblemSolution:
      return "PROBLEM: " + r.when + ". SOLUTION: " + r.then + ".";
  }
  return r.when + " -> " + r.then;
}

// What rule extraction did with one episode.
struct ExtractionRecord {
  std::string episode_id;
  std::string extractor;  // "builtin" or "remote"
  double threshold = 0;   // the S chosen
  std::string outcome;    // in_range | fewer | nearest
  std::vector<uint32_t> deviations;
  std::string pseudocode;  // P the rules are keyed to
  uint32_t rules_added = 0;
  uint32_t rules_merged = 0;
  int64_t extracted_ns = 0;
};

// One change of an extraction: a new rule, or a new source of an existing (near-duplicate)
// rule.
struct RuleWrite {
  Rule rule;  // new: the whole rule; merge: rule_id and the source
  bool merge = false;
};

struct ExtractionResult {
  ExtractionRecord record;
  bool already_extracted = false;  // nothing done: the record is the earlier extraction's
  std::vector<Rule> added;
  std::vector<Rule> merged;  // the stored rules that got this episode as a source
};

struct RuleQuery {
  std::string question;
  Embedding question_embedding;  // optional, in the server's rule space
  uint32_t k = 5;
  std::string category;  // empty = any
};

struct ScoredRule {
  Rule rule;
  float similarity = 0;  // of the question embeddings
};

struct RuleQueryResult {
  std::vector<ScoredRule> rules;  // most similar first
  std::string prompt;             // the rules as a system-prompt block
};

struct StoredObservation {
  int64_t observation_id = 0;
  Observation observation;
};

}  // namespace himm
