#pragma once

// Tasks in a simulated house, and how they are scored.
//
//  - GOAT-like multi-target navigation: a chain of subtasks, each "Find a <category>." (any
//    instance counts) or "Find the <colour> <category> in the <room>." (that one instance);
//    success when the robot stops within 1 m of a valid target; SPL per subtask.
//  - EQA-like questions with ground-truth answers: "What colour is the <category> in the
//    <room>?" (attribute recognition) and "In which room is the <category>?" (object
//    localization); answer accuracy, and answer x SPL with SPL = l_gt / max(l_gt, p).
//
// Ground truth is used only for scoring and, for training episodes, stored for rule
// extraction; the agent never reads it.

#include <random>
#include <string>
#include <vector>

#include "himm/agent/agent.h"
#include "himm/sim/house.h"
#include "himm/sim/world.h"

namespace himm::sim {

inline constexpr double kSuccessDistance = 1.0;  // metres from a valid target's footprint

struct SimTask {
  TaskKind kind = TaskKind::kGoat;
  std::string instruction;
  std::string category;  // "attribute recognition", "object localization", "goat object", ...
  std::string answer;    // EQA ground truth
  std::vector<std::string> target_ids;  // the objects that count as reached
};

// `subtasks` GOAT subtasks in `house`, each of another category; fewer when the house has
// too few.
std::vector<SimTask> MakeGoatTasks(const House& house, std::mt19937_64& rng, int subtasks);
// One EQA question about `house`.
SimTask MakeEqaTask(const House& house, std::mt19937_64& rng);

// The footprints of a task's targets, as Geodesic takes them.
std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> TargetBoxes(const House& house,
                                                                     const SimTask& task);
// ... among `objects` (a house's at some episode of its history).
std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> TargetBoxes(
    const std::vector<Object>& objects, const SimTask& task);

// How far `p` is from the footprint [lo, hi] (0 inside it).
inline double FootprintDistance(const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                                const Eigen::Vector2d& p) {
  return (p.cwiseMax(lo).cwiseMin(hi) - p).norm();
}

// A free, reachable start for the robot.
Eigen::Vector2d RandomStart(const House& house, std::mt19937_64& rng);

struct TaskScore {
  bool success = false;  // GOAT: stopped within kSuccessDistance; EQA: the answer is right
  bool answered = false;
  bool correct = false;
  double shortest = 0;  // l_gt: geodesic metres from the start to the goal region
  double path = 0;      // p: metres the robot drove
  double spl = 0;       // GOAT: success * l_gt / max(l_gt, p); EQA: answered * l_gt / max(l_gt, p)
  double answer_spl = 0;      // EQA: correct * SPL
  double final_distance = 0;  // from the stop to the nearest valid target's footprint
};

// Scores a finished task. `answer` is the agent's (EQA), `stopped` whether it declared the
// target reached (GOAT).
TaskScore Score(const House& house, const SimTask& task, double shortest, double path,
                const Eigen::Vector2d& stop, bool stopped, const std::string& answer);

// Answers compared as OpenEQA's exact-match baseline does: case and surrounding space do
// not count.
bool SameAnswer(const std::string& a, const std::string& b);

}  // namespace himm::sim
