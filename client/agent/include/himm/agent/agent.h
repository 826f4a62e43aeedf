#pragma once

// The himm agent (HIMM, "Meta Memory"): a robot's decision loop over four cognitive states —
// exploration, target verification, target approaching, check ready to answer — with
// explicit transitions, each state consulting the memory the method prescribes:
//
//  - episodic recall (Recall) at the start of a task and when the robot re-enters known
//    space (its place classifier reads a new room), a recalled target becoming the goal when
//    the server decides I_explore = 0;
//  - frontier pruning (PruneFrontiers) against the recall whenever exploration picks a new
//    frontier;
//  - semantic rules (QueryRules) loaded before the task and applied to the functions they
//    are keyed to (select_frontier, verify_target, check_ready_to_answer).
//
// Every step is stored as an observation with the cognitive state and the decision taken
// (the reasoning log). docs/agent.md describes the loop and how rules are read.

#include <optional>
#include <string>
#include <vector>

#include "himm/agent/robot.h"
#include "himm/client/client.h"
#include "himm/common/occupancy_map.h"
#include "himm/common/service_types.h"

namespace himm::agent {

struct AgentOptions {
  bool episodic = true;  // recall and frontier pruning
  bool semantic = true;  // rules
  uint32_t max_steps = 150;
  uint32_t recall_k = 10;           // K of episodic recall
  uint32_t recall_evidence_k = 20;  // target evidence asked of the recalled episodes
  int recall_cooldown_steps = 8;    // between re-entry recalls
  uint32_t rules_k = 8;             // rules loaded per task
  float min_rule_similarity = 0.3;  // rules less similar to the question are not applied
  float min_detection_score = 0.4;  // weaker detections are not target candidates
  double verify_distance = 3.0;     // verify a candidate from this close (m)
  double close_distance = 1.5;      // what verify_target / check_ready_to_answer rules ask
  int answer_votes = 1;             // views of the target an answer needs
  int rule_answer_votes = 3;        // ... when a check_ready_to_answer rule applies
  double stop_distance = 0.7;       // approach the target this close (m)
  double step_length = 0.5;         // longest drive per step (m)
  double landmark_radius = 2.5;     // a rule's landmark this near a frontier favours it (m)
  double landmark_bonus = 1.5;      // metres of path a favoured frontier is worth
  MapOptions map;                   // the agent's own occupancy map
  client::CallOptions call;
};

// One task for one himm episode.
struct Task {
  std::string episode_id;
  std::string environment_id;
  std::string robot_id;
  TaskKind kind = TaskKind::kGoat;  // kGoat: find and stop at the target; kEqa: answer
  std::string instruction;
  std::string category;
  Split split = Split::kLive;
  // Training episodes carry ground truth for rule extraction; the agent never reads it.
  std::string ground_truth_answer;
  std::vector<Eigen::Vector3d> ground_truth_trajectory;
};

struct StepRecord {
  uint32_t step = 0;
  CognitiveState state = CognitiveState::kExploration;
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // estimated
  std::string decision;
};

struct TaskResult {
  bool stopped = false;  // declared the target reached / answered
  std::string answer;    // the EQA answer; empty when none was given
  uint32_t steps = 0;
  double odometry_length = 0;  // metres the drive reported
  Decomposition decomposition;
  int recalls = 0;                 // Recall calls
  int prunes = 0;                  // PruneFrontiers calls
  bool recall_goal = false;        // a recalled target became the goal
  bool recall_stale = false;       // ... and the target was not there any more
  std::vector<std::string> rules;  // the rules applied, as text
  uint32_t map_refusals = 0;       // frames the agent's map could not integrate
  std::vector<StepRecord> log;
  std::optional<OccupancyMap> map;
};

class Agent {
 public:
  Agent(client::Client& client, Robot& robot, AgentOptions options = {});
  // Begins the himm episode, runs the task to its end, ends the episode.
  Result<TaskResult> Run(const Task& task);

 private:
  client::Client& client_;
  Robot& robot_;
  AgentOptions o_;
};

}  // namespace himm::agent
