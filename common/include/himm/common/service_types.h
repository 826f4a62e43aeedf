#pragma once

// Results and queries of the himm services, shared by the server core and the client
// library.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/labels.h"
#include "himm/common/types.h"
#include "himm/common/wire_fields.h"

namespace himm {

struct BeginResult {
  std::string episode_id;
  bool duplicate = false;

  bool operator==(const BeginResult&) const = default;
};

struct IngestResult {
  int64_t observation_id = 0;
  bool duplicate = false;

  bool operator==(const IngestResult&) const = default;
};

// Closing an episode.
struct EndEpisodeQuery {
  std::string episode_id;
  Outcome outcome;
  int64_t end_ns = 0;  // 0 = now

  bool operator==(const EndEpisodeQuery&) const = default;
};

// One stored step of an episode.
struct ObservationQuery {
  std::string episode_id;
  uint32_t step = 0;
  bool include_images = false;  // false leaves rgb, depth and region masks empty
  bool at_or_after = false;     // the first stored step >= step (a cursor over the steps)

  bool operator==(const ObservationQuery&) const = default;
};

struct EpisodeFilter {
  std::string environment_id;  // empty = any
  std::string robot_id;        // empty = any
  std::optional<Split> split;
  int64_t started_after_ns = 0;   // 0 = unbounded
  int64_t started_before_ns = 0;  // 0 = unbounded
  uint32_t page_size = 100;       // at most 1000; a page ends early past 16 MiB of episode text
  std::string page_token;         // from EpisodePage::next_page_token

  bool operator==(const EpisodeFilter&) const = default;
};

struct EpisodePage {
  std::vector<Episode> episodes;
  std::string next_page_token;  // empty on the last page

  bool operator==(const EpisodePage&) const = default;
};

// What GetMap returns besides the map's geometry and frontiers.
struct MapRequest {
  bool include_grid = false;  // cells and explored mask
  bool include_png = false;
  int pixels_per_cell = 4;      // of the PNG, 1..kMaxPixelsPerCell (larger asks get the most)
  bool draw_frontiers = true;   // on the PNG
  std::vector<Pose> highlight;  // drawn in red on the PNG
  std::vector<MapMark> marks;   // drawn and named on the PNG

  bool operator==(const MapRequest&) const = default;
};
inline constexpr int kMaxPixelsPerCell = 32;

struct MapQuery {
  std::string episode_id;
  MapRequest options;

  bool operator==(const MapQuery&) const = default;
};

// An episode's occupancy exploration map as the server holds it.
struct MapView {
  double cell_size = 0;
  Eigen::Vector2d origin = Eigen::Vector2d::Zero();  // world x, y of cell (0, 0)'s corner
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> cells;  // row-major from the lowest y: 0 unknown, 1 free, 2 occupied
  std::vector<uint8_t> explored;
  std::vector<Frontier> frontiers;  // centroid = point (the wire carries the point only)
  uint32_t observations = 0;        // observations integrated
  std::vector<uint8_t> png;
  // What the PNG was drawn at: pixels_per_cell as asked, or less past limits.max_render_pixels.
  double png_pixels_per_cell = 0;

  bool operator==(const MapView&) const = default;
};

// What himmd reports about itself (ServerStatus).
// An online backup (BackupDatabase): a consistent copy of the database made while robots
// write, in a new file on himmd's host.
struct BackupResult {
  std::string path;
  uint64_t bytes = 0;
  uint64_t episodes = 0;      // in the copy
  uint64_t observations = 0;  // in the copy
  double seconds = 0;
  std::string integrity;  // PRAGMA integrity_check of the copy: "ok"

  bool operator==(const BackupResult&) const = default;
};

struct ServerInfo {
  std::string version;
  double uptime_s = 0;
  uint64_t episodes = 0;
  uint64_t open_episodes = 0;
  uint64_t observations = 0;
  uint64_t database_bytes = 0;  // main file plus WAL
  uint32_t schema_version = 0;
  // Work waiting inside himmd: "requests" (the worker pool), "store_writes", "map_updates",
  // "index_pending" (vectors searched exactly until their graph has them). Capacity 0 =
  // unbounded.
  struct Queue {
    std::string name;
    uint32_t depth = 0;
    uint32_t capacity = 0;

    bool operator==(const Queue&) const = default;
  };
  std::vector<Queue> queues;
  std::string integrity;  // PRAGMA integrity_check, when asked

