// himm-sim: the simulated robot fleet.
//
//   himm-sim fleet   one himmd, robots as separate processes, training and test houses,
//                    per-episode metrics and a summary table, PNGs, the database left behind
//   himm-sim robot   one robot process: runs its episode plans against himmd
//   himm-sim house   renders a house's plan

#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/common/clock.h"
#include "himm/common/logging.h"
#include "himm/sim/fleet.h"
#include "himm/sim/robot_config.h"
#include "himm/sim/testbed.h"

namespace {

using namespace himm;
using nlohmann::json;

// The fleet's DDS: everything on 127.0.0.1 unless told otherwise (the network test bed and
// --secure set the rest of its DdsOptions; each robot gets them whole in its RobotConfig).
struct DdsArgs {
  int domain = 42;
  std::string partition;
  std::vector<std::string> interfaces = {"127.0.0.1"};
  std::vector<std::string> peers = {"127.0.0.1"};
  std::string transport = "udp";
  std::vector<std::string> discovery_servers;
  wire::SecurityOptions security = wire::SecurityOptions::FromEnvironment();

  void Add(CLI::App* app) {
    app->add_option("--domain", domain, "DDS domain (default 42)");
    app->add_option("--partition", partition, "DDS partition (default: a fresh one per fleet run)");
    app->add_option("--interface", interfaces, "Network interface to use (default 127.0.0.1)");
    app->add_option("--peer", peers, "Unicast discovery peer IP[:PORT] (default 127.0.0.1)");
  }
  wire::DdsOptions Options() const {
    wire::DdsOptions d;
    d.domain = domain;
    d.partition = partition;
    d.interfaces = interfaces;
    d.initial_peers = peers;
    d.transport = transport;
    d.discovery_servers = discovery_servers;
    d.security = security;
    return d;
  }
};

int Fail(const std::string& what, const Status& st) {
  std::fprintf(stderr, "himm-sim: %s: %s\n", what.c_str(), st.ToString().c_str());
  return 1;
}

int RunRobot(const std::string& config_file) {
  std::ifstream in(config_file);
  if (!in) return Fail("reading " + config_file, Status::NotFound("cannot open the file"));
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    return Fail("reading " + config_file, Status::InvalidArgument(e.what()));
  }
  auto config = sim::RobotConfigFromJson(j);
  if (!config.ok()) return Fail("reading " + config_file, config.status());
  client::ClientOptions co;
  co.dds = config->dds;
  co.client_id = RandomId("himm-robot-");
  co.default_timeout_ms = 10000;
  auto client = sim::ConnectToHimmd(co);
  if (!client.ok()) return Fail("waiting for himmd", client.status());
  std::ofstream out(config->out, std::ios::app);
  for (const sim::EpisodePlan& plan : config->plans) {
    auto reports = sim::RunEpisode(**client, plan, config->agent, config->png_dir);
    if (!reports.ok()) return Fail("episode in " + plan.house_id, reports.status());
    for (const sim::SubtaskReport& r : *reports) {
      out << sim::ToJson(r).dump() << "\n";
      out.flush();
      if (config->trace) {
        for (const agent::StepRecord& s : r.log) {
          std::printf("  %3u %-22s (%5.1f, %5.1f) %s\n", s.step,
                      std::string(ToString(s.state)).c_str(), s.position.x(), s.position.y(),
                      s.decision.c_str());
        }
      }
      std::printf("%s\n", sim::EpisodeLine(r).c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}

// This program's path.
std::string Self() { return himm::SelfPath("himm-sim"); }

// A program of the build tree, found from this one's place in it (`relative` to sim/), else
// `fallback`.
std::string Beside(const std::string& relative, const std::string& fallback) {
  const std::string self = Self();
  const std::string candidate = self.substr(0, self.rfind('/') + 1) + "../" + relative;
  char resolved[4096];
  if (::realpath(candidate.c_str(), resolved) == nullptr || ::access(resolved, X_OK) != 0) {
    return fallback;
  }
  return resolved;
}

// The fleet across a network test bed (deploy/himm-testbed): `mode` lan, ds or wan.
struct TestbedRun {
  std::string tool;  // himm-testbed
  std::string mode;  // empty: loopback
  std::string name;  // set inside the test bed

  std::vector<std::string> On(const std::string& host) const {
    return {"/bin/bash", tool, "exec", name, host};
  }
};

// Brings the test bed up, runs this same command again on its "ops" host (with
// --in-testbed), and removes the test bed; the inner run's exit code.
int RunInTestbed(const TestbedRun& bed, int robots, int argc, char** argv) {
  if (::geteuid() != 0) {
    return Fail("--testbed", Status::FailedPrecondition("network namespaces need root"));
  }
  std::vector<std::string> up = {"--robots", std::to_string(robots)};
  if (bed.mode != "lan") up.push_back("--no-multicast");
  if (bed.mode == "wan") up.insert(up.end(), {"--rate", "10mbit", "--loss", "1"});
  const sim::Testbed testbed(bed.tool, up, 'f');
  if (!testbed.ok()) return Fail("--testbed", Status::Internal(testbed.up().err));
  std::fprintf(stderr, "%s", testbed.up().out.c_str());
  std::vector<std::string> args = testbed.On("ops");
  args.push_back(Self());
  for (int i = 1; i < argc; ++i) args.emplace_back(argv[i]);
  args.insert(args.end(), {"--in-testbed", testbed.name()});
  std::vector<char*> cargv;
  for (std::string& a : args) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  pid_t pid = -1;
  int code = 1;
  if (::posix_spawn(&pid, "/bin/bash", nullptr, nullptr, cargv.data(), environ) == 0) {
    int status = 0;
    while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    code = WIFEXITED(status) ? WEXITSTATUS(status) : 1;
  }
  return code;
}

// The house as JSON: its size, rooms and objects (boxes in metres).
json HouseJson(const sim::House& house) {
  auto xy = [](const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); };
  auto xyz = [](const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); };
  json j = {{"id", house.id},         {"width_m", house.width},
            {"depth_m", house.depth}, {"doors", house.doors.size()},
            {"rooms", json::array()}, {"objects", json::array()}};
  for (const sim::Room& room : house.rooms) {
    j["rooms"].push_back({{"index", room.index},
                          {"type", std::string(sim::ToString(room.type))},
                          {"min", xy(room.min)},
                          {"max", xy(room.max)}});
  }
  for (const sim::Object& o : house.objects) {
    j["objects"].push_back({{"id", o.id},
                            {"category", o.category},
                            {"colour", o.colour},
                            {"room", o.room},
                            {"min", xyz(o.min)},
                            {"max", xyz(o.max)}});
  }
  return j;
}

// himm-sim house: which house, after how many episodes of moving objects, and the output.
// The fleet's memory switches: the test robots' memories, and what is done with the rules
// before the test houses.
struct MemorySwitches {
  bool no_episodic = false, no_semantic = false, no_rule_validation = false, no_rule_trials = false;

