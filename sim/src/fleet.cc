#include "himm/sim/fleet.h"

#include <sys/stat.h>

#include <csignal>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <tuple>

#include "himm/client/client.h"
#include "himm/client/rule_validation.h"
#include "himm/common/child_process.h"
#include "himm/common/clock.h"
#include "himm/common/text.h"
#include "himm/sim/robot_config.h"

namespace himm::sim {
namespace {

using nlohmann::json;

void Progress(const FleetOptions& o, const std::string& line) {
  if (o.progress) o.progress(line);
}

// Runs one round: a robot process per robot with plans, all at once.
Result<std::vector<SubtaskReport>> RunRound(const FleetOptions& o, const std::string& phase,
                                            const RoundPlan& round, bool episodic, bool semantic) {
  struct Running {
    std::unique_ptr<ChildProcess> process;
    std::string out, log;
  };
  std::vector<Running> running;
  for (size_t r = 0; r < round.per_robot.size(); ++r) {
    if (round.per_robot[r].empty()) continue;
    const std::string name =
        phase + "-r" + std::to_string(round.round) + "-robot" + std::to_string(r);
    Running run;
    run.out = o.out_dir + "/results/" + name + ".jsonl";
    run.log = o.out_dir + "/logs/" + name + ".log";
    std::remove(run.out.c_str());
    RobotConfig config;
    config.plans = round.per_robot[r];
    config.out = run.out;
    if (o.pngs) config.png_dir = o.out_dir + "/png";
    config.trace = o.trace;
    config.agent = o.agent;
    config.agent.episodic = episodic;
    config.agent.semantic = semantic;
    config.dds = o.dds;
    if (o.dds.security.enable)
      config.dds.security.enclave = RobotEnclave(config.plans.front().robot_id);
    const std::string config_file = o.out_dir + "/robots/" + name + ".json";
    std::ofstream(config_file) << ToJson(config).dump(2) << "\n";
    std::vector<std::string> args = {"robot", "--config", config_file};
    run.process = std::make_unique<ChildProcess>();
    const auto [program, all] =
        Wrapped(o.robot_wrapper ? o.robot_wrapper(static_cast<int>(r)) : std::vector<std::string>{},
                o.robot_program, std::move(args));
    if (!run.process->Start(program, all, run.log, run.log)) {
      return Status::Internal("cannot start " + o.robot_program);
    }
    running.push_back(std::move(run));
  }
  std::vector<SubtaskReport> reports;
  for (Running& run : running) {
    const int code = run.process->Wait();
    if (code != 0) {
      return Status::Internal("robot process exited with " + std::to_string(code) + " (" + run.log +
                              "):\n" + TailLines(ReadTextFile(run.log), 12));
    }
    std::ifstream in(run.out);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      json parsed;
      try {
        parsed = json::parse(line);
      } catch (const json::exception& e) {
        return Status::Internal("robot process wrote a line that is not JSON (" + run.out +
                                "): " + e.what());
      }
      auto r = ReportFromJson(parsed);
      if (!r.ok()) return r.status();
      Progress(o, EpisodeLine(*r));
      reports.push_back(std::move(*r));
    }
  }
  return reports;
}

Result<std::vector<SubtaskReport>> RunPhase(const FleetOptions& o, Split split) {
  const bool train = split == Split::kTrain;
  std::vector<SubtaskReport> all;
  for (const RoundPlan& round : Schedule(o, split)) {
    Progress(o, std::string(train ? "train" : "test") + " round " +
                    std::to_string(round.round + 1) + "/" + std::to_string(o.episodes_per_house));
    auto reports = RunRound(o, train ? "train" : "test", round, train ? false : o.agent.episodic,
                            train ? false : o.agent.semantic);
    if (!reports.ok()) return reports.status();
    all.insert(all.end(), reports->begin(), reports->end());
  }
  return all;
}

struct Totals {
  std::vector<double> success, spl, correct, answer_spl, steps, recall_goal;
};

void Add(Totals& t, const SubtaskReport& r) {
  if (r.task.kind == TaskKind::kGoat) {
    t.success.push_back(r.score.success);
    t.spl.push_back(r.score.spl);
  } else {
    t.correct.push_back(r.score.correct);
    t.answer_spl.push_back(r.score.answer_spl);
  }
  t.steps.push_back(r.steps);
  t.recall_goal.push_back(r.recall_goal);
}

std::string Cell(const std::vector<double>& v, double scale, int digits) {
  if (v.empty()) return "-";
  const Estimate e = MeanCi(v);
  return Fixed(e.mean * scale, digits);
}

// The house each training episode ran in: the rules' sources, as the fleet ran them.
std::map<std::string, std::string> TrainingHouses(const FleetReport& report) {
  std::map<std::string, std::string> house_of;
  for (const SubtaskReport& r : report.train) house_of[r.episode_id] = r.plan.house_id;
  return house_of;
}

// Cross-validates the extracted place rules across the training houses, deletes those that
// did not hold, and writes every verdict to rule-verdicts.jsonl.
Status ValidateRules(const FleetOptions& o, client::Client& client, FleetReport& report) {
  HIMM_ASSIGN_OR_RETURN(std::vector<Rule> rules, client.ListRules("", ""));
  const auto verdicts = client::CrossValidateRules(rules, TrainingHouses(report));
  std::ofstream out(o.out_dir + "/rule-verdicts.jsonl");
  for (const client::RuleVerdict& v : verdicts) {
    if (!v.validated) continue;
    if (!v.kept) {
      auto deleted = client.DeleteRule(v.rule.rule_id);
      if (!deleted.ok()) return deleted.status();
    }
    ++(v.kept ? report.rules_kept : report.rules_dropped);
    out << json{{"rule_id", v.rule.rule_id}, {"key", v.rule.key},  {"text", RuleText(v.rule)},
                {"houses", v.houses},        {"looked", v.looked}, {"tested", v.tested},
                {"confirmed", v.confirmed},  {"kept", v.kept},     {"reason", v.reason}}
               .dump()
        << "\n";
  }
  Progress(o, "place rules cross-validated across the training houses: " +
                  std::to_string(report.rules_kept) + " kept, " +
                  std::to_string(report.rules_dropped) + " dropped (" + o.out_dir +
                  "/rule-verdicts.jsonl)");
  return Status::Ok();
}

// What a trial weighs: success weighed by the path (SPL for a find task, answer × SPL for
// a question).
double TrialScore(const SubtaskReport& r) {
  return r.task.kind == TaskKind::kGoat ? r.score.spl : r.score.answer_spl;
}

// Every training plan again (repeat 1), each seeing the rules as they would be without its
// house.
std::vector<RoundPlan> TrialPlans(const FleetOptions& o, const std::vector<Rule>& rules,
                                  const std::map<std::string, std::string>& environment_of) {
  std::vector<RoundPlan> rounds = Schedule(o, Split::kTrain);
  std::map<std::string, std::map<std::string, uint32_t>> support_of;
  for (RoundPlan& round : rounds) {
    for (std::vector<EpisodePlan>& plans : round.per_robot) {
      for (EpisodePlan& p : plans) {
        auto [it, fresh] = support_of.try_emplace(p.house_id);
        if (fresh) it->second = client::SupportWithout(rules, environment_of, p.house_id);
        p.repeat = 1;
        p.rule_support = it->second;
      }
    }
  }
  return rounds;
}

void WriteTrialVerdicts(const FleetOptions& o, const std::vector<client::TrialVerdict>& verdicts) {
  std::ofstream out(o.out_dir + "/rule-trials.jsonl");
  for (const client::TrialVerdict& v : verdicts) {
    if (!v.tried) continue;
    out << json{{"rule_id", v.rule.rule_id},
                {"key", v.rule.key},
                {"text", RuleText(v.rule)},
                {"decided", v.decided},
                {"houses", v.houses},
                {"gain", v.gain},
                {"pooled", v.pooled},
                {"judged_on", v.judged_on},
                {"judged_gain", v.judged_gain},
                {"kept", v.kept},
                {"reason", v.reason}}
               .dump()
        << "\n";
  }
}

// Trials in held-out houses: runs the trial plans with semantic memory, pairs each subtask
// with its training run, deletes the rules whose decisions cost and the trial's episodes, and
// writes every verdict to rule-trials.jsonl.
Status TrialRules(const FleetOptions& o, client::Client& client, FleetReport& report) {
  if (o.train_houses < 2) {
    Progress(o, "rules not tried: trials in held-out houses need two training houses or more");
    return Status::Ok();
  }
  HIMM_ASSIGN_OR_RETURN(std::vector<Rule> rules, client.ListRules("", ""));
  using Key = std::tuple<std::string, int, int>;  // house, episode, subtask
  std::map<Key, const SubtaskReport*> trained;
  for (const SubtaskReport& r : report.train) {
    trained[{r.plan.house_id, r.plan.episode, r.subtask}] = &r;
  }
  std::vector<client::RuleTrial> trials;
  std::set<std::pair<std::string, int>> decided_in;  // episodes a rule decided in so far
  for (const RoundPlan& round : TrialPlans(o, rules, TrainingHouses(report))) {
    Progress(o, "rule trial round " + std::to_string(round.round + 1) + "/" +
                    std::to_string(o.episodes_per_house));
    HIMM_ASSIGN_OR_RETURN(std::vector<SubtaskReport> reports,
                          RunRound(o, "trial", round, /*episodic=*/false, /*semantic=*/true));
    for (SubtaskReport& r : reports) {
      const auto it = trained.find({r.plan.house_id, r.plan.episode, r.subtask});
      if (it == trained.end()) return Status::Internal("trial subtask without a training run");
      const double gain = TrialScore(r) - TrialScore(*it->second);
      trials.push_back({r.plan.house_id, r.rules_decided, gain});
      // Where no rule has decided anything yet in the episode, the trial replays training.
      const std::pair<std::string, int> episode = {r.plan.house_id, r.plan.episode};
      if (!r.rules_decided.empty()) decided_in.insert(episode);
      if (!decided_in.contains(episode)) {
        ++report.trial_undecided;
        if (gain == 0 && r.steps == it->second->steps) ++report.trial_replayed;
      }
      // The trial's episodes are not memory: the test store holds what training left.
      if (auto deleted = client.DeleteEpisode(r.episode_id); !deleted.ok()) {
        return deleted.status();
      }
      report.trial.push_back(std::move(r));
    }
  }
  const std::vector<client::TrialVerdict> verdicts = client::JudgeRuleTrials(rules, trials);
  for (const client::TrialVerdict& v : verdicts) {
    if (!v.tried) continue;
    if (v.judged_on == 0) {
      ++report.trial_untried;
    } else if (v.kept) {
      ++report.trial_kept;
    } else {
      HIMM_RETURN_IF_ERROR(client.DeleteRule(v.rule.rule_id).status());
      ++report.trial_dropped;
    }
  }
  WriteTrialVerdicts(o, verdicts);
  Progress(o, "rules tried in held-out houses: " + std::to_string(report.trial_kept) + " kept, " +
                  std::to_string(report.trial_dropped) + " dropped, " +
                  std::to_string(report.trial_untried) + " untried (" + o.out_dir +
                  "/rule-trials.jsonl); " + std::to_string(report.trial_replayed) + " of " +
                  std::to_string(report.trial_undecided) +
                  " subtasks before any rule decided replayed their training run");
  return Status::Ok();
}

}  // namespace

