#include "himm/agent/agent.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "himm/common/grid_path.h"
#include "himm/common/image_codec.h"

namespace himm::agent {
namespace {

using Eigen::Vector2d;
constexpr double kInf = std::numeric_limits<double>::infinity();
// A frontier counts as reached this close to its representative point (metres).
constexpr double kFrontierReach = 0.5;
// Exploration also heads for floor seen only from afar (free, not explored from within the
// map's explored radius): clusters of at least this many cells, with ids from kFloorIds.
constexpr int kMinFloorCells = 30;
constexpr double kFloorPenalty = 2.0;  // metres of path
// Views of an object from farther away say nothing of the room it is in (metres).
constexpr double kRoomViewDistance = 1.5;
constexpr uint32_t kFloorIds = 1'000'000;

std::string FrontierName(const Frontier& f) {
  return f.id >= kFloorIds ? "floor seen from afar" : "frontier " + std::to_string(f.id);
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Whether `text` names `word` as whole words (case-insensitive).
bool Mentions(const std::string& text, const std::string& word) {
  if (word.empty()) return false;
  const std::string t = Lower(text), w = Lower(word);
  for (size_t at = t.find(w); at != std::string::npos; at = t.find(w, at + 1)) {
    const bool start = at == 0 || !std::isalpha(static_cast<unsigned char>(t[at - 1]));
    const size_t end = at + w.size();
    const bool stop = end >= t.size() || !std::isalpha(static_cast<unsigned char>(t[end])) ||
                      (t[end] == 's' && (end + 1 >= t.size() ||
                                         !std::isalpha(static_cast<unsigned char>(t[end + 1]))));
    if (start && stop) return true;
  }
  return false;
}

std::string Fixed(double v, int digits = 1) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

std::string At(const Vector2d& p) { return "(" + Fixed(p.x()) + ", " + Fixed(p.y()) + ")"; }

double Wrap(double a) { return std::remainder(a, 2 * M_PI); }

double YawOf(const Pose& p) {
  const Eigen::Vector3d z = p.orientation * Eigen::Vector3d::UnitZ();
  return std::atan2(z.y(), z.x());
}

// What the instruction asks for.
enum class Ask { kFind, kColour, kRoom };

Ask AskOf(const Task& task) {
  if (task.kind != TaskKind::kEqa) return Ask::kFind;
  const std::string q = Lower(task.instruction);
  if (q.find("colo") != std::string::npos) return Ask::kColour;
  return Ask::kRoom;
}

struct Vote {
  std::string value;
  double distance = 0;
  uint32_t step = 0;
};

// An object the agent has seen: sightings of one category merged by position.
struct Hypothesis {
  std::string category;
  Vector2d xy = Vector2d::Zero();
  double weight = 0;
  float best_score = 0;
  uint32_t last_seen = 0;
  std::vector<Vote> colours, rooms;
  bool rejected = false;
};

// The majority of the votes cast within `max_distance`; empty when there are none.
std::string Majority(const std::vector<Vote>& votes, double max_distance, int* count) {
  std::map<std::string, double> tally;
  int n = 0;
  for (const Vote& v : votes) {
    if (v.distance > max_distance || v.value.empty()) continue;
    tally[v.value] += 1.0 + 1e-3 / (1.0 + v.distance);  // ties go to the closer views
    ++n;
  }
  if (count != nullptr) *count = n;
  std::string best;
  double best_w = 0;
  for (const auto& [value, w] : tally) {
    if (w > best_w) {
      best_w = w;
      best = value;
    }
  }
  return best;
}

// The rules of semantic memory as the agent applies them.
struct RulePolicy {
  bool verify_close = false;           // verify_target: look from close before deciding
  bool check_answer = false;           // check_ready_to_answer: several close views agree
  std::vector<std::string> landmarks;  // select_frontier suggestions naming the target
  std::vector<std::string> applied;
};

RulePolicy ReadRules(const RuleQueryResult& result, const std::string& target,
                     float min_similarity) {
  RulePolicy p;
  for (const ScoredRule& s : result.rules) {
    if (s.similarity < min_similarity) continue;
    const Rule& r = s.rule;
    const std::string text = "[" + r.key + "] " + RuleText(r);
    if (r.key == "verify_target") {
      p.verify_close = true;
    } else if (r.key == "check_ready_to_answer") {
      p.check_answer = true;
    } else if (r.key == "select_frontier" && Mentions(r.when, target) && r.support >= 2) {
      // Landmarks one episode saw are often that house's furniture; those seen on the way
      // to this kind of target in several episodes are what generalises.
      p.landmarks.push_back(r.then);
    } else {
      continue;  // keyed to something this agent does not decide, or about another target
    }
    p.applied.push_back(text);
  }
  return p;
}

// Navigation on the agent's occupancy map: cells close to obstacles are blocked or dear, unknown
// cells cost more than free ones (the robot prefers known floor but may plan through the unseen),
// and the grid grows to hold goals outside the map.
class Planner {
 public:
  // `bumps`: where the bumper found obstacles the camera did not show (too low or too near).
  Planner(const OccupancyMap& map, const Vector2d& robot, const std::vector<Vector2d>& extra,
          const std::vector<Vector2d>& bumps)
      : cell_(map.options().cell_size) {
    Vector2d lo = map.origin(), hi = map.origin() + cell_ * Vector2d(map.width(), map.height());
    for (const Vector2d& p : extra) {
      lo = lo.cwiseMin(p - Vector2d::Constant(2.0));
      hi = hi.cwiseMax(p + Vector2d::Constant(2.0));
    }
    lo = lo.cwiseMin(robot - Vector2d::Constant(1.0));
    hi = hi.cwiseMax(robot + Vector2d::Constant(1.0));
    const cv::Point offset(static_cast<int>(std::floor((map.origin().x() - lo.x()) / cell_)),
                           static_cast<int>(std::floor((map.origin().y() - lo.y()) / cell_)));
    origin_ = map.origin() - cell_ * Vector2d(offset.x, offset.y);
    const int cols = static_cast<int>(std::ceil((hi.x() - origin_.x()) / cell_)) + 1;
    const int rows = static_cast<int>(std::ceil((hi.y() - origin_.y()) / cell_)) + 1;
    cv::Mat occupied = cv::Mat::zeros(rows, cols, CV_8UC1);
    cost_ = cv::Mat(rows, cols, CV_32FC1, cv::Scalar(kUnknownCost));
    const cv::Mat& cells = map.cells();
    for (int y = 0; y < cells.rows; ++y) {
      for (int x = 0; x < cells.cols; ++x) {
        const auto s = static_cast<CellState>(cells.at<uint8_t>(y, x));
        const cv::Point c(x + offset.x, y + offset.y);
        if (s == CellState::kFree) cost_.at<float>(c) = 1.0f;
        if (s == CellState::kOccupied) occupied.at<uint8_t>(c) = 1;
      }
    }
    for (const Vector2d& b : bumps) {
      if (OnGrid(occupied, Cell(b))) occupied.at<uint8_t>(Cell(b)) = 1;
    }
    // A cost map: cells within kBlocked of an obstacle cannot be entered, cells nearer than
    // kClearance cost more the nearer they are — paths keep clear of walls where they can
    // and squeeze through a narrow door where they must (the bumper catches the rest).
    cv::Mat distance;
    cv::Mat not_occupied = occupied == 0;
    cv::distanceTransform(not_occupied, distance, cv::DIST_L2, 3);
    for (int y = 0; y < rows; ++y) {
      for (int x = 0; x < cols; ++x) {
        const double d = distance.at<float>(y, x) * cell_;
        float& c = cost_.at<float>(y, x);
        if (d < kBlocked) {
          c = std::numeric_limits<float>::infinity();
        } else if (d < kClearance) {
          c *= static_cast<float>(1.0 + 6.0 * (kClearance - d) / (kClearance - kBlocked));
        }
      }
    }
    // The robot may always leave where it stands, even within the clearance of an obstacle.
    robot_ = Cell(robot);
    const int r = static_cast<int>(std::ceil(kClearance / cell_));
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        const cv::Point c(robot_.x + dx, robot_.y + dy);
        // Where the robot stands is no obstacle, whatever noisy depth said.
        const bool under = std::abs(dx) <= 1 && std::abs(dy) <= 1;
        if (OnGrid(cost_, c) && (under || !occupied.at<uint8_t>(c)) &&
            !std::isfinite(cost_.at<float>(c))) {
          cost_.at<float>(c) = 2.0f;
        }
      }
    }
  }

