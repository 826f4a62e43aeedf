#pragma once

// One task run by the agent: the step loop, perception, the memory calls and the decision
// state machine (private to himm_agent). Not thread-safe; one TaskRun per task.

#include <Eigen/Core>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "himm/agent/agent.h"
#include "objects.h"
#include "planner.h"
#include "rule_policy.h"

namespace himm::agent {

// What the instruction asks for.
enum class Ask { kFind, kColour, kRoom };

// One step's decision: the drive, or the end of the task.
struct Decision {
  double turn = 0, forward = 0;
  bool stop = false;      // the task ends here
  bool declared = false;  // ... with the target declared reached or an answer given
  std::string text;
};

// What moves the agent from one cognitive state to the next (the table in states.cc).
enum class Event {
  kNone,
  kCandidateFound,  // exploration: a hypothesis of the target exists
  kRejected,        // target verification: the candidate is not the target
  kVerified,        // target verification: it is
  kArrived,         // target approaching: as near as the task needs, or as the robot gets
};

// A state's part in one step: the event it raises (the state machine then enters the next
// state) and the step's decision when the step ends in this state.
struct StateStep {
  Event event = Event::kNone;
  std::optional<Decision> act;
};

class TaskRun {
 public:
  TaskRun(client::Client& client, Robot& robot, const AgentOptions& options, const Task& task);

  // Decomposes the instruction, loads rules, begins the episode, steps until the task ends or
  // the step budget is spent, ends the episode. Fails with the first failed call.
  Result<TaskResult> Run();

 private:
  // task_run.cc: the loop, perception and the memory calls.
  void LoadRules();
  // The himm episode of the task, beginning at `start_ns` (its first frame's stamp).
  Episode EpisodeOfTask(int64_t start_ns) const;
  void Act(const Decision& d);
  void Perceive(const Frame& f);
  void RecallMemory(const Frame& f, const std::string& why);
  std::vector<Frontier> CandidateFrontiers(Planner& plan, std::string* note);
  Status Store(const Frame& f, const Decision& d);
  Decision WithNotes(Decision d);
  bool SeenNow(const Hypothesis& h) const;
  bool IsTarget(const Hypothesis& h) const;
  bool Stuck();
  double AnswerDistance() const;
  double VerifyDistance() const;
  // Where colours and misses are judged from: the close distance, or nearer.
  double CloseDistance() const;
  int AnswerVotes() const;

  // states.cc: the decision, one function per cognitive state, transitions in one table.
  Decision Decide(const Frame& f);
  StateStep InState(const Frame& f);
  void Enter(CognitiveState next);
  StateStep Exploration(const Frame& f);
  StateStep TargetVerification();
  StateStep TargetApproaching();
  StateStep CheckReadyToAnswer();
  std::optional<StateStep> CloserColourViews(Hypothesis& h, const std::string& colour);
  struct Favour {
    std::string what;  // the object or room near the frontier; empty: not favoured
    std::string rule_id;
  };
  Favour Favoured(const Frontier& fr) const;
  std::optional<StateStep> Closer(Hypothesis& h, const std::string& what);
  StateStep Reject(Hypothesis& h, const std::string& why);
  // Exploration's steps.
  Decision Explore(const Frame& f);
  std::optional<Decision> TowardRecalledGoal(Planner& plan);
  std::optional<Decision> ContinueFrontier(Planner& plan);
  Decision SelectFrontier(Planner& plan);
  Decision NoFrontierLeft(std::string note, size_t unreachable);
  void GiveUpGoal(const std::string& why);
  Decision Finish(const std::string& why);
  Decision OutOfSteps();
  // Decisions.
  Decision Drive(const Planner::Step& s, const std::string& what) const;
  Decision LookAround(const std::string& what) const;
  Decision Face(const Eigen::Vector2d& xy, double offset, const std::string& what) const;
  Hypothesis& Candidate() { return objects_[static_cast<size_t>(verify_.candidate)]; }

  client::Client& client_;
  Robot& robot_;
  const AgentOptions& o_;
  const Task& task_;
  const Ask ask_;
  TaskResult result_;
  std::string target_, want_colour_, want_room_;
  RulePolicy rules_;
  std::string rules_note_, memory_note_, map_note_;
  uint32_t step_ = 0;
  Eigen::Vector2d position_ = Eigen::Vector2d::Zero();
  double yaw_ = 0;
  std::string last_room_;
  bool room_changed_ = false;
  std::vector<Hypothesis> objects_;
  // Where the robot stood and the room its place classifier said, every step it said one.
  std::vector<std::pair<Eigen::Vector2d, std::string>> room_trail_;
  std::vector<size_t> seen_now_;
  CognitiveState state_ = CognitiveState::kExploration;
  // The state the step's decision was taken in (a step may end in the next state).
  CognitiveState acting_ = CognitiveState::kExploration;
  // Each state's own counters.
  struct Motion {
    bool bumped = false;  // the last move bumped into something
    int bumps_in_a_row = 0;
    std::deque<Eigen::Vector2d> recent;  // the last positions, to tell when the robot is stuck
    std::vector<Eigen::Vector2d> bumps;
  } motion_;
  struct Exploring {
    std::optional<Frontier> frontier;  // the frontier being driven to
    int frontier_steps = 0;
    std::vector<Eigen::Vector2d> dead_ends;
    int retries = 0;
  } explore_;
  struct Verifying {
    int candidate = -1;  // index into objects_ outside exploration
    int unseen = 0;
    bool looked_closer = false;  // verification has been to the close distance
    int checks = 0;
  } verify_;
  struct Recalled {
    std::optional<RecallResult> recall;
    std::optional<Eigen::Vector2d> goal;
    std::optional<Eigen::Vector2d> goal_view;  // where to look at the recalled target from
    int goal_look = 0;
    bool goal_failed = false;
    std::string stale_episode;
    uint32_t last_recall_step = 0;
  } recalled_;
  Image view_;  // this step's colour image, JPEG
};

}  // namespace himm::agent