  bool operator==(const ServerInfo&) const = default;
};

// An object instance of an environment: regions of its episodes associated into one object
// (server/episodic/include/himm/server/object_tracker.h says how), with what its sightings and
// absences sum to.
struct ObjectInstance {
  int64_t id = 0;  // 0 until stored
  std::string environment_id;
  std::string label;                    // the category ("armchair")
  std::vector<std::string> attributes;  // sorted, e.g. {"red"}: what most sightings read
  AttributeVotes attribute_votes;       // what the sightings read (not sent in replies)
  Box3D box;                            // where it was last seen
  int64_t last_region_id = 0;           // the region of its last sighting
  Embedding embedding;                  // of its last sighting's region, if it had one
  int64_t first_seen_ns = 0;
  int64_t last_seen_ns = 0;
  int64_t last_absent_ns = 0;  // 0: never seen absent
  uint32_t sightings = 0;
  uint32_t absences = 0;  // since it was last seen
  // Views since it was last seen that showed its place clearly and did not detect it there
  // (object_tracker.h), and the last of them; not sent in replies.
  uint32_t misses = 0;
  int64_t last_missed_ns = 0;

  bool operator==(const ObjectInstance&) const = default;
};

// An object instance as himmd assessed it at a time (ListObjects, GetObject).
struct ObjectReport {
  ObjectInstance instance;
  ObjectState state = ObjectState::kUncertain;
  double confidence = 0;
  int64_t state_since_ns = 0;  // seen (present), seen absent (absent), last seen (uncertain)

  bool operator==(const ObjectReport&) const = default;
};

// Which object instances to list: an environment's, by category (attributes may come first:
// "red sofa") and state; empty = any.
struct ObjectFilter {
  std::string environment_id;
  std::string label;
  std::optional<ObjectState> state;

  bool operator==(const ObjectFilter&) const = default;
};

struct ObjectList {
  int64_t assessed_ns = 0;  // the time the states are for
  std::vector<ObjectReport> objects;

  bool operator==(const ObjectList&) const = default;
};

struct ObjectQuery {
  int64_t object_id = 0;
  bool include_png = false;  // the map of its latest evidence's episode with the history drawn

  bool operator==(const ObjectQuery&) const = default;
};

// A sighting of an object instance (a region of a stored view) or an absence (a view that
// showed its place empty).
struct ObjectEvent {
  bool absent = false;
  std::string episode_id;
  uint32_t step = 0;
  int64_t stamp_ns = 0;
  Pose pose;  // the camera's
  Box3D box;  // a sighting's region; zero for an absence

  bool operator==(const ObjectEvent&) const = default;
};

struct ObjectHistory {
  int64_t assessed_ns = 0;
  ObjectReport object;
  std::vector<ObjectEvent> events;  // oldest first
  std::string map_episode_id;       // whose map the PNG is
  std::vector<uint8_t> png;

  bool operator==(const ObjectHistory&) const = default;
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

  bool operator==(const RegionRecord&) const = default;
};

// An instruction or question split into what the robot must find (HIMM, "Semantic and
// Physical Space").
struct Decomposition {
  std::string target_object;
  std::vector<std::string> relative_objects;
  std::vector<std::string> relative_areas;
  std::vector<std::string> attributes;  // of the target: "white", "wooden"

  bool operator==(const Decomposition&) const = default;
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

  bool operator==(const GoalQuery&) const = default;
};

struct Evidence {
  EvidenceTier tier = EvidenceTier::kTarget;
  std::string query;     // the component it answers: "fridge", "kitchen"
  float similarity = 0;  // cosine of the component and the region embedding
  RegionRecord region;
  // The object instance the region was a sighting of, as assessed at the query's time; none
  // when the server keeps no instances or has not associated the region yet.
  std::optional<ObjectReport> object;
  // Why memory no longer trusts this evidence (empty: it does): the instance was seen absent
  // since, it is another instance than the one asked for (other attributes), or its last
  // sighting is too old to be sure of.
  std::string stale_reason;

  bool operator==(const Evidence&) const = default;
};

struct GoalQueryResult {
  Decomposition decomposition;
  std::string space;
  std::vector<Evidence> evidence;  // target first, then relative objects, then areas
  // Matches memory no longer trusts (instances seen absent since, other instances), each with
  // its stale_reason: not in `evidence`.
  std::vector<Evidence> stale;

  bool operator==(const GoalQueryResult&) const = default;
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
  // of `episode_id` (what `himmctl recall --episode E --step S` does). A replay recalls from
  // what was stored before the step's stamp, as the robot could then (views, regions, object
  // instances, maps), unless `replay_sees_later`.
  std::optional<uint32_t> replay_step;
  bool replay_sees_later = false;