  cv::Point Cell(const Vector2d& xy) const {
    return {static_cast<int>(std::floor((xy.x() - origin_.x()) / cell_)),
            static_cast<int>(std::floor((xy.y() - origin_.y()) / cell_))};
  }
  Vector2d Centre(cv::Point c) const { return origin_ + cell_ * Vector2d(c.x + 0.5, c.y + 0.5); }

  // Path metres from the robot to every cell.
  const cv::Mat& FromRobot() {
    if (from_robot_.empty()) from_robot_ = DistanceField(cost_, {robot_});
    return from_robot_;
  }
  // Path metres from the robot to the nearest cell within `radius` of `xy`.
  double PathLengthTo(const Vector2d& xy, double radius) {
    const cv::Point c = Cell(xy);
    const int r = static_cast<int>(std::ceil(radius / cell_));
    double best = kInf;
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        const cv::Point n(c.x + dx, c.y + dy);
        if (OnGrid(cost_, n) && (Centre(n) - xy).norm() <= radius) {
          best = std::min(best, static_cast<double>(FromRobot().at<float>(n)) * cell_);
        }
      }
    }
    return best;
  }

  // Floor seen only from afar: each cluster of at least `min_cells` free cells no camera has
  // explored from close, represented by its cell nearest to the robot along a path. Ids
  // count up from kFloorIds.
  std::vector<Frontier> UnexploredFloor(const OccupancyMap& map, int min_cells) {
    cv::Mat mask = (map.cells() == static_cast<uint8_t>(CellState::kFree)) & (map.explored() == 0);
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    std::vector<Frontier> out(static_cast<size_t>(std::max(0, n - 1)));
    std::vector<double> best(out.size(), kInf);
    const double c = map.options().cell_size;
    for (int y = 0; y < labels.rows; ++y) {
      for (int x = 0; x < labels.cols; ++x) {
        const int label = labels.at<int>(y, x);
        if (label == 0 || stats.at<int>(label, cv::CC_STAT_AREA) < min_cells) continue;
        const Vector2d p = map.origin() + c * Vector2d(x + 0.5, y + 0.5);
        const cv::Point pc = Cell(p);
        const double d = OnGrid(cost_, pc) ? FromRobot().at<float>(pc) * cell_ : kInf;
        const size_t i = static_cast<size_t>(label - 1);
        if (d < best[i]) {
          best[i] = d;
          out[i].point = p;
          out[i].cells = static_cast<uint32_t>(stats.at<int>(label, cv::CC_STAT_AREA));
        }
      }
    }
    std::vector<Frontier> found;
    for (size_t i = 0; i < out.size(); ++i) {
      if (!std::isfinite(best[i])) continue;
      out[i].id = kFloorIds + static_cast<uint32_t>(found.size());
      out[i].centroid = out[i].point;
      found.push_back(out[i]);
    }
    return found;
  }

  struct Step {
    bool ok = false;       // a path exists
    bool reached = false;  // the robot is within the goal radius
    double turn = 0, forward = 0;
    double distance = kInf;  // path metres left
  };
  // The next drive toward any point within `radius` of `goal`.
  Step Toward(const Vector2d& robot, double yaw, const Vector2d& goal, double radius,
              double step_length) const {
    Step s;
    if ((robot - goal).norm() <= radius) {
      s.ok = s.reached = true;
      s.distance = 0;
      return s;
    }
    std::vector<cv::Point> sources;
    const int r = static_cast<int>(std::ceil(radius / cell_));
    const cv::Point g = Cell(goal);
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        const cv::Point c(g.x + dx, g.y + dy);
        if (OnGrid(cost_, c) && (Centre(c) - goal).norm() <= radius) sources.push_back(c);
      }
    }
    const cv::Mat field = DistanceField(cost_, sources);
    const std::vector<cv::Point> path = DescendField(field, robot_);
    if (path.empty()) return s;
    s.ok = true;
    s.distance = field.at<float>(robot_) * cell_;
    const size_t ahead = std::min(path.size() - 1, static_cast<size_t>(step_length / cell_));
    const Vector2d wp = ahead == 0 ? goal : Centre(path[ahead]);
    const Vector2d d = wp - robot;
    s.turn = Wrap(std::atan2(d.y(), d.x()) - yaw);
    s.forward = std::abs(s.turn) > 0.9 ? 0.0 : std::min(step_length, d.norm());
    if (path.size() <= 2) s.reached = s.forward < 0.05;
    return s;
  }

 private:
  static constexpr float kUnknownCost = 1.5f;
  static constexpr double kBlocked = 0.15;  // metres from an obstacle's cell centre
  static constexpr double kClearance = 0.35;
  double cell_;
  Vector2d origin_;
  cv::Mat cost_;
  cv::Point robot_;
  cv::Mat from_robot_;
};

