#pragma once

// The reasoner: the decisions HIMM leaves to a multimodal LLM. Two backends implement them:
// the built-in one with explicit, documented geometric and similarity rules (offline,
// deterministic, the default), and a client of an OpenAI-compatible chat-completions endpoint
// (remote_reasoner.h). A router picks the backend per decision and what happens when the
// remote one fails.

#include <memory>
#include <string>
#include <vector>

#include "himm/common/health.h"
#include "himm/common/occupancy_map.h"
#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/common/validation.h"
#include "himm/server/semantic_memory.h"

namespace himm::server {

// One camera view as the reasoner sees it.
struct View {
  Image rgb;  // JPEG or PNG
  Pose pose;
  bool pose_known = true;
  std::string episode_id;
  uint32_t step = 0;
};

struct PlaceVerdict {
  bool same_place = false;
  std::string reason;
};

// What the explore decision (I_explore) is made on: the instruction and what the chosen
// past episode holds of it.
struct ExploreInput {
  std::string instruction;
  Decomposition decomposition;
  std::string recalled_episode_id;     // empty when no episode was recalled
  std::vector<Evidence> evidence;      // of the recalled episode, ranked
  std::vector<Evidence> stale;         // target evidence memory distrusts, with the reasons
  std::vector<Image> evidence_images;  // views of the first evidence entries, in order
};

struct ExploreDecision {
  bool explore = true;  // I_explore
  std::string reason;
};

// What frontier pruning is decided on: the current map with its frontiers, the recalled
// episode's map with the recalled poses, both rendered for a model to look at.
struct FrontierInput {
  std::string instruction;
  bool explore = true;  // I_explore from recall, or true when memory has seen the target gone
  // Why exploring although recall said not to (the target was seen absent since); or empty.
  std::string target_gone;
  const OccupancyMap* current = nullptr;
  std::vector<Frontier> frontiers;         // to choose from (the map's, or the client's)
  const OccupancyMap* recalled = nullptr;  // may be null: no recalled map
  std::vector<Pose> recalled_poses;        // T^r: poses of the recalled target evidence
  std::vector<uint8_t> current_png;        // rendered current map, numbered frontiers
  std::vector<uint8_t> recalled_png;       // rendered recalled map, recalled poses
};

struct FrontierChoice {
  std::vector<uint32_t> keep;  // frontier ids
  std::string reason;
};

class Reasoner {
 public:
  virtual ~Reasoner() = default;
  // "builtin", "remote" or "router".
  virtual std::string_view name() const = 0;
  // How the backend is doing, for /diagnostics (MemoryService::Diagnose).
  virtual void Report(ComponentHealth& h) const { h.Add("backend", std::string(name())); }
  // Whether the decision ("verify_place", "decide_explore", "choose_frontiers",
  // "extract_rules") looks at images, so that callers read and render them only then.
  virtual bool SeesImages(std::string_view decision) const = 0;
  virtual Result<Decomposition> Decompose(const std::string& instruction) = 0;
  // Whether `recalled` was taken near where `current` is (the same place seen again).
  virtual Result<PlaceVerdict> VerifyPlace(const View& current, const View& recalled,
                                           float similarity) = 0;
  virtual Result<ExploreDecision> DecideExplore(const ExploreInput& input) = 0;
  virtual Result<FrontierChoice> ChooseFrontiers(const FrontierInput& input) = 0;
  // P for a training episode: the built-in backend gives the agent library's own workflow;
  // a model writes it from the episode's reasoning log.
  virtual Result<Workflow> WritePseudocode(const ExtractionInput& input) = 0;
  // Rules from a training episode's deviations, ground truth, reasoning log and P
  // (input.workflow); each keyed to one of P's names.
  virtual Result<std::vector<RuleDraft>> ExtractRules(const ExtractionInput& input) = 0;
};

// The rules of the built-in reasoner and their thresholds.
struct BuiltinReasonerOptions {
  // VerifyPlace: a recalled view is the same place when the cosine similarity of the two
  // global image embeddings is at least verify_min_similarity and the cameras stood within
  // verify_max_distance of each other (horizontal, environment frame; episodes of one
  // environment share its frame). Defaults: 0.8 and 2.5 m.
  double verify_min_similarity = 0.8;
  double verify_max_distance = 2.5;
  // DecideExplore: no exploration is needed when the recalled episode holds target evidence
  // at least this similar with a 3D box to go to. Default: 0.8.
  double explore_min_similarity = 0.8;
  // ... of an object instance seen in at least this many views (evidence without an instance
  // is judged by similarity alone). A detector's false detection or mislabel is seldom
  // repeated at the same place, where a real object is usually seen in view after view; a
  // robot that passed an object and detected it once explores for it. Default: 2
  // (docs/results.md measures 1 and 2).
  uint32_t explore_min_sightings = 2;
  // ChooseFrontiers with I_explore = 1: a frontier leads to unexplored space unless the
  // recalled map has explored at least this share of the cells within frontier_radius of
  // it. Default: 0.5.
  double explored_share = 0.5;
  // Radius around a frontier looked at in the recalled map, metres. Default: 1.0.
  double frontier_radius = 1.0;
  // ChooseFrontiers with I_explore = 0: the paper's distance rule d(f, T^r) against d_min,
  // in metres. Default: 1.5.
  double d_min = 1.5;
  // "beyond": keep f with d(f, T^r) > d_min, as the paper writes it; "within": keep f with
  // d(f, T^r) <= d_min. Default: beyond (see docs/episodic.md).
  std::string frontier_rule = "beyond";
};

std::unique_ptr<Reasoner> MakeBuiltinReasoner(BuiltinReasonerOptions options);

// Splits an instruction into target object, relative objects and relative areas: with
// `reasoner` when there is one, else the built-in parser. INVALID_ARGUMENT for text that is
// blank or over limits.max_text_bytes.
Result<Decomposition> DecomposeWith(Reasoner* reasoner, const std::string& text,
                                    const ValidationLimits& limits);

// d(f, T^r): the horizontal distance from `point` to the nearest of `poses`; infinity for none.
double DistanceToPoses(const Eigen::Vector2d& point, const std::vector<Pose>& poses);

}  // namespace himm::server