  bool operator==(const RecallQuery&) const = default;
};

struct RecallCandidate {
  int64_t observation_id = 0;
  std::string episode_id;
  uint32_t step = 0;
  Pose pose;
  float similarity = 0;   // of the global image embeddings
  bool verified = false;  // taken near the current view (the reasoner's verdict)
  std::string reason;

  bool operator==(const RecallCandidate&) const = default;
};

struct RecallResult {
  Decomposition decomposition;
  std::vector<RecallCandidate> candidates;  // most similar first
  std::string selected_episode_id;          // empty when nothing was verified
  std::vector<Evidence> evidence;           // target evidence in the selected episode
  bool explore = true;                      // I_explore
  std::string explore_reason;
  std::optional<Eigen::Vector3d> target;  // where the selected episode saw the target
  // The instance memory takes for the target: at `target` when there is one; otherwise the
  // one of the best stale evidence (last seen then, seen absent since). None: no instance
  // known.
  std::optional<ObjectReport> target_object;
  std::vector<Evidence> stale;   // target evidence of the verified episodes memory distrusts
  std::vector<uint8_t> map_png;  // when asked

  bool operator==(const RecallResult&) const = default;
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
  // Replay: prune on the episode's map as it was at this stored step (its observations up to
  // the step), the recalled episode's map and the object instances as they were before the
  // step's stamp unless `replay_sees_later`.
  std::optional<uint32_t> replay_step;
  bool replay_sees_later = false;

  bool operator==(const PruneQuery&) const = default;
};

struct PruneResult {
  std::vector<Frontier> kept;
  std::vector<Frontier> pruned;
  std::string reason;
  std::optional<Eigen::Vector3d> goal;  // navigate here (I_explore = 0)
  std::vector<uint8_t> current_png;     // when asked
  std::vector<uint8_t> recalled_png;

  bool operator==(const PruneResult&) const = default;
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

  bool operator==(const RuleSource&) const = default;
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

  bool operator==(const Rule&) const = default;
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

  bool operator==(const ExtractionRecord&) const = default;
};

struct ExtractionResult {
  ExtractionRecord record;
  bool already_extracted = false;  // nothing done: the record is the earlier extraction's
  std::vector<Rule> added;
  std::vector<Rule> merged;  // the stored rules that got this episode as a source

  bool operator==(const ExtractionResult&) const = default;
};

// The episodes rule extraction over many runs through (the action /himm/distill_rules):
// `episode_ids` exactly, or else the ended episodes of `split` (and `environment_id`).
struct DistillGoal {
  Split split = Split::kTrain;
  std::string environment_id{};  // empty = any
  std::vector<std::string> episode_ids{};

  bool operator==(const DistillGoal&) const = default;
};

// What rule extraction over many episodes did with one; a failure does not stop the others.
struct EpisodeExtraction {
  std::string episode_id{};
  Status status{};
  bool already_extracted = false;
  ExtractionRecord record{};
  uint32_t added = 0;
  uint32_t merged = 0;

  bool operator==(const EpisodeExtraction&) const = default;
};

// Episodes extracted, skipped (extracted before), failed, and the rules they added and
// merged into near-duplicates.
struct ExtractionTally {
  uint32_t extracted = 0;
  uint32_t skipped = 0;
  uint32_t failed = 0;
  uint32_t added = 0;
  uint32_t merged = 0;

  void Count(const EpisodeExtraction& e) {
    if (!e.status.ok()) {
      ++failed;
    } else {
      ++(e.already_extracted ? skipped : extracted);
    }
    added += e.added;
    merged += e.merged;
  }
  bool operator==(const ExtractionTally&) const = default;
};

// After each episode of a DistillGoal.
struct DistillProgress {
  uint32_t done = 0;
  uint32_t total = 0;
  EpisodeExtraction last{};
  ExtractionTally tally{};

  bool operator==(const DistillProgress&) const = default;
};

struct DistillResult {
  std::vector<EpisodeExtraction> episodes{};  // in the order they ran
  ExtractionTally tally{};
  bool canceled = false;  // stopped before the last episode; the finished ones stay

  bool operator==(const DistillResult&) const = default;
};

// After each batch of a rule-set import (the action /himm/import_rule_set), and at its end.
struct ImportProgress {
  uint32_t done = 0;  // rules stored or merged
  uint32_t total = 0;
  uint32_t added = 0;
  uint32_t merged = 0;
  bool canceled = false;  // at the end: stopped before the last batch; the stored ones stay

  bool operator==(const ImportProgress&) const = default;
};

struct RuleQuery {
  std::string question;
  Embedding question_embedding;  // optional, in the server's rule space
  uint32_t k = 5;
  std::string category;  // empty = any
  // An operator's look (himmctl rules query): the rules returned are not counted as
  // retrieved, so reading changes nothing stored.
  bool inspect_only = false;

