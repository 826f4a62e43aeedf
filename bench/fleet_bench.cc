// himm-bench-fleet: a fleet's load on one himmd. Each robot is a process of its own with its
// own DDS participant (this program started again with hidden options), in its own episode of
// one shared environment: it ingests a VGA observation (640x480 JPEG + 16-bit depth PNG, the
// recorded-episode workload of workload.h) every 1 / --ingest-hz seconds and recalls with its
// current view every 1 / --recall-hz seconds, each call waited for as a robot's control loop
// does. Robots start together, their ticks spread over the period.
//
//   himm-bench-fleet [--robots 32] [--duration 300] [--ingest-hz 2] [--recall-hz 0.5]
//                    [--plot fleet.png] [--json]
//
// The parent samples himmd's RSS and CPU time (/proc), the machine's CPU and himmd's queues
// (ServerStatus) every --sample-s seconds, then reads each robot's latencies and counts and
// checks the store: every acknowledged observation stored once. It prints p50/p99 per
// service, the calls that got no reply, replies that came twice or late (the clients' own
// counts), and whether himmd's RSS plateaued. Exit code 1 when a reply or an acknowledged
// observation was lost or duplicated, 2 on a usage or set-up error. Loopback only.

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "bench_util.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/common/logging.h"
#include "himm/sim/fleet.h"
#include "workload.h"

namespace {

namespace fs = std::filesystem;
using himm::bench::Latency;
using himm::bench::Seconds;

constexpr char kProgram[] = "himm-bench-fleet";
constexpr char kEnvironment[] = "fleet-house";

[[noreturn]] void Die(const std::string& what, const himm::Status& st) {
  std::fprintf(stderr, "%s: %s: %s\n", kProgram, what.c_str(), st.ToString().c_str());
  std::exit(2);
}

int64_t Now() { return himm::SystemClock().MonotonicNs(); }

void SleepUntil(int64_t t_ns) {
  const int64_t d = t_ns - Now();
  if (d > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(d));
}

std::string EpisodeOf(int robot) { return "fleet-" + himm::sim::RobotId(robot); }

// What a robot process is told.
struct RobotArgs {
  int index = -1;  // >= 0: this process is that robot
  int domain = 0;
  std::string partition, workload, out;
  int64_t start_ns = 0;  // on the monotonic clock all processes of the host share
  double duration_s = 300, ingest_hz = 2, recall_hz = 0.5;
  int robots = 1;
};

// One service's calls, as a robot saw them or pooled over robots.
struct Calls {
  std::vector<double> us;             // round trips answered OK
  std::map<std::string, int> errors;  // by status code
  int sent = 0, late_ticks = 0;       // late: started over a period after its tick