std::string HouseId(Split split, int index) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s-%02d", split == Split::kTrain ? "train" : "test", index);
  return buf;
}

uint64_t HouseSeed(uint64_t fleet_seed, Split split, int index) {
  return SeedOf({fleet_seed, static_cast<uint64_t>(split), static_cast<uint64_t>(index)});
}

std::vector<RoundPlan> Schedule(const FleetOptions& o, Split split) {
  const int houses = split == Split::kTrain ? o.train_houses : o.test_houses;
  const int64_t epoch = o.clock_epoch_ns != 0
                            ? o.clock_epoch_ns
                            : SystemClock().NowNs() - o.episodes_per_house * kEpisodeSpacingNs;
  std::vector<RoundPlan> rounds;
  for (int r = 0; r < o.episodes_per_house; ++r) {
    RoundPlan round;
    round.round = r;
    round.per_robot.resize(static_cast<size_t>(std::max(1, o.robots)));
    for (int h = 0; h < houses; ++h) {
      const int robot = (h + r) % std::max(1, o.robots);
      EpisodePlan p;
      p.house_id = HouseId(split, h);
      p.house_seed = HouseSeed(o.seed, split, h);
      p.episode = r;
      p.kind = r % 2 == 0 ? TaskKind::kEqa : TaskKind::kGoat;
      p.split = split;
      p.robot_id = RobotId(robot);
      p.seed =
          SeedOf({p.house_seed, static_cast<uint64_t>(split), static_cast<uint64_t>(1000 + r)});
      p.goat_subtasks = o.goat_subtasks;
      p.move_probability = o.move_probability;
      p.start_ns = epoch + r * kEpisodeSpacingNs;
      round.per_robot[static_cast<size_t>(robot)].push_back(p);
    }
    rounds.push_back(std::move(round));
  }
  return rounds;
}

