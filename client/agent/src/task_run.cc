#include "task_run.h"

#include <algorithm>
#include <cmath>

#include "himm/common/image_codec.h"
#include "himm/common/image_cv.h"
#include "himm/common/text.h"
#include "text.h"

namespace himm::agent {
namespace {

using Eigen::Vector2d;

Ask AskOf(const Task& task) {
  if (task.kind != TaskKind::kEqa) return Ask::kFind;
  const std::string q = Lower(task.instruction);
  if (q.find("colo") != std::string::npos) return Ask::kColour;
  return Ask::kRoom;
}

// Where to look at the recalled target from: on the line along which the target evidence
// nearest it was seen, `radius` beyond the edge of its box; none when no evidence has a box.
std::optional<Vector2d> RecallApproach(const RecallResult& r, double radius) {
  const Vector2d target = r.target->head<2>();
  std::optional<Vector2d> seen_from;
  double nearest = kInf, half_extent = 0;
  for (const Evidence& e : r.evidence) {
    if (e.tier != EvidenceTier::kTarget || !e.region.box_3d) continue;
    const Box3D& b = *e.region.box_3d;
    const double d = (b.centre().head<2>() - target).norm();
    if (d >= nearest) continue;
    nearest = d;
    seen_from = e.region.pose.position.head<2>();
    half_extent = 0.5 * (b.max - b.min).head<2>().maxCoeff();
  }
  if (!seen_from) return std::nullopt;
  return ApproachPoint(target, *seen_from, radius + half_extent);
}

}  // namespace

TaskRun::TaskRun(client::Client& client, Robot& robot, const AgentOptions& options,
                 const Task& task)
    : client_(client), robot_(robot), o_(options), task_(task), ask_(AskOf(task)) {
  result_.map.emplace(o_.map);
}

Result<TaskResult> TaskRun::Run() {
  if (o_.max_steps == 0) return Status::InvalidArgument("max_steps must be at least 1");
  auto dec = client_.Decompose(task_.instruction, o_.call);
  if (!dec.ok()) return dec.status();
  result_.decomposition = *dec;
  target_ = dec->target_object;
  for (const std::string& a : dec->attributes) {
    if (!a.empty()) {
      want_colour_ = Lower(a);
      break;
    }
  }
  // The room the target must be in; not when the room is what is asked.
  if (!dec->relative_areas.empty() && ask_ != Ask::kRoom)
    want_room_ = Lower(dec->relative_areas.front());
  if (o_.semantic) LoadRules();

  // One clock for the episode: it begins and ends on the robot's stamps, as its steps are.
  int64_t last_stamp_ns = 0;
  for (step_ = 0; step_ < o_.max_steps; ++step_) {
    const Frame frame = robot_.Sense();
    if (step_ == 0) {
      if (auto begun = client_.BeginEpisode(EpisodeOfTask(frame.stamp_ns), o_.call); !begun.ok()) {
        return begun.status();
      }
    }
    last_stamp_ns = frame.stamp_ns;
    // Encoded once: stored with the step and sent with any recall it makes.
    auto view = EncodeRgb(MatOf(frame.bgr), ImageEncoding::kJpeg);
    if (!view.ok()) return view.status();
    view_ = std::move(*view);
    Perceive(frame);
    if (step_ == 0 && o_.episodic) RecallMemory(frame, "start of the task");
    Decision d = Decide(frame);
    if (step_ + 1 == o_.max_steps && !d.stop) d = OutOfSteps();
    if (Status st = Store(frame, d); !st.ok()) return st;
    result_.log.push_back({step_, acting_, position_, d.text});
    if (d.stop) {
      result_.stopped = d.declared;
      break;
    }
    Act(d);
  }
  result_.steps = static_cast<uint32_t>(result_.log.size());
  std::sort(result_.rules_decided.begin(), result_.rules_decided.end());
  result_.rules_decided.erase(
      std::unique(result_.rules_decided.begin(), result_.rules_decided.end()),
      result_.rules_decided.end());
  Outcome out;
  out.reported_done = result_.stopped;
  if (task_.judge) out.success = task_.judge(result_);
  out.answer = result_.answer;
  out.path_length = result_.odometry_length;
  if (auto ended = client_.EndEpisode(task_.episode_id, out, last_stamp_ns, o_.call); !ended.ok()) {
    return ended.status();
  }
  return std::move(result_);
}

Episode TaskRun::EpisodeOfTask(int64_t start_ns) const {
  Episode e;
  e.start_ns = start_ns;
  e.episode_id = task_.episode_id;
  e.environment_id = task_.environment_id;
  e.robot_id = task_.robot_id;
  e.task_kind = task_.kind;
  e.instruction = task_.instruction;
  e.category = task_.category;
  e.split = task_.split;
  e.ground_truth_answer = task_.ground_truth_answer;
  e.ground_truth_trajectory = task_.ground_truth_trajectory;
  return e;
}

void TaskRun::Act(const Decision& d) {
  const MotionResult m = robot_.Move(d.turn, d.forward);
  result_.odometry_length += m.moved;
  motion_.bumped = m.bumped;
  motion_.bumps_in_a_row = m.bumped ? motion_.bumps_in_a_row + 1 : 0;
  if (m.bumped) {
    // The obstacle is just ahead of the robot's disc.
    const double heading = yaw_ + d.turn;
    motion_.bumps.push_back(position_ + (m.moved + o_.navigation.bump_ahead) *
                                            Vector2d(std::cos(heading), std::sin(heading)));
  }
}

void TaskRun::LoadRules() {
  RuleQuery q;
  q.question = task_.instruction;
  q.k = o_.rules_k;
  auto r = client_.QueryRules(q, o_.call);
  if (!r.ok()) {
    rules_note_ = "rules unavailable: " + r.status().message();
    return;
  }
  rules_ = ReadRules(*r, target_, o_.min_rule_similarity, o_.rule_support);
  result_.rules = rules_.applied;
  // What the rules change from the start: how candidates are verified, and for a question
  // how it is answered (a find task answers nothing).
  result_.rules_decided = rules_.verify_rule_ids;
  if (ask_ != Ask::kFind) {
    result_.rules_decided.insert(result_.rules_decided.end(), rules_.answer_rule_ids.begin(),
                                 rules_.answer_rule_ids.end());
  }
  rules_note_ = std::to_string(r->rules.size()) + " rules retrieved, " +
                std::to_string(rules_.applied.size()) + " applied";
}

double TaskRun::AnswerDistance() const {
  return rules_.check_answer || rules_.verify_close ? o_.close_distance : o_.verify_distance;
}

double TaskRun::VerifyDistance() const {
  return rules_.verify_close ? o_.close_distance : o_.verify_distance;
}

double TaskRun::CloseDistance() const { return std::min(o_.close_distance, VerifyDistance()); }

int TaskRun::AnswerVotes() const {
  return rules_.check_answer ? o_.rule_answer_votes : o_.answer_votes;
}

void TaskRun::Perceive(const Frame& f) {
  position_ = f.pose.position.head<2>();
  yaw_ = YawOf(f.pose);
  // A frame the map refuses (a pose or depth out of range) is left out of the map and said
  // so in the step's decision; the robot carries on.
  if (const Status s = result_.map->Integrate(f.pose, f.intrinsics, f.depth_m); !s.ok()) {
    ++result_.map_refusals;
    map_note_ = "frame left out of the map (" + s.message() + ")";
  }
  seen_now_.clear();
  if (!f.room.empty()) room_trail_.push_back({position_, Lower(f.room)});
  if (f.room != last_room_) {
    room_changed_ = !last_room_.empty();
    last_room_ = f.room;
  }
  for (const Detection& d : f.detections) {
    const std::optional<Vector2d> at = Locate(f, d);
    if (!at) continue;
    const Vector2d xy = *at;
    const double distance = (xy - position_).norm();
    Hypothesis* h = nullptr;
    for (Hypothesis& c : objects_) {
      if (c.category == d.category && (c.xy - xy).norm() < o_.verification.merge_radius) h = &c;
    }
    if (h == nullptr) {
      objects_.push_back({d.category, xy, 0, 0, step_, {}, {}, false});
      h = &objects_.back();
    }
    const double w = d.score / (1.0 + distance);
    h->xy = (h->xy * h->weight + xy * w) / (h->weight + w);
    h->weight += w;
    h->best_score = std::max(h->best_score, d.score);
    h->last_seen = step_;
    h->colours.push_back({Lower(d.colour), distance, step_});
    h->rooms.push_back({Lower(f.room), distance, step_});
    seen_now_.push_back(static_cast<size_t>(h - objects_.data()));
  }
}

bool TaskRun::SeenNow(const Hypothesis& h) const {
  const size_t i = static_cast<size_t>(&h - objects_.data());
  return std::find(seen_now_.begin(), seen_now_.end(), i) != seen_now_.end();
}

bool TaskRun::IsTarget(const Hypothesis& h) const {
  return !h.rejected && h.best_score >= o_.min_detection_score && Mentions(h.category, target_);
}

bool TaskRun::Stuck() {
  const NavigationOptions& n = o_.navigation;
  if (motion_.bumps_in_a_row >= n.stuck_bumps) {
    motion_.bumps_in_a_row = 0;
    motion_.recent.clear();
    return true;
  }
  const auto window = static_cast<size_t>(n.stuck_window);
  motion_.recent.push_back(position_);
  if (motion_.recent.size() > window) motion_.recent.pop_front();
  return motion_.recent.size() == window &&
         (motion_.recent.front() - motion_.recent.back()).norm() < n.stuck_progress;
}

void TaskRun::RecallMemory(const Frame& f, const std::string& why) {
  RecallQuery q;
  q.environment_id = task_.environment_id;
  q.episode_id = task_.episode_id;
  q.rgb = view_;
  q.pose = f.pose;
  q.instruction = task_.instruction;
  q.decomposition = result_.decomposition;
  q.k = o_.recall_k;
  q.evidence_k = o_.recall_evidence_k;
  ++result_.recalls;
  recalled_.last_recall_step = step_;
  auto r = client_.Recall(q, o_.call);
  if (!r.ok()) {
    memory_note_ = "recall (" + why + ") failed: " + r.status().message();
    return;
  }
  size_t verified = 0;
  for (const RecallCandidate& c : r->candidates) verified += c.verified ? 1 : 0;
  memory_note_ = "recall (" + why + "): " + std::to_string(r->candidates.size()) + " candidates, " +
                 std::to_string(verified) + " verified";
  if (!r->target && r->target_object && r->target_object->state == ObjectState::kAbsent) {
    // Memory saw the target gone from where it was: no place to drive to, explore.
    const ObjectInstance& o = r->target_object->instance;
    memory_note_ += ", the " + o.label + " last seen " + FormatUtc(o.last_seen_ns) +
                    " was seen absent since (" + FormatUtc(o.last_absent_ns) + ")";
  }
  if (r->selected_episode_id.empty() || r->selected_episode_id == recalled_.stale_episode) {
    memory_note_ += ", nothing selected";
    return;
  }
  recalled_.recall = *r;
  memory_note_ += ", episode " + r->selected_episode_id +
                  ", I_explore=" + (r->explore ? "1" : "0") + " (" + r->explore_reason + ")";
  if (!r->explore && r->target) {
    recalled_.goal = r->target->head<2>();
    recalled_.goal_view = RecallApproach(*r, o_.exploration.recall_goal_radius);
    recalled_.goal_look = 0;
    result_.recall_goal = true;
    result_.recall_targets.push_back(*recalled_.goal);
    memory_note_ += ", goal " + At(*recalled_.goal);
  }
}

std::vector<Frontier> TaskRun::CandidateFrontiers(Planner& plan, std::string* note) {
  std::vector<Frontier> all;
  std::vector<Frontier> found = result_.map->frontiers();
  for (const Frontier& f : plan.UnexploredFloor(*result_.map, o_.exploration.min_floor_cells)) {
    found.push_back(f);
  }
  for (const Frontier& f : found) {
    const bool dead = std::any_of(
        explore_.dead_ends.begin(), explore_.dead_ends.end(),
        [&](const Vector2d& b) { return (b - f.point).norm() < o_.exploration.dead_end_radius; });
    if (!dead) all.push_back(f);
  }
  if (!o_.episodic || !recalled_.recall || all.empty()) return all;
  PruneQuery q;
  q.episode_id = task_.episode_id;
  q.frontiers = all;
  q.instruction = task_.instruction;
  q.explore = recalled_.recall->explore || recalled_.goal_failed;
  q.recalled_episode_id = recalled_.recall->selected_episode_id;
  for (const Evidence& e : recalled_.recall->evidence) q.recalled_poses.push_back(e.region.pose);
  q.target = recalled_.recall->target;
  ++result_.prunes;
  auto r = client_.PruneFrontiers(q, o_.call);
  if (!r.ok()) {
    *note += "; pruning failed: " + r.status().message();
    return all;
  }
  *note += "; pruning kept " + std::to_string(r->kept.size()) + "/" + std::to_string(all.size());
  return r->kept.empty() ? all : r->kept;
}

Status TaskRun::Store(const Frame& f, const Decision& d) {
  Observation obs;
  obs.episode_id = task_.episode_id;
  obs.step = step_;
  obs.stamp_ns = f.stamp_ns;
  obs.pose = f.pose;
  obs.intrinsics = f.intrinsics;
  obs.rgb = view_;
  auto depth = EncodeDepth(MatOf(f.depth_m), ImageEncoding::kPng16Mm);
  if (!depth.ok()) return depth.status();
  obs.depth = std::move(*depth);
  for (const Detection& det : f.detections) {
    Region r;
    // "red armchair": himmd keeps the colour as the instance's attribute, so a description
    // ("the red armchair") is matched against it.
    r.label = det.colour.empty() ? det.category : det.colour + " " + det.category;
    r.score = det.score;
    r.box = det.box;
    obs.regions.push_back(std::move(r));
  }
  if (!f.room.empty()) {
    Region r;
    r.label = f.room;
    r.score = f.room_score;
    r.box = {0, 0, static_cast<float>(f.intrinsics.width), static_cast<float>(f.intrinsics.height)};
    obs.regions.push_back(std::move(r));
  }
  obs.cognitive_state = acting_;
  obs.decision_log = d.text;
  auto r = client_.Ingest(obs, o_.call);
  return r.ok() ? Status::Ok() : r.status();
}

Decision TaskRun::WithNotes(Decision d) {
  if (!rules_note_.empty()) {
    d.text = rules_note_ +
             (rules_.applied.empty() ? "" : " (" + std::to_string(rules_.applied.size()) + ")") +
             "; " + d.text;
    rules_note_.clear();
  }
  if (!memory_note_.empty()) {
    d.text = memory_note_ + "; " + d.text;
    memory_note_.clear();
  }
  if (!map_note_.empty()) {
    d.text = map_note_ + "; " + d.text;
    map_note_.clear();
  }
  if (motion_.bumped) d.text = "bumped; " + d.text;
  return d;
}

}  // namespace himm::agent
