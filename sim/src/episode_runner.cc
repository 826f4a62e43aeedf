#include "himm/sim/episode_runner.h"

#include <cmath>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "himm/common/clock.h"
#include "himm/common/occupancy_grid.h"

namespace himm::sim {
namespace {

using nlohmann::json;

// JSON has no infinity: an unreachable distance is written as null.
json Metres(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
double MetresFrom(const json& j) {
  return j.is_null() ? std::numeric_limits<double>::infinity() : j.get<double>();
}

std::string EpisodeId(const EpisodePlan& p, int subtask) {
  std::string id =
      p.house_id + "-e" + std::to_string(p.episode) + "-" + std::string(ToString(p.kind));
  if (p.kind == TaskKind::kGoat) id += "-" + std::to_string(subtask + 1);
  if (p.repeat > 0) id += "-r" + std::to_string(p.repeat);
  return id;
}

// The house plan with the robot's true path (blue), start (green), stop (red) and the task's
// targets (outlined in magenta).
void WriteTrajectoryPng(const House& house, const SimTask& task,
                        const std::vector<Eigen::Vector2d>& path, const std::string& file) {
  constexpr int kPpm = 40;
  cv::Mat img = house.RenderPlan(kPpm);
  auto px = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(p.x() * kPpm), img.rows - 1 - static_cast<int>(p.y() * kPpm));
  };
  for (const auto& [lo, hi] : TargetBoxes(house, task)) {
    cv::rectangle(img, px(lo) + cv::Point(-4, 4), px(hi) + cv::Point(4, -4),
                  cv::Scalar(255, 0, 255), 2);
  }
  for (size_t i = 1; i < path.size(); ++i) {
    cv::line(img, px(path[i - 1]), px(path[i]), cv::Scalar(200, 80, 0), 2, cv::LINE_AA);
  }
  if (!path.empty()) {
    cv::circle(img, px(path.front()), 6, cv::Scalar(0, 160, 0), cv::FILLED);
    cv::circle(img, px(path.back()), 6, cv::Scalar(0, 0, 220), cv::FILLED);
  }
  cv::putText(img, task.instruction, {8, 18}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  cv::imwrite(file, img);
}

// The agent's map as Render draws it: what it has seen with a margin, and the legend.
void WriteMapPng(const OccupancyMap& map, const std::string& file) {
  cv::imwrite(file, map.grid().Render());
}

bool TargetNear(const std::vector<Object>& objects, const SimTask& task,
                const Eigen::Vector2d& goal) {
  for (const auto& [lo, hi] : TargetBoxes(objects, task)) {
    if (FootprintDistance(lo, hi, goal) <= kRecallTruthRadius) return true;
  }
  return false;
}

}  // namespace

json ToJson(const EpisodePlan& p) {
  return {{"house_id", p.house_id},
          {"house_seed", p.house_seed},
          {"episode", p.episode},
          {"kind", ToString(p.kind)},
          {"split", ToString(p.split)},
          {"robot_id", p.robot_id},
          {"seed", p.seed},
          {"goat_subtasks", p.goat_subtasks},
          {"move_probability", p.move_probability},
          {"repeat", p.repeat},
          {"start_ns", p.start_ns},
          {"rule_support", p.rule_support}};
}

Result<EpisodePlan> PlanFromJson(const json& j) {
  try {
    EpisodePlan p;
    p.house_id = j.at("house_id").get<std::string>();
    p.house_seed = j.at("house_seed").get<uint64_t>();
    p.episode = j.at("episode").get<int>();
    auto kind = ParseTaskKind(j.at("kind").get<std::string>());
    if (!kind.ok()) return kind.status();
    p.kind = *kind;
    auto split = ParseSplit(j.at("split").get<std::string>());
    if (!split.ok()) return split.status();
    p.split = *split;
    p.robot_id = j.at("robot_id").get<std::string>();
    p.seed = j.at("seed").get<uint64_t>();
    p.goat_subtasks = j.value("goat_subtasks", 3);
    p.move_probability = j.value("move_probability", kMoveProbability);
    p.repeat = j.value("repeat", 0);
    p.start_ns = j.value("start_ns", int64_t{0});
    p.rule_support = j.value("rule_support", std::map<std::string, uint32_t>{});
    if (!(p.move_probability >= 0 && p.move_probability <= 1) || p.repeat < 0) {
      return Status::InvalidArgument(
          "episode plan: move_probability must be within 0..1 and "
          "repeat not negative");
    }
    return p;
  } catch (const json::exception& e) {
    return Status::InvalidArgument(std::string("episode plan: ") + e.what());
  }
}

House HouseAt(const std::string& id, uint64_t seed, int episode, double move_probability) {
  House h = GenerateHouse(id, seed);
  for (int e = 1; e <= episode; ++e)
    MoveObjects(h, SeedOf({seed, static_cast<uint64_t>(e)}), move_probability);
  return h;
}

json ToJson(const SubtaskReport& r) {
  json goals = json::array();
  for (const Eigen::Vector2d& g : r.recall_goals) goals.push_back({Metres(g.x()), Metres(g.y())});
  return {{"plan", ToJson(r.plan)},
          {"episode_id", r.episode_id},
          {"subtask", r.subtask},
          {"instruction", r.task.instruction},
          {"category", r.task.category},
          {"ground_truth", r.task.answer},
          {"answer", r.answer},
          {"stopped", r.stopped},
          {"success", r.score.success},
          {"answered", r.score.answered},
          {"correct", r.score.correct},
          {"shortest_m", Metres(r.score.shortest)},
          {"path_m", Metres(r.score.path)},
          {"spl", r.score.spl},
          {"answer_spl", r.score.answer_spl},
          {"final_distance_m", Metres(r.score.final_distance)},
          {"steps", r.steps},
          {"recalls", r.recalls},
          {"prunes", r.prunes},
          {"recall_goal", r.recall_goal},
          {"recall_stale", r.recall_stale},
          {"recall_truth", r.recall_truth},
          {"recall_goals", goals},
          {"rules", r.rules},
          {"rules_decided", r.rules_decided},
          {"moved", r.moved}};
}

Result<SubtaskReport> ReportFromJson(const json& j) {
  try {
    SubtaskReport r;
    auto plan = PlanFromJson(j.at("plan"));
    if (!plan.ok()) return plan.status();
    r.plan = *plan;
    r.task.kind = r.plan.kind;
    r.episode_id = j.at("episode_id").get<std::string>();
    r.subtask = j.at("subtask").get<int>();
    r.task.instruction = j.at("instruction").get<std::string>();
    r.task.category = j.at("category").get<std::string>();
    r.task.answer = j.at("ground_truth").get<std::string>();
    r.answer = j.at("answer").get<std::string>();
    r.stopped = j.at("stopped").get<bool>();
    r.score.success = j.at("success").get<bool>();
    r.score.answered = j.at("answered").get<bool>();
    r.score.correct = j.at("correct").get<bool>();
    r.score.shortest = MetresFrom(j.at("shortest_m"));
    r.score.path = MetresFrom(j.at("path_m"));
    r.score.spl = j.at("spl").get<double>();
    r.score.answer_spl = j.at("answer_spl").get<double>();
    r.score.final_distance = MetresFrom(j.at("final_distance_m"));
    r.steps = j.at("steps").get<uint32_t>();
    r.recalls = j.at("recalls").get<int>();
    r.prunes = j.at("prunes").get<int>();
    r.recall_goal = j.at("recall_goal").get<bool>();
    r.recall_stale = j.at("recall_stale").get<bool>();
    r.recall_truth = j.value("recall_truth", std::vector<std::string>{});
    for (const auto& g : j.value("recall_goals", json::array()))
      r.recall_goals.emplace_back(MetresFrom(g.at(0)), MetresFrom(g.at(1)));
    r.rules = j.at("rules").get<int>();
    r.rules_decided = j.value("rules_decided", std::vector<std::string>{});
    r.moved = j.at("moved").get<std::vector<std::string>>();
    return r;
  } catch (const json::exception& e) {
    return Status::InvalidArgument(std::string("subtask report: ") + e.what());
  }
}

std::string RecallTruth(const House& house, const std::vector<std::vector<Object>>& earlier,
                        const SimTask& task, const Eigen::Vector2d& goal) {
  if (TargetNear(house.objects, task, goal)) return "there";
  for (const std::vector<Object>& objects : earlier) {
    if (TargetNear(objects, task, goal)) return "moved";
  }
  std::string category;
  for (const Object& o : house.objects) {
    if (!task.target_ids.empty() && o.id == task.target_ids.front()) category = o.category;
  }
  for (const Object& o : house.objects) {
    if (o.category == category &&
        FootprintDistance(o.min.head<2>(), o.max.head<2>(), goal) <= kRecallTruthRadius)
      return "other instance";
  }
  return "nothing";
}

namespace {

// The objects as they stood at each earlier episode of the plan's house: what moved since
// the last, and what stood at a recalled goal before.
std::vector<std::vector<Object>> EarlierObjects(const EpisodePlan& plan) {
  std::vector<std::vector<Object>> earlier;
  for (int e = 0; e < plan.episode; ++e)
    earlier.push_back(HouseAt(plan.house_id, plan.house_seed, e, plan.move_probability).objects);
  return earlier;
}

// The ids of the objects that moved since the last earlier episode.
std::vector<std::string> MovedSince(const House& house,
                                    const std::vector<std::vector<Object>>& earlier) {
  std::vector<std::string> moved;
  if (earlier.empty()) return moved;
  const std::vector<Object>& before = earlier.back();
  for (size_t i = 0; i < house.objects.size(); ++i) {
    if ((house.objects[i].min - before[i].min).norm() > 1e-9) moved.push_back(house.objects[i].id);
  }
  return moved;
}

// A start from which the first target can be reached, not already beside it.
Eigen::Vector2d StartFor(const House& house, const std::vector<SimTask>& tasks,
                         std::mt19937_64& rng) {
  Eigen::Vector2d start;
  for (int attempt = 0;; ++attempt) {
    start = RandomStart(house, rng);
    if (tasks.empty()) break;
    const double d =
        Geodesic(house, TargetBoxes(house, tasks.front()), kSuccessDistance).DistanceFrom(start);
    if (std::isfinite(d) && (d > 2.0 || attempt > 50)) break;
  }
  return start;
}

// The agent's task for subtask `i`, starting at `from`; training tasks carry their ground
// truth (the answer and the shortest path).
agent::Task TaskOf(const EpisodePlan& plan, const SimTask& t, size_t i, const Geodesic& geo,
                   const Eigen::Vector2d& from) {
  agent::Task task;
  task.episode_id = EpisodeId(plan, static_cast<int>(i));
  task.environment_id = plan.house_id;
  task.robot_id = plan.robot_id;
  task.kind = t.kind;
  task.instruction = t.instruction;
  task.category = t.category;
  task.split = plan.split;
  if (plan.split == Split::kTrain) {
    task.ground_truth_answer = t.answer;
    task.ground_truth_trajectory = geo.PathFrom(from);
  }
  return task;
}

// What one finished subtask did, and how the simulator judged it.
SubtaskReport ReportOf(const EpisodePlan& plan, const agent::Task& task, size_t i, const SimTask& t,
                       const agent::TaskResult& result, const TaskScore& score, const House& house,
                       const std::vector<std::vector<Object>>& earlier) {
  SubtaskReport r;
  r.plan = plan;
  r.episode_id = task.episode_id;
  r.subtask = static_cast<int>(i);
  r.task = t;
  r.answer = result.answer;
  r.stopped = result.stopped;
  r.score = score;
  r.steps = result.steps;
  r.recalls = result.recalls;
  r.prunes = result.prunes;
  r.recall_goal = result.recall_goal;
  r.recall_stale = result.recall_stale;
  for (const Eigen::Vector2d& goal : result.recall_targets)
    r.recall_truth.push_back(RecallTruth(house, earlier, t, goal));
  r.recall_goals = result.recall_targets;
  r.rules = static_cast<int>(result.rules.size());
  r.rules_decided = result.rules_decided;
  r.moved = MovedSince(house, earlier);
  r.log = result.log;
  return r;
}

}  // namespace

Result<std::vector<SubtaskReport>> RunEpisode(client::Client& client, const EpisodePlan& plan,
                                              const agent::AgentOptions& options,
                                              const std::string& png_dir) {
  House house = HouseAt(plan.house_id, plan.house_seed, plan.episode, plan.move_probability);
  const std::vector<std::vector<Object>> earlier = EarlierObjects(plan);
  std::mt19937_64 rng(SeedOf({plan.seed, 1}));
  std::vector<SimTask> tasks;
  if (plan.kind == TaskKind::kGoat) {
    tasks = MakeGoatTasks(house, rng, plan.goat_subtasks);
  } else {
    tasks = {MakeEqaTask(house, rng)};
  }
  const Eigen::Vector2d start = StartFor(house, tasks, rng);
  SimRobot robot(house, start, std::uniform_real_distribution<double>(-M_PI, M_PI)(rng),
                 SeedOf({plan.seed, 2}));
  robot.set_clock(plan.start_ns != 0 ? plan.start_ns : SystemClock().NowNs());
  agent::AgentOptions trial = options;
  if (!plan.rule_support.empty()) trial.rule_support = plan.rule_support;
  agent::Agent agent(client, robot, trial);
  std::vector<SubtaskReport> out;
  for (size_t i = 0; i < tasks.size(); ++i) {
    const SimTask& t = tasks[i];
    const Geodesic geo(house, TargetBoxes(house, t), kSuccessDistance);
    const Eigen::Vector2d from = robot.true_position();
    const double shortest = geo.DistanceFrom(from);
    agent::Task task = TaskOf(plan, t, i, geo, from);
    robot.reset_path_length();
    const size_t path_start = robot.true_trajectory().size() - 1;
    // The simulator knows where the target is: it judges the run, and that is the outcome
    // himm stores.
    std::optional<TaskScore> score;
    task.judge = [&](const agent::TaskResult& done) {
      score = Score(house, t, shortest, robot.path_length(), robot.true_position(), done.stopped,
                    done.answer);
      return score->success ? Success::kYes : Success::kNo;
    };
    auto result = agent.Run(task);
    if (!result.ok())
      return Status(result.status().code(), task.episode_id + ": " + result.status().message());
    if (!score) return Status::Internal(task.episode_id + ": the agent ended without its judge");
    out.push_back(ReportOf(plan, task, i, t, *result, *score, house, earlier));
    if (!png_dir.empty()) {
      const auto& traj = robot.true_trajectory();
      WriteTrajectoryPng(house, t, {traj.begin() + static_cast<long>(path_start), traj.end()},
                         png_dir + "/" + task.episode_id + ".png");
      WriteMapPng(*result->map, png_dir + "/" + task.episode_id + "-map.png");
    }
  }
  return out;
}

}  // namespace himm::sim