struct Decision {
  double turn = 0, forward = 0;
  bool stop = false;      // the task ends here
  bool declared = false;  // ... with the target declared reached or an answer given
  std::string text;
};

class TaskRun {
 public:
  TaskRun(client::Client& client, Robot& robot, const AgentOptions& o, const Task& task)
      : client_(client), robot_(robot), o_(o), task_(task), ask_(AskOf(task)) {
    result_.map.emplace(o.map);
  }

  Result<TaskResult> Run() {
    auto dec = client_.Decompose(task_.instruction, o_.call);
    if (!dec.ok()) return dec.status();
    result_.decomposition = *dec;
    target_ = dec->target_object;
    for (const std::string& a : dec->attributes) {
      if (want_colour_.empty()) want_colour_ = Lower(a);
    }
    // The room the target must be in; not when the room is what is asked.
    if (!dec->relative_areas.empty() && ask_ != Ask::kRoom)
      want_room_ = Lower(dec->relative_areas.front());
    if (o_.semantic) LoadRules();

    Episode e;
    e.episode_id = task_.episode_id;
    e.environment_id = task_.environment_id;
    e.robot_id = task_.robot_id;
    e.task_kind = task_.kind;
    e.instruction = task_.instruction;
    e.category = task_.category;
    e.split = task_.split;
    e.ground_truth_answer = task_.ground_truth_answer;
    e.ground_truth_trajectory = task_.ground_truth_trajectory;
    if (auto begun = client_.BeginEpisode(e, o_.call); !begun.ok()) return begun.status();

    for (step_ = 0; step_ < o_.max_steps; ++step_) {
      const Frame frame = robot_.Sense();
      // Encoded once: stored with the step and sent with any recall it makes.
      auto view = EncodeRgb(frame.bgr, ImageEncoding::kJpeg);
      if (!view.ok()) return view.status();
      view_ = std::move(*view);
      Perceive(frame);
      if (step_ == 0 && o_.episodic) RecallMemory(frame, "start of the task");
      Decision d = Decide(frame);
      if (step_ + 1 == o_.max_steps && !d.stop) {
        d = OutOfSteps();
      }
      if (Status st = Store(frame, d); !st.ok()) return st;
      result_.log.push_back({step_, acting_, position_, d.text});
      if (d.stop) {
        result_.stopped = d.declared;
        break;
      }
      const MotionResult m = robot_.Move(d.turn, d.forward);
      result_.odometry_length += m.moved;
      bumped_ = m.bumped;
      bumps_in_a_row_ = m.bumped ? bumps_in_a_row_ + 1 : 0;
      if (m.bumped) {
        // The obstacle is just ahead of the robot's disc.
        const double heading = yaw_ + d.turn;
        const Vector2d at =
            position_ + (m.moved + 0.25) * Vector2d(std::cos(heading), std::sin(heading));
        bumps_.push_back(at);
      }
    }
    result_.steps = static_cast<uint32_t>(result_.log.size());
    Outcome out;
    out.success = result_.stopped;
    out.answer = result_.answer;
    out.path_length = result_.odometry_length;
    if (auto ended = client_.EndEpisode(task_.episode_id, out, 0, o_.call); !ended.ok()) {
      return ended.status();
    }
    return std::move(result_);
  }