  nlohmann::json Json() const {
    return {{"us", us}, {"errors", errors}, {"sent", sent}, {"late_ticks", late_ticks}};
  }
  // Pools a robot's Json().
  void Add(const nlohmann::json& j) {
    for (double v : j["us"]) us.push_back(v);
    for (const auto& [code, n] : j["errors"].items()) errors[code] += n.get<int>();
    sent += j["sent"].get<int>();
    late_ticks += j["late_ticks"].get<int>();
  }
  // Calls that got no reply (a reply with an error code is an answer, counted apart).
  int Unanswered() const {
    int n = 0;
    for (const auto& [code, count] : errors) {
      if (code == "DEADLINE_EXCEEDED" || code == "UNAVAILABLE") n += count;
    }
    return n;
  }
  nlohmann::json Summary() const {
    const Latency l = himm::bench::Summarise(us);
    return {{"sent", sent},
            {"p50_ms", l.p50_us / 1000},
            {"p99_ms", l.p99_us / 1000},
            {"errors", errors},
            {"unanswered", Unanswered()}};
  }
};

// Runs `call()` every `period_s` from `first_ns` until `end_ns`, one at a time.
template <typename Fn>
void Periodic(int64_t first_ns, double period_s, int64_t end_ns, Calls& calls, Fn&& call) {
  const auto period = static_cast<int64_t>(period_s * 1e9);
  for (int64_t tick = first_ns; tick < end_ns; tick += period) {
    SleepUntil(tick);
    const int64_t t0 = Now();
    if (t0 - tick > period) ++calls.late_ticks;
    ++calls.sent;
    const himm::Status st = call();
    if (st.ok()) {
      calls.us.push_back(static_cast<double>(Now() - t0) * 1e-3);
    } else {
      ++calls.errors[std::string(himm::CodeName(st.code()))];
    }
  }
}

// A robot's process: begins its episode, runs its ingest and recall loops, ends the episode
// and writes what it saw to a.out.
int RobotMain(const RobotArgs& a) {
  auto frames = himm::bench::LoadWorkload(a.workload);
  if (!frames.ok() || frames->empty()) Die("read the workload", frames.status());
  himm::client::ClientOptions co;
  co.dds = himm::bench::LoopbackDds();
  co.dds.domain = a.domain;
  co.dds.partition = a.partition;
  co.default_timeout_ms = 30000;
  auto client = himm::client::Client::Connect(co);
  if (!client.ok()) Die("connect", client.status());
  himm::client::Client& c = **client;
  if (auto st = c.WaitForServer(120000); !st.ok()) Die("wait for himmd", st);
  himm::Episode ep;
  ep.episode_id = EpisodeOf(a.index);
  ep.environment_id = kEnvironment;
  ep.robot_id = himm::sim::RobotId(a.index);
  ep.instruction = "where is the sofa?";
  ep.start_ns = himm::SystemClock().NowNs();
  if (auto r = c.BeginEpisode(ep); !r.ok()) Die("begin the episode", r.status());
  const bool ready_late = Now() > a.start_ns;

  // The robots' ticks spread over the period, so that they do not all send at once.
  const double phase = static_cast<double>(a.index) / a.robots;
  const int64_t end_ns = a.start_ns + static_cast<int64_t>(a.duration_s * 1e9);
  std::atomic<uint32_t> latest{0};
  uint32_t step = 0;
  int duplicates = 0;
  Calls ingest, recall;
  std::thread ingest_loop([&] {
    Periodic(a.start_ns + static_cast<int64_t>(phase / a.ingest_hz * 1e9), 1 / a.ingest_hz, end_ns,
             ingest, [&] {
               himm::Observation o = (*frames)[step % frames->size()];
               o.episode_id = ep.episode_id;
               o.step = step;
               o.stamp_ns = himm::SystemClock().NowNs();
               auto r = c.Ingest(o);
               if (!r.ok()) return r.status();
               duplicates += r->duplicate ? 1 : 0;
               latest = step++;
               return himm::Status::Ok();
             });
  });
  Periodic(a.start_ns + static_cast<int64_t>((0.5 + phase) / a.recall_hz * 1e9), 1 / a.recall_hz,
           end_ns, recall, [&] {
             const himm::Observation& view = (*frames)[latest % frames->size()];
             himm::RecallQuery q;
             q.environment_id = kEnvironment;
             q.episode_id = ep.episode_id;
             q.rgb = view.rgb;
             q.pose = view.pose;
             q.instruction = ep.instruction;
             return c.Recall(q).status();
           });
  ingest_loop.join();
  if (auto r = c.EndEpisode(ep.episode_id, himm::Outcome{}); !r.ok()) {
    Die("end the episode", r.status());
  }
  const himm::client::ClientStats stats = c.stats();
  const nlohmann::json out = {{"robot", a.index},
                              {"ready_late", ready_late},
                              {"ingest", ingest.Json()},
                              {"recall", recall.Json()},
                              {"acknowledged", step},
                              {"duplicate_acks", duplicates},
                              {"retries", stats.retries},
                              {"late_replies", stats.late_replies},
                              {"foreign_replies", stats.foreign_replies}};
  std::ofstream(a.out) << out.dump() << "\n";
  return 0;
}

// /proc figures of a process and of the machine.
struct ProcSample {
  double t_s = 0;
  double rss_mib = 0;
  double cpu_s = 0;           // the process's user + system time so far
  double machine_busy_s = 0;  // all cores' non-idle time so far
  double machine_total_s = 0;
  uint32_t map_updates = 0, index_pending = 0, requests = 0;  // himmd's queues
};

double RssMib(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024;
  }
  return 0;
}

