// himm-bench-link: what a robot on another host sees of himmd over each kind of link — VGA
// ingest rate, Recall p50/p99 and a small call's round trip — each against the raw Fast DDS
// round trip of the same payload sizes over the same link, measured in the same run
// (bench/raw_echo.h). Links: loopback on this host, and hosts of the network test bed
// (deploy/himm-testbed): a LAN with multicast discovery, and a 10 Mbit/s robot link losing
// 1 % of its packets each way, crossed by TCP, by UDP with the lossy-link tuning, and by UDP
// with Fast DDS's defaults.
//
//   himm-bench-link [--links loopback,lan,wan-tcp,wan-udp] [--observations N] [--recalls N]
//                   [--status-calls N] [--width W] [--height H] [--json]
//
// Test-bed links need root. The benchmark runs itself again in the test bed's "ops" host
// (`link`), which starts himmd and the echo server (`echo-server`) on "server" and the robot
// side (`robot`) on "robot1".

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <future>
#include <nlohmann/json.hpp>
#include <sstream>

#include "bench_util.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/common/logging.h"
#include "himm/sim/fleet.h"
#include "himm/sim/testbed.h"
#include "himm/wire/services.h"
#include "raw_echo.h"
#include "wire_sizes.h"
#include "workload.h"

namespace {

namespace fs = std::filesystem;
using himm::Status;
using json = nlohmann::json;

[[noreturn]] void Die(const std::string& what, const Status& st) {
  himm::bench::Die("himm-bench-link", what, st);
}

// One kind of link: how the robot side and the server side (himmd, the echo server) join
// DDS on it, and the test bed it needs (none: loopback).
struct Link {
  std::string name;
  std::string what;                     // for the table
  std::vector<std::string> testbed;     // `himm-testbed up` options; empty: loopback
  himm::wire::DdsOptions robot;         // the robot side
  std::vector<std::string> server_set;  // himmd --set on top of `robot`'s options
  himm::wire::DdsOptions echo_server;   // the echo server: as himmd
  himm::wire::DdsOptions echo_robot;    // the robot side of the echo
};

constexpr const char* kServerAddress = "10.77.0.1";
constexpr const char* kRobotAddress = "10.77.0.11";  // robot1
constexpr const char* kOpsAddress = "10.77.0.3";

// The lossy-link tuning of docs/operations.md: one IP packet per fragment, 8 of the 10 Mbit/s.
void TuneForLossyLink(himm::wire::DdsOptions& d) {
  d.udp_max_message_bytes = 1400;
  d.max_bytes_per_second = 1'000'000;
}

himm::Result<Link> MakeLink(const std::string& name, int domain, const std::string& partition) {
  Link l;
  l.name = name;
  himm::wire::DdsOptions d;
  d.domain = domain;
  d.partition = partition;
  d.security = {};
  d.discovery_servers.clear();
  const std::vector<std::string> wan = {"--robots", "1", "--rate",        "10mbit",
                                        "--loss",   "1", "--no-multicast"};
  if (name == "loopback") {
    l.what = "loopback on one host (UDP on 127.0.0.1)";
    d.interfaces = {"127.0.0.1"};
    d.initial_peers = {"127.0.0.1"};
  } else if (name == "lan") {
    l.what = "test-bed LAN, multicast discovery, UDP";
    l.testbed = {"--robots", "1"};
  } else if (name == "wan-tcp") {
    l.what = "10 Mbit/s, 1 % loss each way, TCP";
    l.testbed = wan;
    d.transport = "tcp";
    d.initial_peers = {std::string(kServerAddress) + ":7410"};
    l.server_set = {"dds.tcp_port=7410"};
  } else if (name.rfind("wan-udp", 0) == 0) {
    l.testbed = wan;
    d.initial_peers = {kServerAddress};
    l.server_set = {std::string("dds.initial_peers=[") + kRobotAddress + "," + kOpsAddress + "]"};
    TuneForLossyLink(d);
    if (name == "wan-udp") {
      l.what = "10 Mbit/s, 1 % loss each way, UDP tuned (1400-byte datagrams, 8 Mbit/s cap)";
    } else if (name == "wan-udp-untuned") {
      l.what = "10 Mbit/s, 1 % loss each way, UDP with Fast DDS's defaults";
      const himm::wire::DdsOptions defaults;
      d.udp_max_message_bytes = defaults.udp_max_message_bytes;
      d.max_bytes_per_second = defaults.max_bytes_per_second;
      d.heartbeat_period_ms = 3000;  // Fast DDS's own
    } else if (name == "wan-udp-small-datagrams") {
      l.what = "10 Mbit/s, 1 % loss each way, UDP, 1400-byte datagrams only";
      d.max_bytes_per_second = 0;
    } else if (name == "wan-udp-paced") {
      l.what = "10 Mbit/s, 1 % loss each way, UDP, 8 Mbit/s cap only";
      d.udp_max_message_bytes = himm::wire::DdsOptions().udp_max_message_bytes;
    } else {
      return Status::InvalidArgument("unknown link '" + name + "'");
    }
  } else {
    return Status::InvalidArgument("unknown link '" + name + "'");
  }
  l.robot = d;
  l.echo_server = d;
  l.echo_robot = d;
  if (d.transport == "tcp") {  // on the server host beside himmd: the next port
    l.echo_server.tcp_port = 7411;
    l.echo_robot.initial_peers = {std::string(kServerAddress) + ":7411"};
  }
  if (name.rfind("wan-udp", 0) == 0) l.echo_server.initial_peers = {kRobotAddress, kOpsAddress};
  return l;
}

// What every process of one link's run is told.
struct RunArgs {
  std::string link = "loopback";
  int domain = 0;
  std::string partition;
  std::string dir;  // the run's directory: workload, databases, logs
  std::string testbed;
  int observations = 60, recalls = 100, status_calls = 300;
  int call_timeout_ms = 60000;

