#pragma once

// One simulated episode end to end: the house as it is at that point of its history (objects
// moved between episodes), the task, a robot at a random start, the agent against himmd, and
// the scores. Deterministic for a given plan, given what the memory service returns.

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "himm/agent/agent.h"
#include "himm/client/client.h"
#include "himm/sim/tasks.h"

namespace himm::sim {

// The default chance that a movable object moves between two episodes of a house.
inline constexpr double kMoveProbability = 0.2;
// Simulated time between the starts of two episodes of a house: longer than any episode (a
// frame every half second: 7200 frames), so that a house's history is in time order whichever
// robot process runs which episode.
inline constexpr int64_t kEpisodeSpacingNs = 3600LL * 1000000000;

struct EpisodePlan {
  std::string house_id;  // "train-00", "test-01"
  uint64_t house_seed = 0;
  int episode = 0;  // position in the house's history: objects have moved `episode` times
  TaskKind kind = TaskKind::kEqa;
  Split split = Split::kTest;
  std::string robot_id;
  uint64_t seed = 0;  // task, start and sensor noise
  int goat_subtasks = 3;
  double move_probability = kMoveProbability;  // at each move before `episode`
  // Another run of the same plan (the same house, tasks and start) by a robot after the
  // first: 0 for the first, n > 0 appends "-r<n>" to the episode ids.
  int repeat = 0;
  // The robot's clock at the episode's first frame (UNIX ns; 0: the wall clock when it starts).
  int64_t start_ns = 0;
  // The rules as a trial in a house held out of their training sees them
  // (agent::AgentOptions::rule_support); empty: as stored.
  std::map<std::string, uint32_t> rule_support;
};

nlohmann::json ToJson(const EpisodePlan& p);
Result<EpisodePlan> PlanFromJson(const nlohmann::json& j);

// The house of a plan as it stands at the plan's episode: each movable object moved with
// `move_probability` between every two episodes before it.
House HouseAt(const std::string& id, uint64_t seed, int episode,
              double move_probability = kMoveProbability);

// One subtask's record: what was asked, what the agent did, how it scored.
struct SubtaskReport {
  EpisodePlan plan;
  std::string episode_id;
  int subtask = 0;
  SimTask task;
  std::string answer;
  bool stopped = false;
  TaskScore score;
  uint32_t steps = 0;
  int recalls = 0, prunes = 0;
  bool recall_goal = false, recall_stale = false;
  // What stood at each recalled goal, from the house's truth (RecallTruth).
  std::vector<std::string> recall_truth;
  std::vector<Eigen::Vector2d> recall_goals;  // where memory sent the robot, beside its truth
  int rules = 0;
  std::vector<std::string> rules_decided;  // agent::TaskResult::rules_decided
  std::vector<std::string> moved;          // objects moved before this episode
  std::vector<agent::StepRecord> log;      // the agent's decisions (not in the JSON record)
};

// What the house held at a goal memory recalled for `task`, within kRecallTruthRadius of it:
// "there" (a target of the task), "moved" (no target now, but one stood there at an earlier
// episode of the house), "other instance" (another object of the target's category, e.g. of
// another colour), "nothing" (memory was wrong: a mislabelled or false detection).
inline constexpr double kRecallTruthRadius = 1.5;
// `earlier`: the house's objects at each episode before this one, oldest first.
std::string RecallTruth(const House& house, const std::vector<std::vector<Object>>& earlier,
                        const SimTask& task, const Eigen::Vector2d& goal);

nlohmann::json ToJson(const SubtaskReport& r);
Result<SubtaskReport> ReportFromJson(const nlohmann::json& j);

// Runs every subtask of `plan`. With `png_dir`, writes <episode_id>.png (the house plan with
// the true trajectory, start, stop and targets) and <episode_id>-map.png (the agent's map).
Result<std::vector<SubtaskReport>> RunEpisode(client::Client& client, const EpisodePlan& plan,
                                              const agent::AgentOptions& options,
                                              const std::string& png_dir);

}  // namespace himm::sim
