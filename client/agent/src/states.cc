// The agent's decision as a state machine over the four cognitive states of meta memory:
// one function per state, the transitions in one table, the entry actions in Enter.

#include <algorithm>
#include <cmath>

#include "task_run.h"
#include "text.h"

namespace himm::agent {
namespace {

using Eigen::Vector2d;
using S = CognitiveState;

struct Transition {
  CognitiveState from;
  Event on;
  CognitiveState to;
};

// Every transition of the agent; an event a state does not list here leaves it unchanged.
constexpr Transition kTransitions[] = {
    {S::kExploration, Event::kCandidateFound, S::kTargetVerification},
    {S::kTargetVerification, Event::kRejected, S::kExploration},
    {S::kTargetVerification, Event::kVerified, S::kTargetApproaching},
    {S::kTargetApproaching, Event::kArrived, S::kCheckReadyToAnswer},
};

CognitiveState Next(CognitiveState from, Event on) {
  for (const Transition& t : kTransitions) {
    if (t.from == from && t.on == on) return t.to;
  }
  return from;
}

std::string FrontierName(const Frontier& f) {
  return f.id >= kFloorIds ? "floor seen from afar" : "frontier " + std::to_string(f.id);
}

StateStep Stay(Decision d) { return {Event::kNone, std::move(d)}; }

}  // namespace

Decision TaskRun::Decide(const Frame& f) {
  // A state that raises an event without a decision hands the step on to the next state;
  // each such hand-on moves forward through the table, so the loop ends within a step.
  for (;;) {
    acting_ = state_;
    StateStep s = InState(f);
    if (s.event != Event::kNone) Enter(Next(state_, s.event));
    if (s.act) return WithNotes(std::move(*s.act));
  }
}

StateStep TaskRun::InState(const Frame& f) {
  switch (state_) {
    case S::kTargetVerification:
      return TargetVerification();
    case S::kTargetApproaching:
      return TargetApproaching();
    case S::kCheckReadyToAnswer:
      return CheckReadyToAnswer();
    case S::kExploration:
    case S::kUnspecified:
      break;
  }
  return Exploration(f);
}

void TaskRun::Enter(CognitiveState next) {
  if (next == state_) return;
  state_ = next;
  motion_.recent.clear();  // progress is measured toward the new state's goal
  switch (next) {
    case S::kExploration:
      verify_.candidate = -1;
      break;
    case S::kTargetVerification:
      verify_.unseen = 0;
      verify_.looked_closer = false;
      break;
    case S::kCheckReadyToAnswer:
      verify_.checks = 0;
      break;
    case S::kTargetApproaching:
    case S::kUnspecified:
      break;
  }
}

// Exploration: the nearest hypothesis of the target becomes the candidate; without one,
// explore.
StateStep TaskRun::Exploration(const Frame& f) {
  double nearest = kInf;
  for (size_t i = 0; i < objects_.size(); ++i) {
    if (!IsTarget(objects_[i])) continue;
    const double dist = (objects_[i].xy - position_).norm();
    if (dist < nearest) {
      nearest = dist;
      verify_.candidate = static_cast<int>(i);
    }
  }
  if (verify_.candidate >= 0) return {Event::kCandidateFound, std::nullopt};
  return Stay(Explore(f));
}

// Target verification: approach to the verify distance, face the candidate, and check its
// colour and room against the instruction.
StateStep TaskRun::TargetVerification() {
  Hypothesis& h = Candidate();
  const VerificationOptions& v = o_.verification;
  if ((h.xy - position_).norm() > VerifyDistance()) {
    Planner plan(*result_.map, position_, {h.xy}, motion_.bumps, o_.navigation);
    const Planner::Step s =
        plan.Toward(position_, yaw_, h.xy, VerifyDistance() * v.approach_margin, o_.step_length);
    if (!s.ok || Stuck()) return Reject(h, "cannot get close enough");
    return Stay(Drive(s, "verify_target: approach the " + h.category + " at " + At(h.xy)));
  }
  if (!SeenNow(h)) {
    if (++verify_.unseen > v.max_unseen_steps) {
      if (verify_.looked_closer) return Reject(h, "not seen from close");
      // Small or far objects are often missed from the verify distance: look from close
      // before rejecting.
      if (std::optional<StateStep> closer =
              Closer(h, "verify_target: the " + h.category + " at " + At(h.xy) + " not seen from " +
                            Fixed((h.xy - position_).norm()) + " m; look from closer")) {
        return std::move(*closer);
      }
      verify_.looked_closer = true;
      verify_.unseen = 0;
    }
    return Stay(Face(h.xy, 0, "verify_target: face the " + h.category + " at " + At(h.xy)));
  }
  const std::string colour = Majority(h.colours, VerifyDistance(), nullptr);
  // The place classifier reads the camera's room, not the object's: only views from close
  // count, and the target is rejected only when none of enough views says the room asked for.
  int room_views = 0;
  const std::string room = Majority(h.rooms, v.room_view_distance, &room_views);
  const bool room_seen = std::any_of(h.rooms.begin(), h.rooms.end(), [&](const Vote& vote) {
    return vote.distance <= v.room_view_distance && vote.value == want_room_;
  });
  if (!want_colour_.empty() && !colour.empty() && colour != want_colour_) {
    if (std::optional<StateStep> s = CloserColourViews(h, colour)) return std::move(*s);
  }
  if (!want_room_.empty() && room_views >= v.min_room_views && !room_seen) {
    return Reject(h, "it is in the " + room + ", not the " + want_room_);
  }
  return {Event::kVerified, Face(h.xy, 0,
                                 "verify_target: the " + (colour.empty() ? "" : colour + " ") +
                                     h.category + " at " + At(h.xy) + " is the target")};
}

// The views so far say another colour than the one asked for. Views from within the close
// distance decide: a rejection when enough of them mostly say another colour, nothing (the
// candidate passes) when they mostly say the colour asked for, else a step closer or another
// look.
std::optional<StateStep> TaskRun::CloserColourViews(Hypothesis& h, const std::string& colour) {
  const double close = CloseDistance();
  int views = 0, agree = 0;
  for (const Vote& vote : h.colours) {
    if (vote.distance > close || vote.value.empty()) continue;
    ++views;
    agree += vote.value == want_colour_ ? 1 : 0;
  }
  if (views >= o_.verification.min_colour_views) {
    if (2 * agree >= views) return std::nullopt;
    return Reject(h, "it is " + Majority(h.colours, close, nullptr) + ", not " + want_colour_ +
                         " (" + std::to_string(views - agree) + " of " + std::to_string(views) +
                         " views from within " + Fixed(close) + " m)");
  }
  const std::string what = "verify_target: the " + h.category + " at " + At(h.xy) + " looks " +
                           colour + ", not " + want_colour_ + "; ";
  if (std::optional<StateStep> closer = Closer(h, what + "look from closer")) {
    return closer;
  }
  return Stay(Face(h.xy, 0, what + "look again"));
}

// A step to within the close distance of the candidate; nothing when it is there already, a
// rejection when it cannot get there.
std::optional<StateStep> TaskRun::Closer(Hypothesis& h, const std::string& what) {
  const double close = CloseDistance();
  if ((h.xy - position_).norm() <= close) return std::nullopt;
  Planner plan(*result_.map, position_, {h.xy}, motion_.bumps, o_.navigation);
  const Planner::Step s =
      plan.Toward(position_, yaw_, h.xy, close * o_.verification.approach_margin, o_.step_length);
  if (!s.ok || Stuck()) return Reject(h, "cannot get close enough");
  return Stay(Drive(s, what));
}

StateStep TaskRun::Reject(Hypothesis& h, const std::string& why) {
  h.rejected = true;
  Decision d;
  d.text = "verify_target: rejected the " + h.category + " at " + At(h.xy) + ": " + why;
  return {Event::kRejected, std::move(d)};
}

// Target approaching: drive to the stop distance (find) or the answer distance (answer).
StateStep TaskRun::TargetApproaching() {
  const Hypothesis& h = Candidate();
  const double approach =
      ask_ == Ask::kFind ? o_.stop_distance : std::min(AnswerDistance(), o_.verify_distance);
  Planner plan(*result_.map, position_, {h.xy}, motion_.bumps, o_.navigation);
  const Planner::Step s = plan.Toward(position_, yaw_, h.xy, approach, o_.step_length);
  if (s.ok && !s.reached && (h.xy - position_).norm() > approach && !Stuck()) {
    return Stay(Drive(s, "approach_target: the " + h.category + " at " + At(h.xy)));
  }
  return {Event::kArrived, std::nullopt};
}

// Check ready to answer: a found target is declared reached; a question is answered when
// enough views within the answer distance agree, or after the last extra look.
StateStep TaskRun::CheckReadyToAnswer() {
  const Hypothesis& h = Candidate();
  if (ask_ == Ask::kFind) {
    Decision d;
    d.stop = d.declared = true;
    d.text = "check_ready_to_answer: at the " + h.category + " (" +
             Fixed((h.xy - position_).norm()) + " m): done";
    return Stay(std::move(d));
  }
  int n = 0;
  const std::vector<Vote>& votes = ask_ == Ask::kColour ? h.colours : h.rooms;
  std::string answer;
  if (AnswerVotes() <= 1) {
    // The latest view within reach answers.
    const auto latest = std::find_if(votes.rbegin(), votes.rend(),
                                     [&](const Vote& v) { return v.distance <= AnswerDistance(); });
    if (latest != votes.rend()) {
      answer = latest->value;
      n = 1;
    }
  } else {
    answer = Majority(votes, AnswerDistance(), &n);
  }
  if (n >= AnswerVotes() || verify_.checks >= o_.answering.max_checks) {
    if (answer.empty()) answer = Majority(votes, kInf, nullptr);
    result_.answer = answer;
    Decision d;
    d.stop = d.declared = true;
    d.text = "check_ready_to_answer: " + std::to_string(n) + " view(s) within " +
             Fixed(AnswerDistance()) + " m say " + answer + "; answer";
    return Stay(std::move(d));
  }
  ++verify_.checks;
  const double offset = verify_.checks % 2 ? o_.answering.look_offset : -o_.answering.look_offset;
  return Stay(Face(h.xy, offset,
                   "check_ready_to_answer: " + std::to_string(n) + "/" +
                       std::to_string(AnswerVotes()) + " views agree; look again"));
}

// Exploration's step: a re-entry recall, the opening look-around, a recalled goal, the
// frontier being driven to, or a new one.
Decision TaskRun::Explore(const Frame& f) {
  // Re-entering known space: a new room since the last recall.
  if (o_.episodic && room_changed_ && !recalled_.goal &&
      static_cast<int>(step_ - recalled_.last_recall_step) >= o_.recall_cooldown_steps) {
    RecallMemory(f, "entered the " + last_room_);
  }
  room_changed_ = false;
  if (step_ < o_.exploration.look_around_steps && !recalled_.goal) return LookAround("look around");
  std::vector<Vector2d> goals;
  if (recalled_.goal) goals.push_back(*recalled_.goal);
  if (recalled_.goal && recalled_.goal_view) goals.push_back(*recalled_.goal_view);
  Planner plan(*result_.map, position_, goals, motion_.bumps, o_.navigation);
  if (recalled_.goal) {
    if (std::optional<Decision> d = TowardRecalledGoal(plan)) return *d;
  }
  if (std::optional<Decision> d = ContinueFrontier(plan)) return *d;
  return SelectFrontier(plan);
}

// With I_explore = 0: drive to where the recalled target was seen from, face it and look
// around there; nothing when the goal is given up (the memory is stale).
std::optional<Decision> TaskRun::TowardRecalledGoal(Planner& plan) {
  const ExplorationOptions& x = o_.exploration;
  // Anywhere near the target when there is no place it was seen from, or that place cannot
  // be reached.
  Planner::Step s;
  if (recalled_.goal_view)
    s = plan.Toward(position_, yaw_, *recalled_.goal_view, x.recall_view_reach, o_.step_length);
  if (!s.ok)
    s = plan.Toward(position_, yaw_, *recalled_.goal, x.recall_goal_radius, o_.step_length);
  if (!s.ok || Stuck()) {
    GiveUpGoal("the recalled target cannot be reached");
    return std::nullopt;
  }
  if (!s.reached) return Drive(s, "go to the recalled " + target_ + " at " + At(*recalled_.goal));
  if (recalled_.goal_look < x.recall_goal_looks) {
    // Face the target first: the drive may have ended turned away from it.
    if (recalled_.goal_look++ == 0)
      return Face(*recalled_.goal, 0, "at the recalled " + target_ + ": face it");
    return LookAround("at the recalled " + target_ + ": look around");
  }
  GiveUpGoal("the " + target_ + " is not where episode " + recalled_.recall->selected_episode_id +
             " saw it");
  return std::nullopt;
}

// The next drive toward the frontier chosen earlier; nothing when it is gone, reached
// without clearing, unreachable, or has had its budget of steps.
std::optional<Decision> TaskRun::ContinueFrontier(Planner& plan) {
  // Floor seen from afar is a goal until it is explored.
  const std::vector<Frontier>& map_frontiers = result_.map->frontiers();
  const bool have =
      explore_.frontier &&
      (explore_.frontier->id >= kFloorIds
           ? !result_.map->Explored(explore_.frontier->point)
           : std::any_of(map_frontiers.begin(), map_frontiers.end(),
                         [&](const Frontier& f) { return f.id == explore_.frontier->id; }));
  if (!have || explore_.frontier_steps > o_.exploration.frontier_step_budget)
    explore_.frontier.reset();
  if (!explore_.frontier) return std::nullopt;
  const Planner::Step s = plan.Toward(position_, yaw_, explore_.frontier->point,
                                      o_.exploration.frontier_reach, o_.step_length);
  if (!s.ok || s.reached || Stuck()) {
    // Reached without the frontier clearing, or unreachable: do not pick it again.
    explore_.dead_ends.push_back(explore_.frontier->point);
    explore_.frontier.reset();
    return std::nullopt;
  }
  ++explore_.frontier_steps;
  return Drive(
      s, "explore " + FrontierName(*explore_.frontier) + " at " + At(explore_.frontier->point));
}

// select_frontier: the candidate nearest along a path, rules' landmarks favouring some and
// floor seen from afar coming after the frontiers to unknown space nearby.
Decision TaskRun::SelectFrontier(Planner& plan) {
  std::string note;
  const std::vector<Frontier> candidates = CandidateFrontiers(plan, &note);
  const ExplorationOptions& x = o_.exploration;
  double best = kInf, nearest = kInf;
  const Frontier* chosen = nullptr;
  const Frontier* unfavoured = nullptr;  // the choice without the rules' landmarks
  Favour favour;
  size_t unreachable = 0;
  for (const Frontier& fr : candidates) {
    double cost = plan.PathLengthTo(fr.point, x.frontier_reach);
    if (!std::isfinite(cost)) {
      ++unreachable;
      continue;
    }
    if (fr.id >= kFloorIds) cost += x.floor_penalty;
    if (cost < nearest) {
      nearest = cost;
      unfavoured = &fr;
    }
    Favour f = Favoured(fr);
    if (!f.what.empty()) cost -= o_.landmark_bonus;
    if (cost < best) {
      best = cost;
      chosen = &fr;
      favour = std::move(f);
    }
  }
  if (chosen == nullptr) return NoFrontierLeft(std::move(note), unreachable);
  explore_.frontier = *chosen;
  // A rule decided only where its landmark chose another frontier than the nearest.
  if (!favour.what.empty() && chosen != unfavoured) result_.rules_decided.push_back(favour.rule_id);
  explore_.frontier_steps = 0;
  motion_.recent.clear();
  const Planner::Step s =
      plan.Toward(position_, yaw_, explore_.frontier->point, x.frontier_reach, o_.step_length);
  const std::string why = favour.what.empty() ? "nearest" : "toward the " + favour.what + " (rule)";
  return Drive(s, "select_frontier: " + FrontierName(*explore_.frontier) + " at " +
                      At(explore_.frontier->point) + " (" + why + ", " +
                      std::to_string(candidates.size()) + " candidates" + note + ")");
}

// What a select_frontier rule favours a frontier for: an object it names seen near the
// frontier ("the sink"), or a room it names (unless the instruction names another) where the
// robot stood near it ("the kitchen"), and the rule; empty when none. A room rule leads into
// the room: inside it, the robot explores nearest first, as without the rule, instead of
// searching the room to its last corner before it takes the doorway out.
TaskRun::Favour TaskRun::Favoured(const Frontier& fr) const {
  const std::string here = room_trail_.empty() ? "" : room_trail_.back().second;
  for (const Landmark& l : rules_.landmarks) {
    for (const Hypothesis& h : objects_) {
      if ((h.xy - fr.point).norm() <= o_.landmark_radius && Mentions(l.text, h.category))
        return {h.category, l.rule_id};
    }
    for (const auto& [xy, room] : room_trail_) {
      // The room the instruction names outranks the one rules expect the target in.
      if ((!want_room_.empty() && room != want_room_) || room == here) continue;
      if ((xy - fr.point).norm() <= o_.landmark_radius && Mentions(l.text, room))
        return {room, l.rule_id};
    }
  }
  return {};
}

// No frontier to choose: look around while the map may still show some, retry the ones
// given up on, or end the task.
Decision TaskRun::NoFrontierLeft(std::string note, size_t unreachable) {
  motion_.recent.clear();
  note += "; " + std::to_string(result_.map->frontiers().size()) + " frontiers, " +
          std::to_string(explore_.dead_ends.size()) + " given up on, " +
          std::to_string(unreachable) + " unreachable";
  if (step_ < o_.exploration.patience_steps)
    return LookAround("no frontier yet: look around" + note);
  if (!explore_.dead_ends.empty() && explore_.retries < o_.exploration.frontier_retries) {
    // Frontiers given up on may be reachable from here: try them once more.
    ++explore_.retries;
    explore_.dead_ends.clear();
    return LookAround("no frontier left: look around and retry the ones given up on" + note);
  }
  return Finish("nothing left to explore" + note);
}

void TaskRun::GiveUpGoal(const std::string& why) {
  memory_note_ = "memory stale: " + why;
  recalled_.goal.reset();
  recalled_.goal_failed = true;
  result_.recall_stale = true;
  if (recalled_.recall) recalled_.stale_episode = recalled_.recall->selected_episode_id;
  recalled_.recall.reset();
  motion_.recent.clear();
}

Decision TaskRun::Finish(const std::string& why) {
  Decision d;
  d.stop = true;
  if (ask_ == Ask::kFind) {
    d.text = "give up: " + why;
    return d;
  }
  // Answer from whatever was seen of the target, or not at all.
  const Hypothesis* best = nullptr;
  for (const Hypothesis& h : objects_) {
    if (Mentions(h.category, target_) && (best == nullptr || h.weight > best->weight)) best = &h;
  }
  if (best != nullptr) {
    result_.answer = Majority(ask_ == Ask::kColour ? best->colours : best->rooms, kInf, nullptr);
  }
  d.declared = !result_.answer.empty();
  d.text = "answer: " + (result_.answer.empty() ? std::string("(none)") : result_.answer) + " (" +
           why + ")";
  return d;
}

Decision TaskRun::OutOfSteps() {
  Decision d = Finish("out of steps");
  if (ask_ == Ask::kFind) d.stop = false;
  return d;
}

Decision TaskRun::Drive(const Planner::Step& s, const std::string& what) const {
  Decision d;
  d.turn = s.turn;
  d.forward = s.forward;
  d.text = what + ", " + Fixed(s.distance) + " m to go";
  return d;
}

Decision TaskRun::LookAround(const std::string& what) const {
  Decision d;
  d.turn = o_.navigation.look_turn;
  d.text = what;
  return d;
}

Decision TaskRun::Face(const Vector2d& xy, double offset, const std::string& what) const {
  const Vector2d to = xy - position_;
  Decision d;
  d.turn = Wrap(std::atan2(to.y(), to.x()) - yaw_) + offset;
  d.text = what;
  return d;
}

}  // namespace himm::agent
