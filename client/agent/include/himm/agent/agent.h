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

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "himm/agent/robot.h"
#include "himm/client/client.h"
#include "himm/common/occupancy_map.h"
#include "himm/common/service_types.h"

namespace himm::agent {

// Navigation on the agent's own map, and when a drive counts as stuck.
struct NavigationOptions {
  double blocked_distance = 0.15;  // cells this near an obstacle cannot be entered (m)
  double clearance = 0.35;         // cells nearer than this to an obstacle cost more (m) ...
  double clearance_cost = 6.0;     // ... up to 1 + this many times more, at blocked_distance
  double unknown_cost = 1.5;       // an unknown cell costs this many free ones
  double leave_cost = 2.0;      // cost of the blocked cells around the robot, so it can leave them
  double max_drive_turn = 0.9;  // with the heading off by more, turn in place first (rad)
  double bump_ahead = 0.25;     // a bump marks an obstacle this far past the drive (m)
  int stuck_bumps = 3;          // bumps in a row that make a drive stuck
  int stuck_window = 8;         // ... or less than stuck_progress metres in this many steps
  double stuck_progress = 0.2;  // (m)
  double look_turn = 1.5707963267948966;  // one look-around step turns this far (rad, pi/2)
};

// Exploration: the opening look-around, frontiers, floor seen from afar, a recalled goal.
struct ExplorationOptions {
  uint32_t look_around_steps = 3;  // the task opens with this many look-around steps
  uint32_t patience_steps = 8;     // before this step no frontier means look, not finish
  double frontier_reach = 0.5;     // a frontier counts as reached this near its point (m)
  int frontier_step_budget = 25;   // steps toward one frontier before choosing again
  double dead_end_radius = 0.6;    // frontiers this near a given-up one are left out (m)
  int frontier_retries = 2;        // times the given-up frontiers are tried once more
  int min_floor_cells = 30;        // floor seen from afar: the smallest cluster worth a visit
  double floor_penalty = 2.0;      // metres of path added to floor seen from afar
  // A recalled target is looked at from this far beyond its box's edge, on the line along
  // which memory saw it (reached within recall_view_reach); when that place cannot be reached,
  // from anywhere this near the target (m).
  double recall_goal_radius = 1.0;
  double recall_view_reach = 0.4;
  int recall_goal_looks = 4;  // look-around steps at a recalled target before giving up
};

// Target verification: which sightings are one object, and when a candidate is rejected.
struct VerificationOptions {
  double merge_radius = 1.2;        // sightings of one category this near are one object (m)
  double approach_margin = 0.9;     // approach to this fraction of the verify distance
  int max_unseen_steps = 3;         // steps in reach without seeing it before rejecting it
  double room_view_distance = 1.5;  // farther views say nothing of the object's room (m)
  int min_room_views = 2;           // a room is rejected only on at least this many views
  // Colours read from afar are often wrong: a colour other than the one asked for rejects a
  // candidate only when at least this many views from within close_distance mostly say so.
  int min_colour_views = 2;
};

// Check ready to answer (EQA).
struct AnsweringOptions {
  int max_checks = 6;         // extra looks before answering with what the views say
  double look_offset = 0.25;  // each look turns this far left, then right, of the target (rad)
};

struct AgentOptions {
  bool episodic = true;  // recall and frontier pruning
  bool semantic = true;  // rules
  uint32_t max_steps = 150;
  uint32_t recall_k = RecallQuery{}.k;  // K of episodic recall
  uint32_t recall_evidence_k = 20;      // target evidence asked of the recalled episodes
  int recall_cooldown_steps = 8;        // between re-entry recalls
  uint32_t rules_k = 8;                 // rules loaded per task
  float min_rule_similarity = 0.3;      // rules less similar to the question are not applied
  // Rules as a trial in a house held out of their training reads them: a rule named here is
  // applied as if this were its support (source episodes outside the house; 0: it is not
  // applied). Empty: every rule as stored. docs/semantic.md ("Trials in held-out houses").
  std::map<std::string, uint32_t> rule_support;
  float min_detection_score = 0.4;  // weaker detections are not target candidates
  double verify_distance = 3.0;     // verify a candidate from this close (m)
  double close_distance = 1.5;      // what verify_target / check_ready_to_answer rules ask
  int answer_votes = 1;             // views of the target an answer needs
  int rule_answer_votes = 3;        // ... when a check_ready_to_answer rule applies
  double stop_distance = 0.7;       // approach the target this close (m)
  double step_length = 0.5;         // longest drive per step (m)
  double landmark_radius = 2.5;     // a rule's landmark this near a frontier favours it (m)
  double landmark_bonus = 1.5;      // metres of path a favoured frontier is worth
  NavigationOptions navigation;
  ExplorationOptions exploration;
  VerificationOptions verification;
  AnsweringOptions answering;
  MapOptions map;  // the agent's own occupancy map
  client::CallOptions call;
};

// One task for one himm episode.
struct TaskResult;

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
  // Whoever can tell whether the task succeeded (a simulator that knows where the target
  // is, an operator's check): called once the task ended, before the episode is closed, and
  // its verdict is the stored outcome's success. Without a judge the stored success is
  // unknown; what the robot reported is stored as reported_done either way.
  std::function<Success(const TaskResult&)> judge;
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
  int recalls = 0;                              // Recall calls
  int prunes = 0;                               // PruneFrontiers calls
  bool recall_goal = false;                     // a recalled target became the goal
  bool recall_stale = false;                    // ... and the target was not there any more
  std::vector<Eigen::Vector2d> recall_targets;  // every recalled target made the goal
  std::vector<std::string> rules;               // the rules applied, as text
  // The ids of the rules that changed what the agent did: the verify_target rules applied,
  // the check_ready_to_answer rules applied to a question, and the select_frontier rules
  // whose landmark chose a frontier other than the nearest. Sorted, unique.
  std::vector<std::string> rules_decided;
  uint32_t map_refusals = 0;  // frames the agent's map could not integrate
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