  void Add(CLI::App* app) {
    app->add_option("--link", link, "One of the links of --links");
    app->add_option("--domain", domain);
    app->add_option("--partition", partition);
    app->add_option("--dir", dir);
    app->add_option("--testbed", testbed);
    app->add_option("--observations", observations, "VGA observations to ingest per link");
    app->add_option("--recalls", recalls, "Recall calls to time per link");
    app->add_option("--status-calls", status_calls, "ServerStatus calls to time per link");
    app->add_option("--call-timeout-ms", call_timeout_ms, "Deadline of each call");
  }
  std::vector<std::string> Args(const std::string& command) const {
    return {command,
            "--link",
            link,
            "--domain",
            std::to_string(domain),
            "--partition",
            partition,
            "--dir",
            dir,
            "--testbed",
            testbed,
            "--observations",
            std::to_string(observations),
            "--recalls",
            std::to_string(recalls),
            "--status-calls",
            std::to_string(status_calls),
            "--call-timeout-ms",
            std::to_string(call_timeout_ms)};
  }
  Link TheLink() const {
    auto l = MakeLink(link, domain, partition);
    if (!l.ok()) Die("--link", l.status());
    return *l;
  }
  std::string Workload() const { return dir + "/episode"; }
};

// This program's path.
std::string Self() { return himm::SelfPath("himm-bench-link"); }

// The wrapper that runs a program on `host` of the test bed `name`; none on loopback.
std::vector<std::string> On(const RunArgs& a, const std::string& host) {
  if (a.testbed.empty()) return {};
  return {"/bin/bash", HIMM_TESTBED_TOOL, "exec", a.testbed, host};
}

using himm::bench::WireSizes;

json LatencyJson(const himm::bench::Latency& l) {
  return {{"p50_us", l.p50_us}, {"p99_us", l.p99_us}};
}

// `calls` calls of `fn` (a Status each), timed: their latencies, or, when one fails, the
// error and how many completed before it. A link that stalls is a result of the benchmark.
template <typename Fn>
json TimedPhase(const std::string& link, const char* what, int calls, Fn&& fn) {
  Status failed = Status::Ok();
  int completed = 0;
  const himm::bench::Latency l = himm::bench::Time(calls, [&](int i) {
    if (!failed.ok()) return;
    failed = fn(i);
    if (failed.ok()) ++completed;
  });
  if (failed.ok()) return LatencyJson(l);
  std::fprintf(stderr, "[%s] %s stalled after %d calls: %s\n", link.c_str(), what, completed,
               failed.ToString().c_str());
  return {{"error", failed.ToString()}, {"completed", completed}};
}

// The sizes the raw echo repeats, measured on himm's calls.
struct CallSizes {
  size_t ingest_mean = 0;
  std::pair<size_t, size_t> status;  // request, reply
  size_t recall_request = 0, recall_reply = 0;
  int recalled = 0;
};

// Every observation ingested `window` in flight: out["ingest"]. A link that stalls is a
// result, not a failure of the benchmark: it is reported with what was acknowledged before
// the first call ran out of time.
void IngestPhase(himm::client::Client& c, std::vector<himm::Observation>& observations,
                 const himm::Episode& e, const Link& link, int window, json& out,
                 CallSizes& sizes) {
  auto* obs = &observations;
  std::fprintf(stderr, "[%s] ingest of %zu observations ...\n", link.name.c_str(), obs->size());
  for (himm::Observation& o : *obs) o.episode_id = e.episode_id;
  // The request size the raw echo repeats, taken outside the timed loop.
  size_t ingest_bytes = 0;
  for (const himm::Observation& o : *obs) {
    ingest_bytes += WireSizes<himm::wire::IngestObservationService>(o, {}).first;
  }
  const size_t ingest_mean = ingest_bytes / obs->size();
  sizes.ingest_mean = ingest_mean;
  const int64_t t0 = himm::SystemClock().MonotonicNs();
  std::vector<std::future<himm::Result<himm::IngestResult>>> inflight;
  for (const himm::Observation& o : *obs) inflight.push_back(c.IngestAsync(o));
  size_t acknowledged = 0;
  Status ingest_error = Status::Ok();
  for (auto& f : inflight) {
    if (auto r = f.get(); r.ok()) {
      ++acknowledged;
    } else if (ingest_error.ok()) {
      ingest_error = r.status();
    }
  }
  const double ingest_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  out["ingest"] = {
      {"obs_per_s", ingest_error.ok() ? static_cast<double>(obs->size()) / ingest_s : 0.0},
      {"acknowledged", acknowledged},
      {"seconds", ingest_s},
      {"request_bytes", ingest_mean},
      {"window", window}};
  if (!ingest_error.ok()) {
    std::fprintf(stderr, "[%s] ingest stalled: %s\n", link.name.c_str(),
                 ingest_error.ToString().c_str());
    out["ingest"]["error"] = ingest_error.ToString();
  }
}

// ServerStatus and Recall round trips: out["status"]["himm"], out["recall"]["himm"].
void CallPhase(himm::client::Client& c, const std::vector<himm::Observation>& observations,
               const himm::Episode& e, const Link& link, const RunArgs& a, json& out,
               CallSizes& sizes) {
  const auto* obs = &observations;
  std::fprintf(stderr, "[%s] %d ServerStatus and %d Recall calls ...\n", link.name.c_str(),
               a.status_calls, a.recalls);
  himm::ServerInfo info;
  out["status"]["himm"] = TimedPhase(link.name, "ServerStatus", a.status_calls, [&](int) {
    auto r = c.ServerStatus();
    if (r.ok()) info = *r;
    return r.status();
  });
  const auto status_sizes = WireSizes<himm::wire::ServerStatusService>(false, info);
  sizes.status = status_sizes;
  out["status"]["request_bytes"] = status_sizes.first;
  out["status"]["reply_bytes"] = status_sizes.second;

  himm::Episode current = e;
  current.episode_id = "bench-link-recall";
  if (auto r = c.BeginEpisode(current); !r.ok()) Die("begin", r.status());
  size_t recall_req = 0, recall_rep = 0;
  int recalled = 0;
  out["recall"]["himm"] = TimedPhase(link.name, "Recall", a.recalls, [&](int i) {
    const himm::Observation& o = (*obs)[static_cast<size_t>(i) % obs->size()];
    himm::RecallQuery q;
    q.environment_id = e.environment_id;
    q.episode_id = current.episode_id;
    q.rgb = o.rgb;
    q.pose = o.pose;
    q.instruction = "find the refrigerator";
    auto r = c.Recall(q);
    if (!r.ok()) return r.status();
    const auto [req, rep] = WireSizes<himm::wire::RecallService>(q, *r);
    recall_req += req;
    recall_rep += rep;
    ++recalled;
    return Status::Ok();
  });
  if (recalled > 0) {
    recall_req /= static_cast<size_t>(recalled);
    recall_rep /= static_cast<size_t>(recalled);
  }
  out["recall"]["request_bytes"] = recall_req;
  out["recall"]["reply_bytes"] = recall_rep;
  sizes.recall_request = recall_req;
  sizes.recall_reply = recall_rep;
  sizes.recalled = recalled;
}

// The raw Fast DDS echo of the same sizes: the baseline of each phase.
void RawEchoPhase(const Link& link, const RunArgs& a, size_t observations, int window,
                  const CallSizes& sizes, json& out) {
  const auto status_sizes = sizes.status;
  const size_t recall_req = sizes.recall_request, recall_rep = sizes.recall_reply;
  const int recalled = sizes.recalled;
  const size_t ingest_mean = sizes.ingest_mean;
  std::fprintf(stderr, "[%s] the raw echo of the same sizes ...\n", link.name.c_str());
  auto echo = himm::bench::EchoClient::Connect(link.echo_robot, a.call_timeout_ms);
  if (!echo.ok()) Die("connect to the echo server", echo.status());
  auto raw = [&](const himm::Result<himm::bench::Latency>& r) {
    return r.ok() ? LatencyJson(*r) : json{{"error", r.status().ToString()}};
  };
  out["status"]["raw"] = raw((*echo)->RoundTrips(a.status_calls, status_sizes.first,
                                                 status_sizes.second, a.call_timeout_ms));
  if (recalled > 0) {
    out["recall"]["raw"] =
        raw((*echo)->RoundTrips(a.recalls, recall_req, recall_rep, a.call_timeout_ms));
  } else {
    out["recall"]["raw"] = {{"error", "not run: no Recall was answered to take its sizes from"}};
  }
  auto raw_ingest =
      (*echo)->Stream(static_cast<int>(observations), ingest_mean, window, a.call_timeout_ms);
  out["ingest"]["raw_per_s"] = raw_ingest.ok() ? *raw_ingest : 0.0;
  if (!raw_ingest.ok()) out["ingest"]["raw_error"] = raw_ingest.status().ToString();
}

// The robot side: himm's calls, then the raw echo of the same sizes. One JSON object on stdout.
int RobotMain(const RunArgs& a) {
  const Link link = a.TheLink();
  auto obs = himm::bench::LoadWorkload(a.Workload());
  if (!obs.ok()) Die("load the workload", obs.status());
  himm::client::ClientOptions co;
  co.dds = link.robot;
  co.ingest_window = 16;
  co.default_timeout_ms = a.call_timeout_ms;
  auto client = himm::client::Client::Connect(co);
  if (!client.ok()) Die("connect", client.status());
  if (Status st = (*client)->WaitForServer(60000); !st.ok()) Die("wait for himmd", st);
  himm::client::Client& c = **client;
  himm::Episode e;
  e.episode_id = "bench-link";
  e.environment_id = "bench-room";
  e.robot_id = "robot-0";
  if (auto r = c.BeginEpisode(e); !r.ok()) Die("begin", r.status());
  for (int i = 0; i < 10; ++i) (void)c.ServerStatus();
  json out = {{"link", link.name}};

  CallSizes sizes;
  IngestPhase(c, *obs, e, link, co.ingest_window, out, sizes);
  // The map builder works behind the acknowledgements; let it finish before timing calls.
  if (auto m = c.GetMap(e.episode_id, {}, {a.call_timeout_ms}); !m.ok()) {
    std::fprintf(stderr, "[%s] get map: %s\n", link.name.c_str(), m.status().ToString().c_str());
  }
  CallPhase(c, *obs, e, link, a, out, sizes);
  RawEchoPhase(link, a, obs->size(), co.ingest_window, sizes, out);
  std::printf("%s\n", out.dump().c_str());
  return 0;
}

int EchoServerMain(const RunArgs& a) {
  return himm::bench::ServeEchoUntilSignalled(a.TheLink().echo_server);
}

// One link's run from the host this process is on: himmd and the echo server on "server",
// the robot side on "robot1" (all here on loopback). The robot side's JSON, with the link.
json RunLink(const RunArgs& a) {
  const Link link = a.TheLink();
  const std::string base = a.dir + "/" + link.name;
  himm::ChildProcess echo;
  const auto [echo_program, echo_args] =
      himm::Wrapped(On(a, "server"), Self(), a.Args("echo-server"));
  if (!echo.Start(echo_program, echo_args, base + "-echo.log", base + "-echo.log")) {
    Die("start the echo server", Status::Internal("fork failed"));
  }
  std::error_code ec;
  fs::remove(base + ".db", ec);
  auto himmd = himm::sim::ServeDatabase(HIMMD_BIN, base + ".db", link.robot, base + "-himmd.log",
                                        link.server_set, On(a, "server"));
  if (!himmd.ok()) Die("start himmd", himmd.status());
  himm::ChildProcess robot;
  const auto [robot_program, robot_args] = himm::Wrapped(On(a, "robot1"), Self(), a.Args("robot"));
  if (!robot.Start(robot_program, robot_args, base + "-robot.json", base + "-robot.log")) {
    Die("start the robot side", Status::Internal("fork failed"));
  }
  const int code = robot.Wait();
  std::fprintf(stderr, "%s", himm::ReadTextFile(base + "-robot.log").c_str());
  if (code != 0)
    Die("the robot side on " + link.name, Status::Internal("exit " + std::to_string(code)));
  if (Status st = himm::sim::StopServing(**himmd, base + "-himmd.log"); !st.ok()) Die("himmd", st);
  echo.Stop(SIGTERM);
  json j = json::parse(himm::ReadTextFile(base + "-robot.json"), nullptr, false);
  if (j.is_discarded()) Die("the robot side's output", Status::Internal("not JSON"));
  j["what"] = link.what;
  return j;
}

// The orchestrator: each link in turn, a test bed brought up for those that need one (and
// removed again, also when the run on it fails).
himm::Result<json> RunAll(RunArgs a, const std::vector<std::string>& links, int width, int height) {
  if (Status st =
          himm::bench::MakeWorkload(MAKE_EPISODE_BIN, a.Workload(), a.observations, width, height);
      !st.ok()) {
    Die("make the workload", st);
  }
  json results = json::array();
  for (const std::string& name : links) {
    a.link = name;
    const Link link = a.TheLink();
    std::fprintf(stderr, "link %s: %s\n", name.c_str(), link.what.c_str());
    if (link.testbed.empty()) {
      a.testbed.clear();
      results.push_back(RunLink(a));
      continue;
    }
    if (auto why = himm::sim::Testbed::Unavailable()) {
      return Status::FailedPrecondition("link " + name + " needs a network test bed: " + *why);
    }
    const himm::sim::Testbed bed(HIMM_TESTBED_TOOL, link.testbed, 'b');
    if (!bed.ok()) return Status::Internal("himm-testbed up: " + bed.up().err);
    a.testbed = bed.name();
    const auto [program, args] = himm::Wrapped(bed.On("ops"), Self(), a.Args("link"));
    const himm::ProcessResult r = himm::Run(program, args);
    std::fprintf(stderr, "%s", r.err.c_str());
    json j = json::parse(r.out, nullptr, false);
    if (r.exit_code != 0 || j.is_discarded()) {
      return Status::Internal("link " + name + ": the run on the test bed failed (exit " +
                              std::to_string(r.exit_code) + ", logs in " + a.dir + ")");
    }
    results.push_back(j);
  }
  return results;
}

// A figure of the table, or "stalled" where its phase did not finish.
std::string Cell(const json& phase, const char* key, double scale, const char* format) {
  if (!phase.contains(key) || !phase[key].is_number() || phase[key].get<double>() <= 0) {
    return "stalled";
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, format, phase[key].get<double>() * scale);
  return buf;
}

std::string Ratio(const json& a, const json& b, const char* key) {
  if (!a.contains(key) || !b.contains(key) || b[key].get<double>() <= 0 ||
      a[key].get<double>() <= 0) {
    return "-";
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", a[key].get<double>() / b[key].get<double>());
  return buf;
}

void PrintTable(const json& results, int observations, int width, int height) {
  std::printf(
      "VGA ingest (%dx%d, 16 in flight), Recall and ServerStatus over each link, against\n"
      "the raw Fast DDS round trip of the same payload sizes over the same link:\n\n",
      width, height);
  std::printf("%-24s %23s %31s %23s\n", "", "ingest obs/s", "Recall ms", "ServerStatus us");
  std::printf("%-24s %8s %8s %5s %7s %7s %7s %7s %5s %7s %7s %5s\n", "link", "himm", "raw", "x",
              "p50", "p99", "raw p50", "raw p99", "x", "p50", "raw p50", "x");
  for (const json& r : results) {
    const json& in = r["ingest"];
    json ingest_himm = {{"rate", in["obs_per_s"]}}, ingest_raw = {{"rate", in["raw_per_s"]}};
    const json& rh = r["recall"]["himm"];
    const json& rr = r["recall"]["raw"];
    const json& sh = r["status"]["himm"];
    const json& sr = r["status"]["raw"];
    std::printf("%-24s %8s %8s %5s %7s %7s %7s %7s %5s %7s %7s %5s\n",
                r["link"].get<std::string>().c_str(), Cell(ingest_himm, "rate", 1, "%.1f").c_str(),
                Cell(ingest_raw, "rate", 1, "%.1f").c_str(),
                Ratio(ingest_himm, ingest_raw, "rate").c_str(),
                Cell(rh, "p50_us", 1e-3, "%.2f").c_str(), Cell(rh, "p99_us", 1e-3, "%.2f").c_str(),
                Cell(rr, "p50_us", 1e-3, "%.2f").c_str(), Cell(rr, "p99_us", 1e-3, "%.2f").c_str(),
                Ratio(rh, rr, "p50_us").c_str(), Cell(sh, "p50_us", 1, "%.0f").c_str(),
                Cell(sr, "p50_us", 1, "%.0f").c_str(), Ratio(sh, sr, "p50_us").c_str());
  }
  std::printf("\nx: himm / raw for latencies, himm / raw rate for ingest.\n");
  for (const json& r : results) {
    const std::string name = r["link"].get<std::string>();
    std::printf("  %s: %s; ingest %.0f KiB, recall %.0f KiB -> %.1f KiB\n", name.c_str(),
                r["what"].get<std::string>().c_str(),
                r["ingest"]["request_bytes"].get<double>() / 1024,
                r["recall"]["request_bytes"].get<double>() / 1024,
                r["recall"]["reply_bytes"].get<double>() / 1024);
    const json& in = r["ingest"];
    if (in.contains("error")) {
      std::printf("    ingest stalled: %d of %d observations acknowledged in %.0f s: %s\n",
                  in["acknowledged"].get<int>(), observations, in["seconds"].get<double>(),
                  in["error"].get<std::string>().c_str());
    }
    if (in.contains("raw_error")) {
      std::printf("    raw echo stream: %s\n", in["raw_error"].get<std::string>().c_str());
    }
    for (const char* phase : {"recall", "status"}) {
      for (const char* side : {"himm", "raw"}) {
        const json& p = r[phase][side];
        if (p.contains("error")) {
          std::printf("    %s %s: %s\n", phase, side, p["error"].get<std::string>().c_str());
        }
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-bench-link", "warn");
  CLI::App app{"himm-bench-link - himmd over loopback, LAN and lossy WAN links vs raw Fast DDS"};
  RunArgs a;
  std::string links = "loopback,lan,wan-tcp,wan-udp";
  int width = 640, height = 480;
  bool json_out = false;
  app.add_option("--links", links,
                 "Comma-separated links: loopback, lan, wan-tcp, wan-udp, wan-udp-untuned, "
                 "wan-udp-small-datagrams, wan-udp-paced");
  app.add_option("--observations", a.observations, "VGA observations to ingest per link");
  app.add_option("--recalls", a.recalls, "Recall calls to time per link");
  app.add_option("--status-calls", a.status_calls, "ServerStatus calls to time per link");
  app.add_option("--call-timeout-ms", a.call_timeout_ms, "Deadline of each call (default 60000)");
  app.add_option("--width", width, "Image width");
  app.add_option("--height", height, "Image height");
  app.add_flag("--json", json_out, "Print the results as JSON");
  // The parts of one run, started by the benchmark itself.
  CLI::App* link_cmd = app.add_subcommand("link", "")->group("");
  CLI::App* robot_cmd = app.add_subcommand("robot", "")->group("");
  CLI::App* echo_cmd = app.add_subcommand("echo-server", "")->group("");
  for (CLI::App* sub : {link_cmd, robot_cmd, echo_cmd}) a.Add(sub);
  CLI11_PARSE(app, argc, argv);
  if (robot_cmd->parsed()) return RobotMain(a);
  if (echo_cmd->parsed()) return EchoServerMain(a);
  if (link_cmd->parsed()) {
    std::printf("%s\n", RunLink(a).dump().c_str());
    return 0;
  }

  std::vector<std::string> chosen;
  std::stringstream in(links);
  for (std::string l; std::getline(in, l, ',');) {
    if (auto ok = MakeLink(l, 0, ""); !ok.ok()) Die("--links", ok.status());
    chosen.push_back(l);
  }
  const fs::path tmp = fs::temp_directory_path() / himm::RandomId("himm-bench-link-");
  fs::create_directories(tmp);
  a.dir = tmp.string();
  a.domain = 170 + static_cast<int>(getpid() % 30);
  a.partition = himm::RandomId("himm-bench-");
  const auto run = RunAll(a, chosen, width, height);
  if (!run.ok()) Die("run", run.status());
  const json& results = *run;
  if (json_out) {
    std::printf("%s\n", json{{"image", std::to_string(width) + "x" + std::to_string(height)},
                             {"observations", a.observations},
                             {"links", results}}
                            .dump(2)
                            .c_str());
  } else {
    PrintTable(results, a.observations, width, height);
  }
  fs::remove_all(tmp);
  return 0;
}