 private:
  void LoadRules() {
    RuleQuery q;
    q.question = task_.instruction;
    q.k = o_.rules_k;
    auto r = client_.QueryRules(q, o_.call);
    if (!r.ok()) {
      rules_note_ = "rules unavailable: " + r.status().message();
      return;
    }
    rules_ = ReadRules(*r, target_, o_.min_rule_similarity);
    result_.rules = rules_.applied;
    rules_note_ = std::to_string(r->rules.size()) + " rules retrieved, " +
                  std::to_string(rules_.applied.size()) + " applied";
  }

  double AnswerDistance() const {
    return rules_.check_answer || rules_.verify_close ? o_.close_distance : o_.verify_distance;
  }
  double VerifyDistance() const {
    return rules_.verify_close ? o_.close_distance : o_.verify_distance;
  }
  int AnswerVotes() const { return rules_.check_answer ? o_.rule_answer_votes : o_.answer_votes; }

  void Perceive(const Frame& f) {
    position_ = f.pose.position.head<2>();
    yaw_ = YawOf(f.pose);
    // A frame the map refuses (a pose or depth out of range) is left out of the map and said
    // so in the step's decision; the robot carries on.
    if (const Status s = result_.map->Integrate(f.pose, f.intrinsics, f.depth_m); !s.ok()) {
      ++result_.map_refusals;
      map_note_ = "frame left out of the map (" + s.message() + ")";
    }
    seen_now_.clear();
    if (f.room != last_room_) {
      room_changed_ = !last_room_.empty();
      last_room_ = f.room;
    }
    const Eigen::Matrix3d r = f.pose.orientation.toRotationMatrix();
    const Intrinsics& k = f.intrinsics;
    for (const Detection& d : f.detections) {
      // Depth at the middle of the box: the median of the readings in its central half.
      const int x0 = static_cast<int>(d.box.x + d.box.width * 0.25f);
      const int y0 = static_cast<int>(d.box.y + d.box.height * 0.25f);
      const cv::Rect roi = cv::Rect(x0, y0, std::max(1, static_cast<int>(d.box.width * 0.5f)),
                                    std::max(1, static_cast<int>(d.box.height * 0.5f))) &
                           cv::Rect(0, 0, f.depth_m.cols, f.depth_m.rows);
      std::vector<float> z;
      for (int y = roi.y; y < roi.y + roi.height; ++y) {
        for (int x = roi.x; x < roi.x + roi.width; ++x) {
          if (f.depth_m.at<float>(y, x) > 0) z.push_back(f.depth_m.at<float>(y, x));
        }
      }
      if (z.empty()) continue;
      std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
      const double depth = z[z.size() / 2];
      const double u = d.box.x + d.box.width / 2, v = d.box.y + d.box.height / 2;
      const Eigen::Vector3d cam((u - k.cx) / k.fx * depth, (v - k.cy) / k.fy * depth, depth);
      const Vector2d xy = (f.pose.position + r * cam).head<2>();
      const double distance = (xy - position_).norm();
      Hypothesis* h = nullptr;
      for (Hypothesis& c : objects_) {
        if (c.category == d.category && (c.xy - xy).norm() < 1.2) h = &c;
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

  bool SeenNow(const Hypothesis& h) const {
    const size_t i = static_cast<size_t>(&h - objects_.data());
    return std::find(seen_now_.begin(), seen_now_.end(), i) != seen_now_.end();
  }

  bool IsTarget(const Hypothesis& h) const {
    return !h.rejected && h.best_score >= o_.min_detection_score && Mentions(h.category, target_);
  }

  // Recalls with this step's view, view_.
  void RecallMemory(const Frame& f, const std::string& why) {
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
    last_recall_step_ = step_;
    auto r = client_.Recall(q, o_.call);
    if (!r.ok()) {
      memory_note_ = "recall (" + why + ") failed: " + r.status().message();
      return;
    }
    size_t verified = 0;
    for (const RecallCandidate& c : r->candidates) verified += c.verified ? 1 : 0;
    memory_note_ = "recall (" + why + "): " + std::to_string(r->candidates.size()) +
                   " candidates, " + std::to_string(verified) + " verified";
    if (r->selected_episode_id.empty() || r->selected_episode_id == stale_episode_) {
      memory_note_ += ", nothing selected";
      return;
    }
    recall_ = *r;
    memory_note_ += ", episode " + r->selected_episode_id +
                    ", I_explore=" + (r->explore ? "1" : "0") + " (" + r->explore_reason + ")";
    if (!r->explore && r->target) {
      goal_ = r->target->head<2>();
      goal_look_ = 0;
      result_.recall_goal = true;
      memory_note_ += ", goal " + At(*goal_);
    }
  }

  // The frontiers exploration may choose from: the map's, less those that led nowhere, and,
  // with a recall, those frontier pruning keeps.
  std::vector<Frontier> CandidateFrontiers(Planner& plan, std::string* note) {
    std::vector<Frontier> all;
    std::vector<Frontier> found = result_.map->frontiers();
    for (const Frontier& f : plan.UnexploredFloor(*result_.map, kMinFloorCells)) found.push_back(f);
    for (const Frontier& f : found) {
      bool dead = false;
      for (const Vector2d& b : dead_ends_) dead = dead || (b - f.point).norm() < 0.6;
      if (!dead) all.push_back(f);
    }
    if (!o_.episodic || !recall_ || all.empty()) return all;
    PruneQuery q;
    q.episode_id = task_.episode_id;
    q.frontiers = all;
    q.instruction = task_.instruction;
    q.explore = recall_->explore || goal_failed_;
    q.recalled_episode_id = recall_->selected_episode_id;
    for (const Evidence& e : recall_->evidence) q.recalled_poses.push_back(e.region.pose);
    q.target = recall_->target;
    ++result_.prunes;
    auto r = client_.PruneFrontiers(q, o_.call);
    if (!r.ok()) {
      *note += "; pruning failed: " + r.status().message();
      return all;
    }
    *note += "; pruning kept " + std::to_string(r->kept.size()) + "/" + std::to_string(all.size());
    return r->kept.empty() ? all : r->kept;
  }

  Decision Drive(Planner::Step s, const std::string& what) {
    Decision d;
    d.turn = s.turn;
    d.forward = s.forward;
    d.text = what + ", " + Fixed(s.distance) + " m to go";
    return d;
  }

  // No progress over the last steps while driving somewhere, or the bumper keeps stopping
  // the robot.
  bool Stuck() {
    if (bumps_in_a_row_ >= 3) {
      bumps_in_a_row_ = 0;
      recent_.clear();
      return true;
    }
    recent_.push_back(position_);
    if (recent_.size() > 8) recent_.pop_front();
    return recent_.size() == 8 && (recent_.front() - recent_.back()).norm() < 0.2;
  }

  Decision Explore(const Frame& f) {
    Decision d;
    // Re-entering known space: a new room since the last recall.
    if (o_.episodic && room_changed_ && !goal_ &&
        static_cast<int>(step_ - last_recall_step_) >= o_.recall_cooldown_steps) {
      RecallMemory(f, "entered the " + last_room_);
    }
    room_changed_ = false;
    if (step_ < 3 && !goal_) {
      d.turn = M_PI / 2;
      d.text = "look around";
      return d;
    }
    Planner plan(*result_.map, position_,
                 goal_ ? std::vector<Vector2d>{*goal_} : std::vector<Vector2d>{}, bumps_);
    if (goal_) {
      Planner::Step s = plan.Toward(position_, yaw_, *goal_, 1.0, o_.step_length);
      if (!s.ok || Stuck()) {
        GiveUpGoal("the recalled target cannot be reached");
      } else if (!s.reached) {
        return Drive(s, "go to the recalled " + target_ + " at " + At(*goal_));
      } else if (goal_look_ < 4) {
        ++goal_look_;
        d.turn = M_PI / 2;
        d.text = "at the recalled " + target_ + ": look around";
        return d;
      } else {
        GiveUpGoal("the " + target_ + " is not where episode " + recall_->selected_episode_id +
                   " saw it");
      }
    }
    std::string note;
    // Floor seen from afar is a goal until it is explored.
    const bool have =
        frontier_ &&
        (frontier_->id >= kFloorIds
             ? !result_.map->Explored(frontier_->point)
             : std::any_of(result_.map->frontiers().begin(), result_.map->frontiers().end(),
                           [&](const Frontier& f) { return f.id == frontier_->id; }));
    if (!have || frontier_steps_ > 25) frontier_.reset();
    if (frontier_) {
      Planner::Step s =
          plan.Toward(position_, yaw_, frontier_->point, kFrontierReach, o_.step_length);
      if (!s.ok || s.reached || Stuck()) {
        // Reached without the frontier clearing, or unreachable: do not pick it again.
        dead_ends_.push_back(frontier_->point);
        frontier_.reset();
      } else {
        ++frontier_steps_;
        return Drive(s, "explore " + FrontierName(*frontier_) + " at " + At(frontier_->point));
      }
    }
    const std::vector<Frontier> candidates = CandidateFrontiers(plan, &note);
    double best = kInf;
    std::string why;
    size_t unreachable = 0;
    for (const Frontier& fr : candidates) {
      double cost = plan.PathLengthTo(fr.point, kFrontierReach);
      if (!std::isfinite(cost)) {
        ++unreachable;
        continue;
      }
      std::string favour;
      for (const Hypothesis& h : objects_) {
        if ((h.xy - fr.point).norm() > o_.landmark_radius) continue;
        for (const std::string& l : rules_.landmarks) {
          if (Mentions(l, h.category)) favour = h.category;
        }
      }
      if (!favour.empty()) cost -= o_.landmark_bonus;
      // Floor seen from afar is worth a look, after the frontiers to unknown space nearby.
      if (fr.id >= kFloorIds) cost += kFloorPenalty;
      if (cost < best) {
        best = cost;
        frontier_ = fr;
        why = favour.empty() ? "nearest" : "toward the " + favour + " (rule)";
      }
    }
    if (!frontier_) {
      recent_.clear();
      note += "; " + std::to_string(result_.map->frontiers().size()) + " frontiers, " +
              std::to_string(dead_ends_.size()) + " given up on, " + std::to_string(unreachable) +
              " unreachable";
      if (step_ < 8) {  // the map may not show frontiers yet
        d.turn = M_PI / 2;
        d.text = "no frontier yet: look around" + note;
        return d;
      }
      if (!dead_ends_.empty() && retries_ < 2) {
        // Frontiers given up on may be reachable from here: try them once more.
        ++retries_;
        dead_ends_.clear();
        d.turn = M_PI / 2;
        d.text = "no frontier left: look around and retry the ones given up on" + note;
        return d;
      }
      return Finish("nothing left to explore" + note);
    }
    frontier_steps_ = 0;
    recent_.clear();
    Planner::Step s =
        plan.Toward(position_, yaw_, frontier_->point, kFrontierReach, o_.step_length);
    return Drive(s, "select_frontier: " + FrontierName(*frontier_) + " at " + At(frontier_->point) +
                        " (" + why + ", " + std::to_string(candidates.size()) + " candidates" +
                        note + ")");
  }

  void GiveUpGoal(const std::string& why) {
    memory_note_ = "memory stale: " + why;
    goal_.reset();
    goal_failed_ = true;
    result_.recall_stale = true;
    if (recall_) stale_episode_ = recall_->selected_episode_id;
    recall_.reset();
    recent_.clear();
  }

  Decision Finish(const std::string& why) {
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

  Decision OutOfSteps() {
    Decision d = Finish("out of steps");
    if (ask_ == Ask::kFind) d.stop = false;
    return d;
  }

  Hypothesis* Candidate() {
    if (candidate_ >= 0) return &objects_[static_cast<size_t>(candidate_)];
    return nullptr;
  }

  void Reject(Hypothesis* h, const std::string& why, Decision* d) {
    h->rejected = true;
    candidate_ = -1;
    state_ = CognitiveState::kExploration;
    d->text = "verify_target: rejected the " + h->category + " at " + At(h->xy) + ": " + why;
    recent_.clear();
  }

  Decision Decide(const Frame& f) {
    Decision d;
    acting_ = state_;
    if (state_ == CognitiveState::kExploration) {
      double nearest = kInf;
      for (size_t i = 0; i < objects_.size(); ++i) {
        const Hypothesis& h = objects_[i];
        if (!IsTarget(h)) continue;
        const double dist = (h.xy - position_).norm();
        if (dist < nearest) {
          nearest = dist;
          candidate_ = static_cast<int>(i);
        }
      }
      if (candidate_ < 0) {
        d = Explore(f);
        return WithNotes(d);
      }
      state_ = CognitiveState::kTargetVerification;
      unseen_ = 0;
      recent_.clear();
    }
    Hypothesis* h = Candidate();
    acting_ = state_;
    const double dist = (h->xy - position_).norm();
    Planner plan(*result_.map, position_, {h->xy}, bumps_);
    if (state_ == CognitiveState::kTargetVerification) {
      if (dist > VerifyDistance()) {
        Planner::Step s =
            plan.Toward(position_, yaw_, h->xy, VerifyDistance() * 0.9, o_.step_length);
        if (!s.ok || Stuck()) {
          Reject(h, "cannot get close enough", &d);
          return WithNotes(d);
        }
        return WithNotes(
            Drive(s, "verify_target: approach the " + h->category + " at " + At(h->xy)));
      }
      if (!SeenNow(*h)) {
        if (++unseen_ > 3) {
          Reject(h, "not seen from close", &d);
          return WithNotes(d);
        }
        const Vector2d to = h->xy - position_;
        d.turn = Wrap(std::atan2(to.y(), to.x()) - yaw_);
        d.text = "verify_target: face the " + h->category + " at " + At(h->xy);
        return WithNotes(d);
      }
      int n = 0;
      const std::string colour = Majority(h->colours, VerifyDistance(), &n);
      // The place classifier reads the camera's room, not the object's: only views from
      // close count, and the target is rejected only when none of at least two says the room
      // asked for.
      int room_views = 0;
      const std::string room = Majority(h->rooms, kRoomViewDistance, &room_views);
      const bool room_seen = std::any_of(h->rooms.begin(), h->rooms.end(), [&](const Vote& v) {
        return v.distance <= kRoomViewDistance && v.value == want_room_;
      });
      if (!want_colour_.empty() && !colour.empty() && colour != want_colour_) {
        Reject(h, "it is " + colour + ", not " + want_colour_, &d);
        return WithNotes(d);
      }
      if (!want_room_.empty() && room_views >= 2 && !room_seen) {
        Reject(h, "it is in the " + room + ", not the " + want_room_, &d);
        return WithNotes(d);
      }
      state_ = CognitiveState::kTargetApproaching;
      recent_.clear();
      d.text = "verify_target: the " + (colour.empty() ? "" : colour + " ") + h->category + " at " +
               At(h->xy) + " is the target";
      const Vector2d to = h->xy - position_;
      d.turn = Wrap(std::atan2(to.y(), to.x()) - yaw_);
      return WithNotes(d);
    }
    const double approach =
        ask_ == Ask::kFind ? o_.stop_distance : std::min(AnswerDistance(), o_.verify_distance);
    if (state_ == CognitiveState::kTargetApproaching) {
      acting_ = state_;
      Planner::Step s = plan.Toward(position_, yaw_, h->xy, approach, o_.step_length);
      if (s.ok && !s.reached && dist > approach && !Stuck()) {
        return WithNotes(Drive(s, "approach_target: the " + h->category + " at " + At(h->xy)));
      }
      state_ = CognitiveState::kCheckReadyToAnswer;
      checks_ = 0;
    }
    acting_ = CognitiveState::kCheckReadyToAnswer;
    // Check ready to answer.
    if (ask_ == Ask::kFind) {
      d.stop = d.declared = true;
      d.text = "check_ready_to_answer: at the " + h->category + " (" + Fixed(dist) + " m): done";
      return WithNotes(d);
    }
    int n = 0;
    const std::vector<Vote>& votes = ask_ == Ask::kColour ? h->colours : h->rooms;
    std::string answer;
    if (AnswerVotes() <= 1) {
      // The latest view within reach answers.
      for (auto it = votes.rbegin(); it != votes.rend(); ++it) {
        if (it->distance <= AnswerDistance()) {
          answer = it->value;
          n = 1;
          break;
        }
      }
    } else {
      answer = Majority(votes, AnswerDistance(), &n);
    }
    if (n >= AnswerVotes() || checks_ >= 6) {
      if (answer.empty()) answer = Majority(votes, kInf, nullptr);
      result_.answer = answer;
      d.stop = d.declared = true;
      d.text = "check_ready_to_answer: " + std::to_string(n) + " view(s) within " +
               Fixed(AnswerDistance()) + " m say " + answer + "; answer";
      return WithNotes(d);
    }
    ++checks_;
    const Vector2d to = h->xy - position_;
    d.turn = Wrap(std::atan2(to.y(), to.x()) - yaw_) + (checks_ % 2 ? 0.25 : -0.25);
    d.text = "check_ready_to_answer: " + std::to_string(n) + "/" + std::to_string(AnswerVotes()) +
             " views agree; look again";
    return WithNotes(d);
  }

  Decision WithNotes(Decision d) {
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
    if (bumped_) d.text = "bumped; " + d.text;
    return d;
  }

  Status Store(const Frame& f, const Decision& d) {
    Observation obs;
    obs.episode_id = task_.episode_id;
    obs.step = step_;
    obs.stamp_ns = f.stamp_ns;
    obs.pose = f.pose;
    obs.intrinsics = f.intrinsics;
    obs.rgb = view_;
    auto depth = EncodeDepth(f.depth_m, ImageEncoding::kPng16Mm);
    if (!depth.ok()) return depth.status();
    obs.depth = std::move(*depth);
    for (const Detection& det : f.detections) {
      Region r;
      r.label = det.category;
      r.score = det.score;
      r.box = det.box;
      obs.regions.push_back(std::move(r));
    }
    if (!f.room.empty()) {
      Region r;
      r.label = f.room;
      r.score = f.room_score;
      r.box = {0, 0, static_cast<float>(f.intrinsics.width),
               static_cast<float>(f.intrinsics.height)};
      obs.regions.push_back(std::move(r));
    }
    obs.cognitive_state = acting_;
    obs.decision_log = d.text;
    auto r = client_.Ingest(obs, o_.call);
    return r.ok() ? Status::Ok() : r.status();
  }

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
  Vector2d position_ = Vector2d::Zero();
  double yaw_ = 0;
  bool bumped_ = false;
  int bumps_in_a_row_ = 0;
  std::string last_room_;
  bool room_changed_ = false;
  uint32_t last_recall_step_ = 0;
  std::vector<Hypothesis> objects_;
  std::vector<size_t> seen_now_;
  CognitiveState state_ = CognitiveState::kExploration;
  // The state the step's decision was taken in (a step may end in the next state).
  CognitiveState acting_ = CognitiveState::kExploration;
  int candidate_ = -1;
  int unseen_ = 0;
  int checks_ = 0;
  std::optional<RecallResult> recall_;
  std::optional<Vector2d> goal_;
  int goal_look_ = 0;
  bool goal_failed_ = false;
  std::string stale_episode_;
  std::optional<Frontier> frontier_;
  int frontier_steps_ = 0;
  std::vector<Vector2d> dead_ends_;
  int retries_ = 0;
  std::deque<Vector2d> recent_;
  std::vector<Vector2d> bumps_;
  Image view_;  // this step's colour image, JPEG
};

}  // namespace

Agent::Agent(client::Client& client, Robot& robot, AgentOptions options)
    : client_(client), robot_(robot), o_(std::move(options)) {}

Result<TaskResult> Agent::Run(const Task& task) {
  TaskRun run(client_, robot_, o_, task);
  return run.Run();
}

}  // namespace himm::agent