Result<FleetReport> RunFleet(const FleetOptions& o) {
  const int64_t t0 = SystemClock().MonotonicNs();
  // A run's outputs replace the previous run's.
  for (const char* sub : {"/robots", "/results", "/logs", "/png"}) {
    std::error_code ec;
    std::filesystem::remove_all(o.out_dir + sub, ec);
  }
  for (const char* sub : {"", "/robots", "/results", "/logs", "/png"}) {
    ::mkdir((o.out_dir + sub).c_str(), 0755);
  }
  FleetReport report;
  if (o.train) {
    auto train = RunPhase(o, Split::kTrain);
    if (!train.ok()) return train.status();
    report.train = std::move(*train);
    client::ClientOptions co;
    co.dds = o.dds;
    co.client_id = "himm-fleet";
    auto client = ConnectToHimmd(co);
    if (!client.ok()) return client.status();
    size_t done = 0;
    for (const SubtaskReport& r : report.train) {
      auto x = (*client)->ExtractRules(r.episode_id, {30000});
      if (!x.ok())
        return Status(x.status().code(),
                      "extracting rules from " + r.episode_id + ": " + x.status().message());
      report.rules_added += x->record.rules_added;
      report.rules_merged += x->record.rules_merged;
      ++done;
      Progress(o, "rules from " + r.episode_id + ": " + std::to_string(x->record.rules_added) +
                      " added, " + std::to_string(x->record.rules_merged) + " merged (" +
                      std::to_string(done) + "/" + std::to_string(report.train.size()) + ")");
    }
    if (o.validate_rules) HIMM_RETURN_IF_ERROR(ValidateRules(o, **client, report));
    if (o.trial_rules) HIMM_RETURN_IF_ERROR(TrialRules(o, **client, report));
  }
  if (o.test) {
    auto test = RunPhase(o, Split::kTest);
    if (!test.ok()) return test.status();
    report.test = std::move(*test);
  }
  std::ofstream all(o.out_dir + "/results.jsonl");
  for (const auto* phase : {&report.train, &report.test}) {
    for (const SubtaskReport& r : *phase) all << ToJson(r).dump() << "\n";
  }
  report.seconds = static_cast<double>(SystemClock().MonotonicNs() - t0) * 1e-9;
  return report;
}