double CpuSeconds(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(in)), {});
  const size_t close = s.rfind(')');
  if (close == std::string::npos) return 0;
  std::istringstream rest(s.substr(close + 2));
  std::string field;
  double utime = 0, stime = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {  // fields 14 and 15: utime, stime
    if (i == 14) utime = std::stod(field);
    if (i == 15) stime = std::stod(field);
  }
  return (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// The machine's busy and total CPU seconds (/proc/stat's first line).
std::pair<double, double> MachineCpu() {
  std::ifstream in("/proc/stat");
  std::string cpu;
  in >> cpu;
  double v[8] = {}, total = 0;
  for (double& x : v) {
    in >> x;
    total += x;
  }
  const double idle = v[3] + v[4];  // idle, iowait
  const double tck = static_cast<double>(sysconf(_SC_CLK_TCK));
  return {(total - idle) / tck, total / tck};
}

ProcSample Sample(pid_t himmd, int64_t t0, himm::client::Client& client) {
  ProcSample s;
  s.t_s = Seconds(Now() - t0);
  s.rss_mib = RssMib(himmd);
  s.cpu_s = CpuSeconds(himmd);
  std::tie(s.machine_busy_s, s.machine_total_s) = MachineCpu();
  if (auto info = client.ServerStatus(); info.ok()) {
    for (const auto& q : info->queues) {
      if (q.name == "map_updates") s.map_updates = q.depth;
      if (q.name == "index_pending") s.index_pending = q.depth;
      if (q.name == "requests") s.requests = q.depth;
    }
  }
  return s;
}

// RSS and CPU over the run, as a picture: RSS (MiB) above, CPU (% of one core) below, the
// load's window [load_from_s, load_to_s] shaded.
void Plot(const std::vector<ProcSample>& samples, double load_from_s, double load_to_s,
          const std::string& file) {
  if (samples.size() < 2) return;
  const int w = 900, h = 220, m = 50;
  cv::Mat img(2 * h + 3 * m, w + 2 * m, CV_8UC3, cv::Scalar(255, 255, 255));
  const double t_max = samples.back().t_s;
  double rss_max = 1, cpu_max = 100;
  std::vector<double> cpu(samples.size(), 0);
  for (size_t i = 1; i < samples.size(); ++i) {
    const double dt = samples[i].t_s - samples[i - 1].t_s;
    cpu[i] = dt > 0 ? 100 * (samples[i].cpu_s - samples[i - 1].cpu_s) / dt : 0;
    cpu_max = std::max(cpu_max, cpu[i]);
    rss_max = std::max(rss_max, samples[i].rss_mib);
  }
  auto x_of = [&](double t) { return m + static_cast<int>(w * std::min(t, t_max) / t_max); };
  auto panel = [&](int y0, const std::string& title, double y_max, size_t first, auto value) {
    cv::rectangle(img, {x_of(load_from_s), y0}, {x_of(load_to_s), y0 + h},
                  cv::Scalar(238, 238, 238), cv::FILLED);
    cv::rectangle(img, {m, y0}, {m + w, y0 + h}, cv::Scalar(160, 160, 160));
    cv::putText(img, title, {m, y0 - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::putText(img, std::to_string(static_cast<int>(y_max)), {4, y0 + 12}, cv::FONT_HERSHEY_PLAIN,
                0.9, cv::Scalar(80, 80, 80));
    cv::putText(img, "0", {30, y0 + h}, cv::FONT_HERSHEY_PLAIN, 0.9, cv::Scalar(80, 80, 80));
    auto px = [&](size_t i) {
      return cv::Point(x_of(samples[i].t_s), y0 + h - static_cast<int>(h * value(i) / y_max));
    };
    for (size_t i = first + 1; i < samples.size(); ++i) {
      cv::line(img, px(i - 1), px(i), cv::Scalar(200, 80, 0), 2, cv::LINE_AA);
    }
  };
  panel(m, "himmd RSS (MiB)", rss_max * 1.1, 0, [&](size_t i) { return samples[i].rss_mib; });
  panel(2 * m + h, "himmd CPU (% of one core)", cpu_max * 1.1, 1, [&](size_t i) { return cpu[i]; });
  cv::putText(
      img, "time 0 .. " + std::to_string(static_cast<int>(t_max)) + " s; shaded: the robots' load",
      {m, 2 * h + 3 * m - 12}, cv::FONT_HERSHEY_PLAIN, 1.0, cv::Scalar(0, 0, 0));
  cv::imwrite(file, img);
}

}  // namespace

namespace {

// The robots' figures pooled.
struct Pooled {
  Calls ingest, recall;
  int ready_late = 0;
  uint64_t acknowledged = 0, duplicate_acks = 0, retries = 0, late_replies = 0, foreign_replies = 0;
  uint64_t stored = 0, missing = 0;  // the store's counts of the robots' episodes

  void Add(const nlohmann::json& r) {
    ingest.Add(r["ingest"]);
    recall.Add(r["recall"]);
    ready_late += r["ready_late"].get<bool>() ? 1 : 0;
    acknowledged += r["acknowledged"].get<uint64_t>();
    duplicate_acks += r["duplicate_acks"].get<uint64_t>();
    retries += r["retries"].get<uint64_t>();
    late_replies += r["late_replies"].get<uint64_t>();
    foreign_replies += r["foreign_replies"].get<uint64_t>();
  }
  bool Clean() const {
    return ingest.Unanswered() == 0 && recall.Unanswered() == 0 && missing == 0 &&
           stored == acknowledged && duplicate_acks == 0 && late_replies == 0 &&
           foreign_replies == 0;
  }
};

// MiB per minute of a least-squares line through the RSS samples in [from_s, to_s].
double RssSlope(const std::vector<ProcSample>& s, double from_s, double to_s) {
  double n = 0, st = 0, sr = 0, stt = 0, str = 0;
  for (const ProcSample& p : s) {
    if (p.t_s < from_s || p.t_s > to_s) continue;
    n += 1;
    st += p.t_s;
    sr += p.rss_mib;
    stt += p.t_s * p.t_s;
    str += p.t_s * p.rss_mib;
  }
  const double den = n * stt - st * st;
  return n < 3 || den == 0 ? 0 : 60 * (n * str - st * sr) / den;
}

struct Run {
  RobotArgs shape;  // duration and rates
  std::vector<ProcSample> samples;
  double load_from_s = 0, load_to_s = 0;  // the load's window on the samples' clock
  Pooled pooled;
  double mean_payload_kib = 0;
  // himmd started again on the run's store, once serving: what its data alone holds in memory
  // (every vector is in the index), against which the load's end shows what caches hold.
  double rss_restarted_mib = 0;
};

nlohmann::json ResultJson(const Run& r) {
  const double mid = (r.load_from_s + r.load_to_s) / 2;
  const ProcSample *first = nullptr, *last = nullptr;
  double rss_peak = 0;
  for (const ProcSample& s : r.samples) {
    if (s.t_s < r.load_from_s || s.t_s > r.load_to_s) continue;
    if (first == nullptr) first = &s;
    last = &s;
    rss_peak = std::max(rss_peak, s.rss_mib);
  }
  nlohmann::json timeline = nlohmann::json::array();
  for (const ProcSample& s : r.samples) {
    timeline.push_back({{"t_s", s.t_s},
                        {"rss_mib", s.rss_mib},
                        {"cpu_s", s.cpu_s},
                        {"map_updates", s.map_updates},
                        {"index_pending", s.index_pending},
                        {"requests", s.requests}});
  }
  const Pooled& p = r.pooled;
  nlohmann::json j = {
      {"robots", r.shape.robots},
      {"duration_s", r.shape.duration_s},
      {"ingest_hz", r.shape.ingest_hz},
      {"recall_hz", r.shape.recall_hz},
      {"mean_payload_kib", r.mean_payload_kib},
      {"ingest", p.ingest.Summary()},
      {"recall", p.recall.Summary()},
      {"acknowledged", p.acknowledged},
      {"stored", p.stored},
      {"episodes_missing", p.missing},
      {"duplicate_acks", p.duplicate_acks},
      {"retries", p.retries},
      {"late_replies", p.late_replies},
      {"foreign_replies", p.foreign_replies},
      {"late_ticks", p.ingest.late_ticks + p.recall.late_ticks},
      {"robots_ready_late", p.ready_late},
      {"himmd_rss_mib_start", first ? first->rss_mib : 0},
      {"himmd_rss_mib_end", last ? last->rss_mib : 0},
      {"himmd_rss_mib_peak", rss_peak},
      {"himmd_rss_mib_restarted", r.rss_restarted_mib},
      {"himmd_rss_slope_first_half_mib_per_min", RssSlope(r.samples, r.load_from_s, mid)},
      {"himmd_rss_slope_second_half_mib_per_min", RssSlope(r.samples, mid, r.load_to_s)},
      {"clean", p.Clean()},
      {"timeline", timeline}};
  if (first != nullptr && last != nullptr && last->t_s > first->t_s) {
    const double dt = last->t_s - first->t_s;
    j["himmd_cpu_percent_of_one_core"] = 100 * (last->cpu_s - first->cpu_s) / dt;
    j["machine_cpu_busy_percent"] = 100 * (last->machine_busy_s - first->machine_busy_s) /
                                    (last->machine_total_s - first->machine_total_s);
  }
  return j;
}

void PrintResult(const nlohmann::json& j) {
  std::printf(
      "%d robots for %.0f s, each ingesting VGA (%.0f KiB) at %.1f Hz and recalling at "
      "%.1f Hz\n",
      j["robots"].get<int>(), j["duration_s"].get<double>(), j["mean_payload_kib"].get<double>(),
      j["ingest_hz"].get<double>(), j["recall_hz"].get<double>());
  std::printf("%-10s %8s %10s %10s %10s %8s\n", "service", "calls", "p50 (ms)", "p99 (ms)",
              "errors", "no reply");
  for (const char* svc : {"ingest", "recall"}) {
    const auto& s = j[svc];
    int errors = 0;
    for (const auto& [code, n] : s["errors"].items()) errors += n.get<int>();
    std::printf("%-10s %8d %10.2f %10.2f %10d %8d\n", svc, s["sent"].get<int>(),
                s["p50_ms"].get<double>(), s["p99_ms"].get<double>(), errors,
                s["unanswered"].get<int>());
  }
  std::printf(
      "acknowledged %llu, stored %llu; duplicate acks %llu, late or repeated replies %llu, "
      "foreign replies %llu, retries %llu, late ticks %d\n",
      j["acknowledged"].get<unsigned long long>(), j["stored"].get<unsigned long long>(),
      j["duplicate_acks"].get<unsigned long long>(), j["late_replies"].get<unsigned long long>(),
      j["foreign_replies"].get<unsigned long long>(), j["retries"].get<unsigned long long>(),
      j["late_ticks"].get<int>());
  std::printf(
      "himmd RSS %.0f -> %.0f MiB (peak %.0f; %.0f MiB restarted on the same store); "
      "slope %.1f MiB/min in the first half of the load, %.1f in the second\n",
      j["himmd_rss_mib_start"].get<double>(), j["himmd_rss_mib_end"].get<double>(),
      j["himmd_rss_mib_peak"].get<double>(), j["himmd_rss_mib_restarted"].get<double>(),
      j["himmd_rss_slope_first_half_mib_per_min"].get<double>(),
      j["himmd_rss_slope_second_half_mib_per_min"].get<double>());
  if (j.contains("himmd_cpu_percent_of_one_core")) {
    std::printf("himmd CPU %.0f %% of one core; the machine %.0f %% busy (robots included)\n",
                j["himmd_cpu_percent_of_one_core"].get<double>(),
                j["machine_cpu_busy_percent"].get<double>());
  }
  std::printf("%s\n", j["clean"].get<bool>() ? "no reply or observation lost or duplicated"
                                             : "LOST OR DUPLICATED REPLIES OR OBSERVATIONS");
}

}  // namespace

namespace {

std::string Self() { return himm::SelfPath(kProgram); }

// Starts the robots, samples himmd until they have all exited, and pools what they saw.
void RunRobots(const fs::path& dir, const RobotArgs& shape, himm::ChildProcess& himmd,
               himm::client::Client& admin, Run& run) {
  const int64_t t0 = Now();
  // Time to start, join the domain, match himmd's services and begin: then all go at once.
  const int64_t start_ns = t0 + static_cast<int64_t>((10 + 0.75 * shape.robots) * 1e9);
  std::vector<std::unique_ptr<himm::ChildProcess>> robots;
  for (int i = 0; i < shape.robots; ++i) {
    const std::string out = (dir / ("robot-" + std::to_string(i) + ".json")).string();
    const std::string log = (dir / ("robot-" + std::to_string(i) + ".log")).string();
    auto p = std::make_unique<himm::ChildProcess>();
    if (!p->Start(Self(), {"--robot",           std::to_string(i),
                           "--robot-domain",    std::to_string(shape.domain),
                           "--robot-partition", shape.partition,
                           "--robot-workload",  shape.workload,
                           "--robot-out",       out,
                           "--robot-start-ns",  std::to_string(start_ns),
                           "--robots",          std::to_string(shape.robots),
                           "--duration",        std::to_string(shape.duration_s),
                           "--ingest-hz",       std::to_string(shape.ingest_hz),
                           "--recall-hz",       std::to_string(shape.recall_hz)},
                  log, log)) {
      Die("start robot " + std::to_string(i), himm::Status::Internal("fork failed"));
    }
    robots.push_back(std::move(p));
  }
  run.load_from_s = Seconds(start_ns - t0);
  run.load_to_s = run.load_from_s + shape.duration_s;
  std::atomic<bool> done{false};
  std::thread sampler([&] {
    for (int64_t next = t0; !done; next += static_cast<int64_t>(5e9)) {
      SleepUntil(next);
      if (done) break;
      run.samples.push_back(Sample(himmd.pid(), t0, admin));
      const ProcSample& s = run.samples.back();
      std::fprintf(stderr,
                   "  t=%4.0f s  himmd RSS %6.0f MiB  CPU %6.1f s  queues: requests %u, map "
                   "updates %u, index pending %u\n",
                   s.t_s, s.rss_mib, s.cpu_s, s.map_updates, s.index_pending, s.requests);
    }
  });
  std::vector<int> codes;
  for (auto& p : robots) codes.push_back(p->Wait());
  done = true;
  sampler.join();
  for (int i = 0; i < shape.robots; ++i) {
    const fs::path out = dir / ("robot-" + std::to_string(i) + ".json");
    std::ifstream in(out);
    if (codes[static_cast<size_t>(i)] != 0 || !in) {
      Die("robot " + std::to_string(i),
          himm::Status::Internal("exit code " + std::to_string(codes[static_cast<size_t>(i)]) +
                                 "; see " +
                                 (dir / ("robot-" + std::to_string(i) + ".log")).string()));
    }
    run.pooled.Add(nlohmann::json::parse(in));
    // The store's own count: every acknowledged observation stored, once.
    auto ep = admin.GetEpisode(EpisodeOf(i));
    if (ep.ok()) {
      run.pooled.stored += ep->observation_count;
    } else {
      ++run.pooled.missing;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr(kProgram, "warn");
  CLI::App app{"himm-bench-fleet - many robot processes ingesting and recalling on one himmd"};
  RobotArgs a;
  std::string plot, workdir;
  bool json_out = false;
  int frames = 40;
  app.add_option("--robots", a.robots, "Robot processes")->check(CLI::Range(1, 200));
  app.add_option("--duration", a.duration_s, "Seconds of load")->check(CLI::PositiveNumber);
  app.add_option("--ingest-hz", a.ingest_hz, "Observations per second per robot")
      ->check(CLI::PositiveNumber);
  app.add_option("--recall-hz", a.recall_hz, "Recalls per second per robot")
      ->check(CLI::PositiveNumber);
  app.add_option("--frames", frames, "Distinct VGA frames each robot cycles through");
  app.add_option("--plot", plot, "Write himmd's RSS and CPU over the run to this PNG");
  app.add_flag("--json", json_out, "Print the results as one JSON object");
  // A robot's process (this program started again by itself).
  app.add_option("--robot", a.index)->group("");
  app.add_option("--robot-domain", a.domain)->group("");
  app.add_option("--robot-partition", a.partition)->group("");
  app.add_option("--robot-workload", a.workload)->group("");
  app.add_option("--robot-out", a.out)->group("");
  app.add_option("--robot-start-ns", a.start_ns)->group("");
  CLI11_PARSE(app, argc, argv);
  if (a.index >= 0) return RobotMain(a);

  const fs::path dir = fs::temp_directory_path() / himm::RandomId("himm-bench-fleet-");
  fs::create_directories(dir);
  a.workload = (dir / "episode").string();
  std::fprintf(stderr, "generating %d VGA frames ...\n", frames);
  if (auto st = himm::bench::MakeWorkload(MAKE_EPISODE_BIN, a.workload, frames, 640, 480);
      !st.ok()) {
    Die("generator", st);
  }
  Run run;
  if (auto obs = himm::bench::LoadWorkload(a.workload); obs.ok()) {
    size_t bytes = 0;
    for (const auto& o : *obs) bytes += o.rgb.data.size() + o.depth.data.size();
    run.mean_payload_kib = static_cast<double>(bytes) / static_cast<double>(obs->size()) / 1024;
  }
  const himm::wire::DdsOptions dds = himm::bench::LoopbackDds();
  a.domain = dds.domain;
  a.partition = dds.partition;
  run.shape = a;
  const std::string log = (dir / "himmd.log").string();
  auto himmd = himm::sim::ServeDatabase(HIMMD_BIN, (dir / "fleet.db").string(), dds, log);
  if (!himmd.ok()) Die("start himmd", himmd.status());
  himm::client::ClientOptions co;
  co.dds = dds;
  auto admin = himm::client::Client::Connect(co);
  if (!admin.ok()) Die("connect", admin.status());
  if (auto st = (*admin)->WaitForServer(30000); !st.ok()) Die("wait for himmd", st);
  std::fprintf(stderr, "%d robots, %.0f s of load ...\n", a.robots, a.duration_s);
  RunRobots(dir, a, **himmd, **admin, run);
  admin->reset();
  if (auto st = himm::sim::StopServing(**himmd, log); !st.ok()) Die("stop himmd", st);
  auto again = himm::sim::ServeDatabase(HIMMD_BIN, (dir / "fleet.db").string(), dds, log);
  if (!again.ok()) Die("start himmd again", again.status());
  run.rss_restarted_mib = RssMib((*again)->pid());
  if (auto st = himm::sim::StopServing(**again, log); !st.ok()) Die("stop himmd", st);
  const nlohmann::json result = ResultJson(run);
  if (!plot.empty()) Plot(run.samples, run.load_from_s, run.load_to_s, plot);
  if (json_out) {
    std::printf("%s\n", result.dump(2).c_str());
  } else {
    PrintResult(result);
  }
  fs::remove_all(dir);
  return run.pooled.Clean() ? 0 : 1;
}
