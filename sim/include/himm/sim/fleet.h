#pragma once

// A simulated fleet against one himmd: the schedule of episodes over training and test
// houses, robot processes running them round by round, rule extraction between the phases,
// and the per-episode metrics and summary.
//
// Rounds: in round r every robot runs, in its own process, episode r of the houses it is
// assigned; robot (h + r) mod R takes house h, so the robots take turns in each house and
// each episode can recall what other robots saw there before. Rounds are run one after the
// other, so what memory holds at each episode does not depend on timing.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "himm/common/child_process.h"
#include "himm/sim/episode_runner.h"
#include "himm/wire/dds_options.h"

namespace himm::sim {

// How long a fresh participant of the fleet (a robot process, the rule extraction) waits for
// himmd: discovery of every service over the test bed's lossy, rate-limited TCP link takes
// 1-3 s, but a lost connection attempt or two (TCP's SYN retries back off to 15 s and more)
// made it take over 30 s in about one of three loaded test runs.
inline constexpr int kServerWaitMs = 90000;

// A client of the fleet that has found himmd: connects, and when no service has matched
// within 20 s starts again with a fresh participant (a new connection: under load a TCP
// participant over the lossy test bed once matched nothing at all in 90 s), until
// `wait_ms` is spent. The last UNAVAILABLE when himmd was never found.
Result<std::unique_ptr<client::Client>> ConnectToHimmd(const client::ClientOptions& options,
                                                       int wait_ms = kServerWaitMs);

struct FleetOptions {
  uint64_t seed = 1;
  int robots = 2;
  int train_houses = 2;
  int test_houses = 2;
  int episodes_per_house = 3;  // alternately EQA and GOAT, starting with EQA
  int goat_subtasks = 3;
  double move_probability = kMoveProbability;  // between two episodes of a house
  // The simulated clock at the start of every house's first episode; episode e starts
  // e * kEpisodeSpacingNs later (UNIX ns). 0: episodes_per_house spacings before they
  // are scheduled (Schedule), so that the last episodes end about when the run does.
  int64_t clock_epoch_ns = 0;
  bool train = true;  // run the training houses and extract rules first
  // ... then cross-validate the place rules across the training houses and delete those that
  // did not hold in a house left out (client::CrossValidateRules over the houses the fleet
  // ran the rules' source episodes in).
  bool validate_rules = true;
  // ... then run every training plan again with semantic memory, each house seeing the rules
  // as they would be without it, and delete the rules whose decisions there cost (SPL against
  // the run without rules; client::JudgeRuleTrials). Needs two training houses or more.
  bool trial_rules = true;
  bool test = true;
  // The agents' options, with the test agents' memory switches (training agents use neither
  // memory: their mistakes are what rules are extracted from). Each robot process gets them
  // whole, in its RobotConfig.
  agent::AgentOptions agent;
  std::string robot_program;  // himm-sim, run as `robot --config FILE`
  std::string out_dir;        // results.jsonl, robot logs, PNGs, robot configurations
  bool pngs = true;
  bool trace = false;  // robots log every step's decision to their log files
  wire::DdsOptions dds;
  // Runs each robot process under this wrapper, given the robot's index (e.g. into its
  // host of a network test bed); none = directly.
  std::function<std::vector<std::string>(int robot)> robot_wrapper;
  // Called with a line of progress.
  std::function<void(const std::string&)> progress;
};

// The plans of one phase, grouped by round and robot.
struct RoundPlan {
  int round = 0;
  std::vector<std::vector<EpisodePlan>> per_robot;
};
std::vector<RoundPlan> Schedule(const FleetOptions& o, Split split);
// "train-00", seeded from the fleet seed.
std::string HouseId(Split split, int index);
uint64_t HouseSeed(uint64_t fleet_seed, Split split, int index);

struct FleetReport {
  std::vector<SubtaskReport> train, test;
  uint32_t rules_added = 0, rules_merged = 0;
  uint32_t rules_kept = 0, rules_dropped = 0;  // of the place rules validated
  // Of the rules tried in held-out houses: those kept and those dropped, and those of a kind
  // that decided nothing there (kept untried).
  uint32_t trial_kept = 0, trial_dropped = 0, trial_untried = 0;
  // Trial subtasks before any rule decided anything in their episode, and of those the ones
  // that took the steps and scored as their training run did: a trial replays its plan, so
  // the two differ only from where a rule decided.
  uint32_t trial_undecided = 0, trial_replayed = 0;
  std::vector<SubtaskReport> trial;
  double seconds = 0;
};

// A secure fleet (himm-sim fleet --secure): himmd, the fleet's admin (rule extraction) and
// every robot run under their own DDS Security identity from one keystore, each robot as
// "/himm/robots/<robot id>", so that himmd lets it write only its own episodes.
inline constexpr const char* kServerEnclave = "/himm/server";
inline constexpr const char* kFleetAdminEnclave = "/himm/admins/fleet";
std::string RobotEnclave(const std::string& robot_id);
// The robot id of the fleet's robot process `index`: "robot-<index>".
std::string RobotId(int index);
// Makes a keystore in `dir` (replacing one there) with the server's, the fleet admin's and
// robots robot-0 .. robot-(robots-1)'s identities for DDS partition `partition`, with the
// himm-keystore program `tool`.
Status MakeFleetKeystore(const std::string& tool, const std::string& dir,
                         const std::string& partition, int robots);

// Runs the phases against the himmd serving on `o.dds` (already running). With
// o.dds.security on, o.dds is the fleet admin's identity and each robot runs as its own.
Result<FleetReport> RunFleet(const FleetOptions& o);

// Starts `himmd` serving `db` on `dds` (its domain, partition, interfaces, peers, discovery
// servers, transport and link tuning), its log in `log`, under `wrapper`, and waits until it
// answers. `settings` ("KEY=VALUE", as `himmd --set` takes them) come last, so they override
// what `dds` gives, e.g. the server's own peers. With dds.security on, himmd runs as
// kServerEnclave of the same keystore and `dds` is the identity that waits for it.
Result<std::unique_ptr<ChildProcess>> ServeDatabase(const std::string& himmd, const std::string& db,
                                                    const wire::DdsOptions& dds,
                                                    const std::string& log,
                                                    const std::vector<std::string>& settings = {},
                                                    const std::vector<std::string>& wrapper = {});
// Stops it (SIGTERM, then waits); an error when it did not exit cleanly.
Status StopServing(ChildProcess& himmd, const std::string& log);

// Mean of a metric with a 95% confidence half-width (Student's t over the values).
struct Estimate {
  double mean = 0, half_width = 0;
  size_t n = 0;
};
Estimate MeanCi(const std::vector<double>& values);

// The summary table of a phase: per task kind and overall, success, SPL, answer accuracy,
// answer x SPL, steps, and how often memory was used.
std::string SummaryTable(const std::vector<SubtaskReport>& reports);
// One line per subtask.
std::string EpisodeLine(const SubtaskReport& r);

}  // namespace himm::sim