Result<std::unique_ptr<ChildProcess>> ServeDatabase(const std::string& himmd, const std::string& db,
                                                    const wire::DdsOptions& dds,
                                                    const std::string& log,
                                                    const std::vector<std::string>& settings,
                                                    const std::vector<std::string>& wrapper) {
  std::vector<std::string> args = {
      "--db", db, "--domain", std::to_string(dds.domain), "--partition", dds.partition};
  auto list = [](const std::vector<std::string>& v) {
    std::string out;
    for (const std::string& x : v) out += (out.empty() ? "" : ",") + x;
    return "[" + out + "]";
  };
  if (!dds.interfaces.empty())
    args.insert(args.end(), {"--set", "dds.interfaces=" + list(dds.interfaces)});
  if (!dds.initial_peers.empty()) {
    args.insert(args.end(), {"--set", "dds.initial_peers=" + list(dds.initial_peers)});
  }
  if (!dds.discovery_servers.empty()) {
    args.insert(args.end(), {"--set", "dds.discovery_servers=" + list(dds.discovery_servers)});
  }
  if (dds.transport != "udp") args.insert(args.end(), {"--set", "dds.transport=" + dds.transport});
  const wire::DdsOptions defaults;
  auto tuned = [&](const char* key, auto value, auto fallback) {
    if (value != fallback) {
      args.insert(args.end(), {"--set", std::string("dds.") + key + "=" + std::to_string(value)});
    }
  };
  tuned("udp_max_message_bytes", dds.udp_max_message_bytes, defaults.udp_max_message_bytes);
  tuned("max_bytes_per_second", dds.max_bytes_per_second, defaults.max_bytes_per_second);
  tuned("heartbeat_period_ms", dds.heartbeat_period_ms, defaults.heartbeat_period_ms);
  if (dds.security.enable) {
    args.insert(args.end(), {"--set", "security.enable=true", "--set",
                             "security.keystore=" + dds.security.keystore, "--set",
                             std::string("security.enclave=") + kServerEnclave});
  }
  for (const std::string& kv : settings) args.insert(args.end(), {"--set", kv});
  auto server = std::make_unique<ChildProcess>();
  const auto [program, all] = Wrapped(wrapper, himmd, std::move(args));
  if (!server->Start(program, all, log, log)) return Status::Internal("cannot start " + himmd);
  client::ClientOptions co;
  co.dds = dds;
  co.client_id = RandomId("himm-fleet-");
  auto client = ConnectToHimmd(co);
  if (!client.ok()) {
    server->Stop(SIGKILL);
    return Status(client.status().code(), "himmd did not answer: " + client.status().message() +
                                              "\n" + TailLines(ReadTextFile(log), 8));
  }
  return server;
}