  void Add(CLI::App* f) {
    f->add_flag("--no-episodic", no_episodic, "Test robots do not use episodic memory");
    f->add_flag("--no-semantic", no_semantic, "Test robots do not use rules");
    f->add_flag("--no-rule-validation", no_rule_validation,
                "Keep every extracted rule (default: the place rules that did not hold in a "
                "training house left out are dropped)");
    f->add_flag("--no-rule-trials", no_rule_trials,
                "Do not try the rules in held-out training houses (default: each training "
                "house's tasks run again with the rules learned without it, and the rules whose "
                "decisions cost SPL there are dropped)");
  }
  void Apply(sim::FleetOptions& fleet) const {
    fleet.agent.episodic = !no_episodic;
    fleet.agent.semantic = !no_semantic;
    fleet.validate_rules = !no_rule_validation;
    fleet.trial_rules = !no_rule_trials;
  }
};

struct HouseArgs {
  uint64_t seed = 1;
  int index = 0, episode = 0;
  double move_probability = sim::kMoveProbability;
  std::string split = "test", plan_png = "house.png";
  bool json_out = false;

  CLI::App* Add(CLI::App& app) {
    CLI::App* h = app.add_subcommand("house", "Render the plan of a simulated house");
    h->add_option("--seed", seed, "Fleet seed (default 1)");
    h->add_option("--split", split, "train or test (default test)");
    h->add_option("--index", index, "House index (default 0)");
    h->add_option("--episode", episode, "After this many episodes of moving objects (default 0)");
    h->add_option("--move-probability", move_probability,
                  "Chance that an object moves between two episodes (default 0.2)")
        ->check(CLI::Range(0.0, 1.0));
    h->add_option("-o,--output", plan_png, "PNG to write (default house.png)");
    h->add_flag("--json", json_out, "Print the house (rooms, objects and their boxes) as JSON");
    return h;
  }
};

// Renders the house `a` names to its PNG and lists it, as JSON with --json.
int RunHouse(const HouseArgs& a) {
  auto s = ParseSplit(a.split);
  if (!s.ok()) return Fail("--split", s.status());
  const sim::House house =
      sim::HouseAt(sim::HouseId(*s, a.index), sim::HouseSeed(a.seed, *s, a.index), a.episode,
                   a.move_probability);
  if (!cv::imwrite(a.plan_png, house.RenderPlan()))
    return Fail("writing " + a.plan_png, Status::Internal("imwrite failed"));
  if (a.json_out) {
    json j = HouseJson(house);
    j["plan_png"] = a.plan_png;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("%s: %.1f x %.1f m, %zu rooms, %zu doors, %zu objects -> %s\n", house.id.c_str(),
              house.width, house.depth, house.rooms.size(), house.doors.size(),
              house.objects.size(), a.plan_png.c_str());
  for (const sim::Room& room : house.rooms) {
    std::printf("  room %d %-12s [%.1f, %.1f] x [%.1f, %.1f]\n", room.index,
                std::string(sim::ToString(room.type)).c_str(), room.min.x(), room.max.x(),
                room.min.y(), room.max.y());
  }
  for (const sim::Object& o : house.objects) {
    std::printf("  %s %s %s in room %d at (%.1f, %.1f)\n", o.id.c_str(), o.colour.c_str(),
                o.category.c_str(), o.room, o.centre().x(), o.centre().y());
  }
  return 0;
}

// The fleet subcommand: its options, then its steps.
struct FleetCommand {
  DdsArgs dds;
  sim::FleetOptions fleet;
  std::string db;
  std::string himmd = Beside("server/himmd", HIMMD_BIN);
  std::string keystore_tool = Beside("bin/himm-keystore", HIMM_KEYSTORE_TOOL);
  bool secure = false, overwrite = false, json_out = false;
  TestbedRun bed;
  MemorySwitches memory;
  // Set by PlaceOnTestbed for himmd: its settings and the command it runs under.
  std::vector<std::string> server_settings, server_wrapper;
  std::unique_ptr<ChildProcess> discovery;

  CLI::App* Add(CLI::App& app);
  int Run(int argc, char** argv);
  // The steps of Run.
  Status PlaceOnTestbed();
  Status Secure();
  Status FreshDatabase();
  void Announce(const std::function<void(const std::string&)>& say) const;
  void PrintReport(const sim::FleetReport& report) const;
};

// Every host of the test bed has its own network: discovery on the bed's links.
Status FleetCommand::PlaceOnTestbed() {
  sim::FleetOptions& o = fleet;
  if (!bed.name.empty()) {
    dds.interfaces.clear();
    dds.peers.clear();
    server_wrapper = bed.On("server");
    o.robot_wrapper = [bed = bed](int robot) {
      return bed.On("robot" + std::to_string(robot + 1));
    };
    if (bed.mode == "ds") {
      discovery = std::make_unique<ChildProcess>();
      const std::string log = o.out_dir + "/discovery-server.log";
      const auto [program, args] = Wrapped(bed.On("ds"), "/usr/bin/fast-discovery-server",
                                           {"-i", "0", "-l", "10.77.0.2", "-p", "11811"});
      ::mkdir(o.out_dir.c_str(), 0755);
      if (!discovery->Start(program, args, log, log)) {
        return Status::Internal("cannot start fast-discovery-server");
      }
      dds.discovery_servers = {"10.77.0.2:11811"};
    } else if (bed.mode == "wan") {
      dds.transport = "tcp";
      dds.peers = {"10.77.0.1:7410"};
      server_settings = {"dds.tcp_port=7410"};
    }
  }
  return Status::Ok();
}

// DDS Security for the fleet when --secure: a keystore in OUT, himmd and each robot with an
// identity of its own.
Status FleetCommand::Secure() {
  // The fleet decides its own security: its himmd and robots do not follow the SROS2
  // environment of the shell that started it.
  dds.security = {};
  ::unsetenv("ROS_SECURITY_ENABLE");
  if (secure) {
    const std::string keystore = fleet.out_dir + "/keystore";
    if (Status st = sim::MakeFleetKeystore(keystore_tool, keystore, dds.partition, fleet.robots);
        !st.ok()) {
      return st;
    }
    char resolved[4096];
    dds.security = {true, ::realpath(keystore.c_str(), resolved) ? resolved : keystore,
                    sim::kFleetAdminEnclave, "Enforce"};
  }
  return Status::Ok();
}

// The database the fleet starts from: empty, in OUT unless --db names one.
Status FleetCommand::FreshDatabase() {
  if (db.empty()) db = fleet.out_dir + "/himm.db";
  if (::access(db.c_str(), F_OK) == 0) {
    if (!overwrite) {
      return Status::AlreadyExists(
          db + " exists; the fleet starts from an empty database (--overwrite replaces it)");
    }
    for (const char* suffix : {"", "-wal", "-shm"}) std::remove((db + suffix).c_str());
  }
  return Status::Ok();
}

void FleetCommand::Announce(const std::function<void(const std::string&)>& say) const {
  const sim::FleetOptions& o = fleet;
  const std::string log = o.out_dir + "/himmd.log";
  say("himmd serving " + db + " on DDS domain " + std::to_string(dds.domain) + ", partition " +
      dds.partition + " (log " + log + ")");
  if (!bed.name.empty()) {
    say("network test bed " + bed.name + " (" + bed.mode + "): himmd on 10.77.0.1, robot i on " +
        "10.77.0.(11+i)" +
        (bed.mode == "ds"    ? ", discovery through the Discovery Server on 10.77.0.2"
         : bed.mode == "wan" ? ", TCP over 10 Mbit/s robot links losing 1 % each way"
                             : ", multicast discovery"));
  }
  if (secure) {
    say("DDS Security on: keystore " + dds.security.keystore + ", himmd as " + sim::kServerEnclave +
        ", each robot as " + sim::RobotEnclave("<robot id>"));
  }
  say(std::to_string(o.robots) + " robots, " + std::to_string(o.train_houses) + " training and " +
      std::to_string(o.test_houses) + " test houses, " + std::to_string(o.episodes_per_house) +
      " episodes per house, seed " + std::to_string(o.seed) + "; memory at test: episodic " +
      (o.agent.episodic ? "on" : "off") + ", semantic " + (o.agent.semantic ? "on" : "off"));
}

void FleetCommand::PrintReport(const sim::FleetReport& r) const {
  const sim::FleetOptions& o = fleet;
  const auto* report = &r;
  if (json_out) {
    json j = {{"seconds", report->seconds},
              {"rules_added", report->rules_added},
              {"rules_merged", report->rules_merged},
              {"rules_kept", report->rules_kept},
              {"rules_dropped", report->rules_dropped},
              {"trial_kept", report->trial_kept},
              {"trial_dropped", report->trial_dropped},
              {"trial_untried", report->trial_untried},
              {"trial_undecided", report->trial_undecided},
              {"trial_replayed", report->trial_replayed},
              {"train", json::array()},
              {"test", json::array()}};
    for (const auto& r : report->train) j["train"].push_back(sim::ToJson(r));
    for (const auto& r : report->test) j["test"].push_back(sim::ToJson(r));
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  if (!report->train.empty()) {
    std::printf("\nTraining houses (no memory; ground truth stored for rule extraction)\n%s",
                sim::SummaryTable(report->train).c_str());
    std::printf("rules extracted: %u added, %u merged\n", report->rules_added,
                report->rules_merged);
    if (o.validate_rules) {
      std::printf("place rules cross-validated across the training houses: %u kept, %u dropped\n",
                  report->rules_kept, report->rules_dropped);
    }
    if (!report->trial.empty()) {
      std::printf("rules tried in held-out training houses: %u kept, %u dropped, %u untried\n",
                  report->trial_kept, report->trial_dropped, report->trial_untried);
    }
  }
  if (!report->test.empty()) {
    std::printf("\nTest houses (episodic %s, semantic %s)\n%s", o.agent.episodic ? "on" : "off",
                o.agent.semantic ? "on" : "off", sim::SummaryTable(report->test).c_str());
  }
  std::string verdicts;
  if (o.train && o.validate_rules)
    verdicts += "; rule verdicts: " + o.out_dir + "/rule-verdicts.jsonl";
  if (!report->trial.empty()) verdicts += "; rule trials: " + o.out_dir + "/rule-trials.jsonl";
  std::printf(
      "\nsuccess and SPL: GOAT subtasks; answer and answer*SPL: EQA questions; recalled: share of "
      "tasks that navigated to a recalled target.\n"
      "%.0f s. Trajectories and maps: %s/png; per-subtask records: %s/results.jsonl%s.\n"
      "Inspect the memory: serve it with  %s --db %s  and ask  %s episodes list  (or show, "
      "map render, recall, rules list).\n",
      report->seconds, o.out_dir.c_str(), o.out_dir.c_str(), verdicts.c_str(), himmd.c_str(),
      db.c_str(), Beside("client/himmctl/himmctl", "himmctl").c_str());
}

int FleetCommand::Run(int argc, char** argv) {
  memory.Apply(fleet);
  if (!bed.mode.empty() && bed.name.empty()) return RunInTestbed(bed, fleet.robots, argc, argv);
  if (dds.partition.empty()) dds.partition = RandomId("himm-fleet-");
  if (Status st = PlaceOnTestbed(); !st.ok()) return Fail("--testbed " + bed.mode, st);
  ::mkdir(fleet.out_dir.c_str(), 0755);
  if (Status st = Secure(); !st.ok()) return Fail("making the fleet's keystore", st);
  fleet.dds = dds.Options();
  fleet.robot_program = Self();
  // Progress goes to stderr under --json: stdout holds the JSON alone.
  auto say = [this](const std::string& line) {
    FILE* to = json_out ? stderr : stdout;
    std::fprintf(to, "%s\n", line.c_str());
    std::fflush(to);
  };
  fleet.progress = say;
  overwrite = overwrite || db.empty();
  if (Status st = FreshDatabase(); !st.ok()) return Fail("--db", st);
  const std::string log = fleet.out_dir + "/himmd.log";
  auto server = sim::ServeDatabase(himmd, db, fleet.dds, log, server_settings, server_wrapper);
  if (!server.ok()) return Fail("starting " + himmd, server.status());
  Announce(say);
  auto report = sim::RunFleet(fleet);
  const Status stopped = sim::StopServing(**server, log);
  if (!report.ok()) return Fail("fleet", report.status());
  if (!stopped.ok()) return Fail("himmd", stopped);
  PrintReport(*report);
  return 0;
}

CLI::App* FleetCommand::Add(CLI::App& app) {
  fleet.out_dir = "himm-fleet";
  bed.tool = Beside("deploy/himm-testbed", HIMM_TESTBED_TOOL);
  CLI::App* f = app.add_subcommand("fleet", "Run the simulated fleet against a himmd it starts");
  dds.Add(f);
  f->add_option("--db", db,
                "Database himmd keeps, left for himmctl (default OUT/himm.db, replaced each run)");
  f->add_flag("--overwrite", overwrite, "Replace --db if it exists");
  f->add_option("--out", fleet.out_dir,
                "Directory for PNGs, records and logs (default himm-fleet)");
  f->add_option("--himmd", himmd, "The himmd program")->capture_default_str();
  f->add_flag("--secure", secure,
              "Run under DDS Security: make a keystore in OUT/keystore, with an identity for "
              "himmd and each robot");
  f->add_option("--keystore-tool", keystore_tool, "The himm-keystore program")
      ->capture_default_str();
  f->add_option("--testbed", bed.mode,
                "Run himmd and every robot on their own hosts of a network test bed (root): "
                "lan (multicast discovery), ds (a Discovery Server, no multicast) or wan (TCP, "
                "10 Mbit/s robot links losing 1 %)")
      ->check(CLI::IsMember({"lan", "ds", "wan"}));
  f->add_option("--in-testbed", bed.name, "(internal) the test bed this run is inside")->group("");
  f->add_option("--testbed-tool", bed.tool, "The himm-testbed program")->capture_default_str();
  f->add_option("--robots", fleet.robots, "Robot processes (default 2)")->check(CLI::Range(1, 16));
  f->add_option("--train-houses", fleet.train_houses, "Training houses (default 2)")
      ->check(CLI::Range(0, 100));
  f->add_option("--test-houses", fleet.test_houses, "Test houses (default 2)")
      ->check(CLI::Range(0, 100));
  f->add_option("--episodes", fleet.episodes_per_house, "Episodes per house (default 3)")
      ->check(CLI::Range(1, 50));
  f->add_option("--seed", fleet.seed, "Seed of houses, tasks and noise (default 1)");
  f->add_option("--clock-epoch", fleet.clock_epoch_ns,
                "The simulated clock at every house's first episode, UNIX ns; episode e starts "
                "e hours later (default: as many hours before now as a house has episodes). "
                "Runs of one seed and epoch write the same records");
  f->add_option("--max-steps", fleet.agent.max_steps, "Step budget per task (default 150)");
  f->add_option("--recall-k", fleet.agent.recall_k, "K of the test robots' episodic recall")
      ->capture_default_str();
  memory.Add(f);
  f->add_flag("--json", json_out, "Print the report as JSON instead of the tables");
  f->add_flag("--trace", fleet.trace,
              "Robots log every step's state and decision (see --out/logs)");

  return f;
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-sim", "info");
  CLI::App app{"himm-sim: simulated robots using the himm memory service"};
  app.require_subcommand(1);

  FleetCommand fleet_command;
  CLI::App* f = fleet_command.Add(app);

  std::string robot_config;
  CLI::App* r = app.add_subcommand(
      "robot", "Run one robot's episode plans against himmd (the fleet starts these)");
  r->add_option("--config", robot_config,
                "The robot's configuration, JSON: plans, out, png_dir, trace, agent, dds "
                "(sim/include/himm/sim/robot_config.h)")
      ->required();

  HouseArgs house;
  house.Add(app);

  CLI11_PARSE(app, argc, argv);

  if (f->parsed()) return fleet_command.Run(argc, argv);
  if (r->parsed()) return RunRobot(robot_config);
  return RunHouse(house);
}