  bool operator==(const RuleQuery&) const = default;
};

// Which rules ListRules returns.
struct RuleFilter {
  std::string category;  // empty = any
  std::string key;       // empty = any

  bool operator==(const RuleFilter&) const = default;
};

struct ImportResult {
  uint32_t added = 0;
  uint32_t merged = 0;  // into near-duplicates already stored

  bool operator==(const ImportResult&) const = default;
};

struct ScoredRule {
  Rule rule;
  float similarity = 0;  // of the question embeddings

  bool operator==(const ScoredRule&) const = default;
};

struct RuleQueryResult {
  std::vector<ScoredRule> rules;  // most similar first
  std::string prompt;             // the rules as a system-prompt block

  bool operator==(const RuleQueryResult&) const = default;
};

struct StoredObservation {
  int64_t observation_id = 0;
  Observation observation;

  bool operator==(const StoredObservation&) const = default;
};

// One committed change to the memory, as himmd publishes it on /himm/events
// (docs/protocol.md, "Change events").
struct MemoryEvent {
  static constexpr size_t kMaxRuleIds = 64;  // rules named per event; `count` has them all

  uint64_t sequence = 0;        // 1, 2, ... within one himmd run, without gaps
  int64_t server_start_ns = 0;  // the run: sequences restart with it
  int64_t stamp_ns = 0;         // UNIX ns of the commit
  EventKind kind = EventKind::kEpisodeBegun;
  std::string episode_id{};  // the episode, or the one rules were extracted from
  std::string environment_id{};
  std::string robot_id{};
  std::vector<std::string> rule_ids{};  // rules added, or the rule deleted
  uint32_t count = 0;                   // observations deleted; rules added

  bool operator==(const MemoryEvent&) const = default;
};

// The fields of the structs a service carries flat in its messages (himm/common/services.h),
// each by the name its message member has.
HIMM_WIRE_FIELDS(BeginResult, episode_id, duplicate)
HIMM_WIRE_FIELDS(IngestResult, observation_id, duplicate)
HIMM_WIRE_FIELDS(EndEpisodeQuery, episode_id, outcome, end_ns)
HIMM_WIRE_FIELDS(ObservationQuery, episode_id, step, include_images, at_or_after)
HIMM_WIRE_FIELDS(StoredObservation, observation_id, observation)
HIMM_WIRE_FIELDS(EpisodeFilter, environment_id, robot_id, split, started_after_ns,
                 started_before_ns, page_size, page_token)
HIMM_WIRE_FIELDS(EpisodePage, episodes, next_page_token)
HIMM_WIRE_FIELDS(BackupResult, path, bytes, episodes, observations, seconds, integrity)
HIMM_WIRE_FIELDS(ServerInfo::Queue, name, depth, capacity)
HIMM_WIRE_FIELDS(ServerInfo, version, uptime_s, episodes, open_episodes, observations,
                 database_bytes, schema_version, queues, integrity)
HIMM_WIRE_FIELDS(ObjectFilter, environment_id, label, state)
HIMM_WIRE_FIELDS(ObjectList, assessed_ns, objects)
HIMM_WIRE_FIELDS(ObjectQuery, object_id, include_png)
HIMM_WIRE_FIELDS(ObjectHistory, assessed_ns, object, events, map_episode_id, png)
HIMM_WIRE_FIELDS(GoalQuery, text, decomposition, environment_id, episode_ids, excluded_episode_id,
                 k, space)
HIMM_WIRE_FIELDS(GoalQueryResult, decomposition, space, evidence, stale)
HIMM_WIRE_FIELDS(RecallQuery, environment_id, episode_id, rgb, global_embedding, pose, instruction,
                 decomposition, k, evidence_k, render_map, replay_step, replay_sees_later)
HIMM_WIRE_FIELDS(RecallResult, decomposition, candidates, selected_episode_id, evidence, explore,
                 explore_reason, target, target_object, stale, map_png)
HIMM_WIRE_FIELDS(PruneQuery, episode_id, frontiers, instruction, explore, recalled_episode_id,
                 recalled_poses, target, render, replay_step, replay_sees_later)
HIMM_WIRE_FIELDS(PruneResult, kept, pruned, reason, goal, current_png, recalled_png)
HIMM_WIRE_FIELDS(ExtractionResult, record, already_extracted, added, merged)
HIMM_WIRE_FIELDS(RuleQuery, question, question_embedding, k, category, inspect_only)
HIMM_WIRE_FIELDS(RuleFilter, category, key)
HIMM_WIRE_FIELDS(ImportResult, added, merged)

}  // namespace himm