Result<std::unique_ptr<client::Client>> ConnectToHimmd(const client::ClientOptions& options,
                                                       int wait_ms) {
  constexpr int kFreshAfterMs = 20000;
  const int64_t until = SystemClock().MonotonicNs() / 1'000'000 + wait_ms;
  Status last = Status::Unavailable("no time to wait for himmd");
  while (true) {
    const int64_t left = until - SystemClock().MonotonicNs() / 1'000'000;
    if (left <= 0) return last;
    HIMM_ASSIGN_OR_RETURN(std::unique_ptr<client::Client> client, client::Client::Connect(options));
    last = client->WaitForServer(static_cast<int>(std::min<int64_t>(left, kFreshAfterMs)));
    if (last.ok()) return client;
    if (client->MatchedServices().first > 0) {
      // Some services matched: discovery is under way on this participant; keep it.
      last = client->WaitForServer(
          static_cast<int>(std::max<int64_t>(1, until - SystemClock().MonotonicNs() / 1'000'000)));
      if (last.ok()) return client;
      return last;
    }
  }
}

std::string RobotEnclave(const std::string& robot_id) { return "/himm/robots/" + robot_id; }

std::string RobotId(int index) { return "robot-" + std::to_string(index); }

Status MakeFleetKeystore(const std::string& tool, const std::string& dir,
                         const std::string& partition, int robots) {
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  auto keystore = [&](std::vector<std::string> args) -> Status {
    args.insert(args.begin(), tool);
    const ProcessResult r = Run("/bin/bash", args);
    if (r.exit_code == 0) return Status::Ok();
    return Status::Internal("himm-keystore " + args[1] + " failed: " + TailLines(r.err, 6));
  };
  HIMM_RETURN_IF_ERROR(keystore({"create", dir}));
  std::vector<std::pair<std::string, std::string>> identities = {{kServerEnclave, "server"},
                                                                 {kFleetAdminEnclave, "admin"}};
  for (int r = 0; r < robots; ++r) {
    identities.emplace_back(RobotEnclave(RobotId(r)), "robot");
  }
  for (const auto& [enclave, role] : identities) {
    std::vector<std::string> args = {"add", dir, enclave, "--role", role};
    if (!partition.empty()) args.insert(args.end(), {"--partition", partition});
    HIMM_RETURN_IF_ERROR(keystore(args));
  }
  return Status::Ok();
}

Status StopServing(ChildProcess& himmd, const std::string& log) {
  const int code = himmd.Stop(SIGTERM);
  if (code != 0) {
    return Status::Internal("himmd exited with " + std::to_string(code) + ":\n" +
                            TailLines(ReadTextFile(log), 8));
  }
  return Status::Ok();
}

Estimate MeanCi(const std::vector<double>& v) {
  Estimate e;
  e.n = v.size();
  if (v.empty()) return e;
  for (double x : v) e.mean += x / static_cast<double>(v.size());
  if (v.size() < 2) return e;
  double ss = 0;
  for (double x : v) ss += (x - e.mean) * (x - e.mean);
  const double sd = std::sqrt(ss / static_cast<double>(v.size() - 1));
  // Two-sided 97.5% quantiles of Student's t for 1..30 degrees of freedom, then normal.
  static const double kT[] = {12.706, 4.303, 2.182, 2.776, 2.571, 2.447, 2.365, 2.306,
                              2.262,  2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
                              2.110,  2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
                              2.060,  2.056, 2.052, 2.048, 2.045, 2.042};
  const size_t df = v.size() - 1;
  const double t = df <= 30 ? kT[df - 1] : 1.96;
  e.half_width = t * sd / std::sqrt(static_cast<double>(v.size()));
  return e;
}

std::string EpisodeLine(const SubtaskReport& r) {
  std::ostringstream s;
  s << r.plan.robot_id << " " << r.episode_id << "  " << r.task.instruction << "  ";
  if (r.task.kind == TaskKind::kEqa) {
    s << "answer '" << (r.answer.empty() ? "-" : r.answer) << "' (truth '" << r.task.answer << "') "
      << (r.score.correct ? "right" : "wrong");
  } else {
    s << (r.score.success ? "reached" : "missed") << " (" << Fixed(r.score.final_distance, 1)
      << " m off)";
  }
  s << ", SPL " << Fixed(r.score.spl, 2) << ", " << r.steps << " steps, path "
    << Fixed(r.score.path, 1) << " m / shortest " << Fixed(r.score.shortest, 1) << " m";
  if (r.recall_goal) s << ", recalled target" << (r.recall_stale ? " (given up)" : "");
  if (r.rules > 0) s << ", " << r.rules << " rules";
  return s.str();
}

std::string SummaryTable(const std::vector<SubtaskReport>& reports) {
  std::map<std::string, Totals> by;
  Totals all;
  for (const SubtaskReport& r : reports) {
    Add(by[r.task.category], r);
    Add(all, r);
  }
  std::ostringstream s;
  char line[256];
  std::snprintf(line, sizeof line, "%-24s %6s %8s %6s %8s %10s %7s %9s\n", "category", "tasks",
                "success", "SPL", "answer", "answer*SPL", "steps", "recalled");
  s << line;
  auto row = [&](const std::string& name, const Totals& t) {
    std::snprintf(line, sizeof line, "%-24s %6zu %8s %6s %8s %10s %7s %9s\n", name.c_str(),
                  t.steps.size(), Cell(t.success, 100, 1).c_str(), Cell(t.spl, 100, 1).c_str(),
                  Cell(t.correct, 100, 1).c_str(), Cell(t.answer_spl, 100, 1).c_str(),
                  Cell(t.steps, 1, 1).c_str(), Cell(t.recall_goal, 100, 0).c_str());
    s << line;
  };
  for (const auto& [name, t] : by) row(name, t);
  row("all", all);
  return s.str();
}

}  // namespace himm::sim
