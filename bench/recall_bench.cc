// himm-bench-recall: episodic recall latency over DDS with the built-in reasoner, for a
// building holding N stored observations, against the floor it cannot beat, measured in the
// same run: the same recall in-process (the server core on the same store and graphs, no DDS)
// plus a raw Fast DDS round trip of the same request and reply sizes (raw_echo.h).
//
//   himm-bench-recall [--observations 10000,100000] [--episodes 100] [--calls 300]
//                     [--index auto|exact|hnsw] [--workdir DIR] [--json]
//
// The store is filled in-process through the same Store code himmd uses (the ingest path is
// himm-bench-service's subject). Each observation is a pose on a robot's path through a
// 40 x 40 m building with a global embedding that varies smoothly with the pose (random
// Fourier features of position and heading, as place embeddings do: near views look alike),
// one region with a household label, and a small JPEG. himmd then serves it as its own
// process: once to build its graphs (they are snapshotted at its stop) and its maps, and
// again for the start that is timed (to serving, and to every vector in its graphs) and the
// recalls. With --workdir the stores and snapshots are kept and the next run starts from them.

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <thread>

#include "bench_util.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/common/image_codec.h"
#include "himm/common/logging.h"
#include "himm/server/config.h"
#include "himm/server/core.h"
#include "himm/server/embedders.h"
#include "himm/server/store.h"
#include "himm/wire/services.h"
#include "raw_echo.h"
#include "wire_sizes.h"

namespace {

namespace fs = std::filesystem;
using himm::bench::Latency;

constexpr char kProgram[] = "himm-bench-recall";
constexpr char kEnvironment[] = "bench-building";
constexpr uint32_t kDim = 256;  // himm-image-v1

[[noreturn]] void Die(const std::string& what, const himm::Status& st) {
  himm::bench::Die(kProgram, what, st);
}

// A smooth map from (x, y, heading) to a unit vector: cos(W p + b) with W ~ N(0, 1/scale).
class PlaceEmbedding {
 public:
  explicit PlaceEmbedding(uint32_t seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> w(0, 1.0 / 1.5);  // about 1.5 m and 1.5 rad of coherence
    std::uniform_real_distribution<double> b(0, 2 * M_PI);
    for (auto& row : w_) {
      for (double& v : row) v = w(rng);
    }
    for (double& v : b_) v = b(rng);
  }
  std::vector<float> operator()(double x, double y, double yaw) const {
    const double p[4] = {x, y, 1.5 * std::cos(yaw), 1.5 * std::sin(yaw)};
    std::vector<float> out(kDim);
    double norm = 0;
    for (uint32_t i = 0; i < kDim; ++i) {
      double a = b_[i];
      for (int j = 0; j < 4; ++j) a += w_[i][static_cast<size_t>(j)] * p[j];
      out[i] = static_cast<float>(std::cos(a));
      norm += static_cast<double>(out[i]) * out[i];
    }
    for (float& v : out) v = static_cast<float>(v / std::sqrt(norm));
    return out;
  }

 private:
  std::array<std::array<double, 4>, kDim> w_{};
  std::array<double, kDim> b_{};
};

struct Step {
  double x, y, yaw;
};

// A robot's path: a random walk with momentum inside the building.
std::vector<Step> Walk(std::mt19937& rng, size_t steps) {
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> turn(0, 0.35);
  std::vector<Step> out;
  Step s{2 + 36 * u(rng), 2 + 36 * u(rng), 2 * M_PI * u(rng)};
  for (size_t i = 0; i < steps; ++i) {
    out.push_back(s);
    s.yaw += turn(rng);
    double nx = s.x + 0.3 * std::cos(s.yaw), ny = s.y + 0.3 * std::sin(s.yaw);
    if (nx < 1 || nx > 39 || ny < 1 || ny > 39) {
      s.yaw += M_PI;  // turn back at the walls
      continue;
    }
    s.x = nx;
    s.y = ny;
  }
  return out;
}

himm::Pose PoseOf(const Step& s) {
  himm::Pose p;
  p.position = {s.x, s.y, 1.2};
  // Camera z forward along the heading, y down.
  // Columns: camera x (right), y (down), z (forward) in the building frame.
  const double c = std::cos(s.yaw), sn = std::sin(s.yaw);
  const Eigen::Matrix3d r = (Eigen::Matrix3d() << sn, 0, c, -c, 0, sn, 0, -1, 0).finished();
  p.orientation = Eigen::Quaterniond(r);
  return p;
}

const char* const kLabels[] = {"refrigerator", "sofa",  "bed",        "toilet", "sink",
                               "table",        "chair", "television", "plant",  "bathtub"};

void Fill(const std::string& db, size_t n, size_t episodes, const PlaceEmbedding& embed) {
  himm::server::StoreOptions so;
  so.path = db;
  so.synchronous = "normal";
  so.max_batch = 512;
  so.write_queue_capacity = 4096;
  auto store = himm::server::Store::Open(so);
  if (!store.ok()) Die("open store", store.status());
  if (auto st = (*store)->vectors().RegisterSpaces(himm::server::ServerConfig{}.embedding_spaces);
      !st.ok()) {
    Die("register spaces", st);
  }
  cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(90, 120, 150));
  const himm::Image jpeg = *himm::EncodeRgb(bgr, himm::ImageEncoding::kJpeg);
  std::mt19937 rng(7);
  const size_t per_episode = n / episodes;
  std::fprintf(stderr, "filling %s with %zu observations in %zu episodes ...\n", db.c_str(), n,
               episodes);
  for (size_t e = 0; e < episodes; ++e) {
    himm::Episode ep;
    ep.episode_id = "bench-ep-" + std::to_string(e);
    ep.environment_id = kEnvironment;
    ep.robot_id = "robot-" + std::to_string(e % 8);
    ep.instruction = "where is the refrigerator?";
    ep.start_ns = 1765600000000000000 + static_cast<int64_t>(e) * 1000000000000;
    if (auto r = (*store)->episodes().BeginEpisode(ep); !r.ok()) Die("begin", r.status());
    const auto path = Walk(rng, per_episode);
    std::vector<std::thread> writers;
    for (int t = 0; t < 8; ++t) {
      writers.emplace_back([&, t] {
        for (size_t i = static_cast<size_t>(t); i < path.size(); i += 8) {
          himm::Observation o;
          o.episode_id = ep.episode_id;
          o.step = static_cast<uint32_t>(i);
          o.stamp_ns = ep.start_ns + static_cast<int64_t>(i) * 100000000;
          o.pose = PoseOf(path[i]);
          o.intrinsics = {64, 48, 32, 32, 32, 24};
          o.rgb = jpeg;
          o.global_embedding = {"himm-image-v1", embed(path[i].x, path[i].y, path[i].yaw)};
          himm::Region r;
          // Objects stay where they are: the label depends on the place.
          const size_t cell =
              static_cast<size_t>(path[i].x / 4) * 10 + static_cast<size_t>(path[i].y / 4);
          r.label = kLabels[cell % 10];
          r.score = 0.8f;
          r.box = {10, 10, 20, 20};
          r.box_3d = himm::Box3D{{path[i].x + 0.5, path[i].y - 0.3, 0},
                                 {path[i].x + 1.1, path[i].y + 0.3, 1.0}};
          r.embedding = himm::server::EmbedText(r.label);
          o.regions.push_back(std::move(r));
          if (auto res = (*store)->episodes().PutObservation(o); !res.ok())
            Die("put", res.status());
        }
      });
    }
    for (auto& w : writers) w.join();
    if (e % 10 == 9) std::fprintf(stderr, "  %zu/%zu episodes\n", e + 1, episodes);
  }
  if (auto st = (*store)->Close(); !st.ok()) Die("close", st);
}

// Waits until himmd's background work is done: every vector in its graphs and every map
// caught up with the stored observations (its "index_pending" and "map_updates" queues, as
// `status()` reports them, empty); returns how long that took, in seconds.
template <typename StatusFn>
double WaitForIdle(const char* who, StatusFn&& status) {
  const int64_t t0 = himm::SystemClock().MonotonicNs();
  while (true) {
    himm::Result<himm::ServerInfo> info = status();
    if (!info.ok()) Die("status", info.status());
    uint32_t vectors = 0, maps = 0;
    for (const auto& q : info->queues) {
      vectors += q.name == "index_pending" ? q.depth : 0;
      maps += q.name == "map_updates" ? q.depth : 0;
    }
    if (vectors == 0 && maps == 0) break;
    std::fprintf(stderr, "\r  %s: %u vectors to index, %u map updates   ", who, vectors, maps);
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  const double idle_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  std::fprintf(stderr, "\n  %s: index and maps ready after %.1f s\n", who, idle_s);
  return idle_s;
}

// The current views: a new robot somewhere on the paths, with a slightly different pose.
std::vector<himm::RecallQuery> CurrentViews(int calls, const PlaceEmbedding& embed) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<himm::RecallQuery> queries;
  for (int i = 0; i < calls; ++i) {
    const Step s{2 + 36 * u(rng), 2 + 36 * u(rng), 2 * M_PI * u(rng)};
    himm::RecallQuery q;
    q.environment_id = kEnvironment;
    q.episode_id = "bench-new-episode";
    q.global_embedding = {"himm-image-v1", embed(s.x, s.y, s.yaw)};
    q.pose = PoseOf(s);
    q.instruction = "where is the refrigerator?";
    q.k = 10;
    queries.push_back(std::move(q));
  }
  return queries;
}

// What a recall decided, summed over the calls.
struct Decisions {
  size_t verified = 0, selected = 0, no_explore = 0;

  void Add(const himm::RecallResult& r) {
    for (const auto& c : r.candidates) verified += c.verified ? 1 : 0;
    selected += r.selected_episode_id.empty() ? 0 : 1;
    no_explore += r.explore ? 0 : 1;
  }
};

// Times a recall of each of `queries` through `recall(query, timed)`, after 20 untimed ones
// for warm-up.
template <typename RecallFn>
Latency TimeRecalls(const std::vector<himm::RecallQuery>& queries, RecallFn&& recall) {
  for (size_t i = 0; i < std::min<size_t>(20, queries.size()); ++i) recall(queries[i], false);
  return himm::bench::Time(static_cast<int>(queries.size()),
                           [&](int i) { recall(queries[static_cast<size_t>(i)], true); });
}

// himmd serving a store, and what its start took.
struct Himmd {
  himm::ChildProcess process;
  std::unique_ptr<himm::client::Client> client;
  double serving_s = 0;      // from the exec to the first ServerStatus answered
  double index_ready_s = 0;  // from the exec to every vector in its graphs, every map built
  bool from_snapshot = false;
};

// Starts himmd on `db` and waits until its index is complete.
std::unique_ptr<Himmd> StartHimmd(const std::string& db, const himm::wire::DdsOptions& dds,
                                  const std::string& index, const std::string& log) {
  auto h = std::make_unique<Himmd>();
  h->from_snapshot = fs::exists(db + ".index");
  // The client joins first, so that the time measured is himmd's start, not discovery's.
  himm::client::ClientOptions co;
  co.dds = dds;
  co.default_timeout_ms = 60000;
  auto client = himm::client::Client::Connect(co);
  if (!client.ok()) Die("connect", client.status());
  h->client = std::move(client).value();
  auto args = himm::bench::HimmdArgs(db, dds);
  args.insert(args.end(), {"--set", "index.kind=" + index});
  const int64_t t0 = himm::SystemClock().MonotonicNs();
  if (!h->process.Start(HIMMD_BIN, args, log, log, /*append=*/true)) {
    Die("start himmd", himm::Status::Internal("fork failed"));
  }
  if (auto st = h->client->WaitForServer(600000); !st.ok()) Die("wait for himmd", st);
  h->serving_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  std::fprintf(stderr, "  himmd serving after %.1f s (%s)\n", h->serving_s,
               h->from_snapshot ? "graph snapshots present" : "no graph snapshots");
  (void)WaitForIdle("himmd", [&] { return h->client->ServerStatus(); });
  h->index_ready_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  return h;
}

void StopHimmd(std::unique_ptr<Himmd> h) {
  h->client.reset();  // leave the DDS domain before himmd stops
  if (int rc = h->process.Stop(SIGTERM); rc != 0) {
    Die("stop himmd", himm::Status::Internal("exit code " + std::to_string(rc)));
  }
}

// The median of the wire sizes of the calls made: what the raw echo repeats.
std::pair<size_t, size_t> MedianSizes(std::vector<std::pair<size_t, size_t>> sizes) {
  std::vector<size_t> req, rep;
  for (const auto& [q, r] : sizes) {
    req.push_back(q);
    rep.push_back(r);
  }
  std::sort(req.begin(), req.end());
  std::sort(rep.begin(), rep.end());
  return {req[req.size() / 2], rep[rep.size() / 2]};
}

std::string Self() { return himm::SelfPath(kProgram); }

// One size's figures.
struct SizeFigures {
  size_t n = 0;
  double build_s = 0;  // a start without snapshots, to every graph built (0: snapshots existed)
  double serving_s = 0, index_ready_s = 0;  // a start from the snapshots
  Latency dds, echo, status;
  Latency inproc[2];                     // before and after the DDS run
  std::pair<size_t, size_t> wire_bytes;  // median request, reply
  double inproc_index_s = 0;             // the in-process core's start, to the index ready
  Decisions decided;

  // The in-process run of the two with the lower p50: the floor is the best measured.
  const Latency& BestInProcess() const {
    return inproc[0].p50_us <= inproc[1].p50_us ? inproc[0] : inproc[1];
  }
};

std::string HimmdLog(const fs::path& logs, size_t n) {
  return (logs / ("himmd-" + std::to_string(n) + ".log")).string();
}

// A first start of himmd on a store just filled: it builds the graphs (snapshotted at its
// stop) and the maps of the episodes, as it would have while they were ingested, so that
// nothing of that runs behind the recalls timed below and every run starts from the same
// graphs. A marker file says it was done.
void Prepare(const fs::path& logs, const std::string& db, const std::string& index,
             SizeFigures& f) {
  if (fs::exists(db + ".index") && fs::exists(db + ".prepared")) return;
  auto build = StartHimmd(db, himm::bench::LoopbackDds(), index, HimmdLog(logs, f.n));
  f.build_s = build->index_ready_s;
  StopHimmd(std::move(build));
  std::ofstream(db + ".prepared") << "graphs and maps built\n";
}

// Over DDS: himmd as its own process, its start timed, then the raw echo of the same sizes.
void OverDds(const fs::path& logs, const std::string& db, const std::string& index,
             const std::vector<himm::RecallQuery>& queries, SizeFigures& f) {
  const himm::wire::DdsOptions dds = himm::bench::LoopbackDds();
  auto h = StartHimmd(db, dds, index, HimmdLog(logs, f.n));
  f.serving_s = h->serving_s;
  f.index_ready_s = h->index_ready_s;
  std::vector<std::pair<size_t, size_t>> sizes;
  f.dds = TimeRecalls(queries, [&](const himm::RecallQuery& q, bool timed) {
    auto r = h->client->Recall(q);
    if (!r.ok()) Die("recall", r.status());
    if (!timed) return;
    f.decided.Add(*r);
    sizes.push_back(himm::bench::WireSizes<himm::wire::RecallService>(q, *r));
  });
  f.status = himm::bench::Time(static_cast<int>(queries.size()) * 3, [&](int) {
    if (auto r = h->client->ServerStatus(); !r.ok()) Die("status", r.status());
  });
  StopHimmd(std::move(h));
  f.wire_bytes = MedianSizes(std::move(sizes));
  auto echo = himm::bench::RawEchoInChild(Self(), (logs / "echo.log").string(), dds,
                                          static_cast<int>(queries.size()), f.wire_bytes);
  if (!echo.ok()) Die("raw echo", echo.status());
  f.echo = *echo;
}

// In-process: the same server core on the same store (its graphs loaded from the snapshots
// himmd wrote), the same queries, no DDS.
Latency InProcess(const std::string& db, const std::string& index,
                  const std::vector<himm::RecallQuery>& queries, SizeFigures& f) {
  himm::server::ServerConfig config;
  config.store.path = db;
  if (auto st = himm::server::ApplyOverride(config, "index.kind=" + index); !st.ok()) {
    Die("index.kind", st);
  }
  const int64_t t0 = himm::SystemClock().MonotonicNs();
  auto core = himm::server::Core::Start(config);
  if (!core.ok()) Die("start the server core", core.status());
  himm::server::MemoryService& svc = (*core)->service();
  (void)WaitForIdle("in-process", [&] { return svc.ServerStatus(false); });
  f.inproc_index_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  const Latency l = TimeRecalls(queries, [&](const himm::RecallQuery& q, bool) {
    if (auto r = svc.Recall(q); !r.ok()) Die("in-process recall", r.status());
  });
  if (auto st = (*core)->Stop(); !st.ok()) Die("stop the server core", st);
  return l;
}

nlohmann::json ToJson(const SizeFigures& f, const std::string& index, size_t calls) {
  const Latency& inproc = f.BestInProcess();
  const double n_calls = static_cast<double>(calls);
  return {{"observations", f.n},
          {"index", index},
          {"graph_build_s", f.build_s},
          {"himmd_serving_s", f.serving_s},
          {"himmd_index_ready_s", f.index_ready_s},
          {"inprocess_index_ready_s", f.inproc_index_s},
          {"recall_dds_p50_ms", f.dds.p50_us / 1000},
          {"recall_dds_p99_ms", f.dds.p99_us / 1000},
          {"recall_inprocess_p50_ms", inproc.p50_us / 1000},
          {"recall_inprocess_p99_ms", inproc.p99_us / 1000},
          {"recall_inprocess_runs_p50_ms", {f.inproc[0].p50_us / 1000, f.inproc[1].p50_us / 1000}},
          {"raw_echo_p50_ms", f.echo.p50_us / 1000},
          {"raw_echo_p99_ms", f.echo.p99_us / 1000},
          {"request_bytes", f.wire_bytes.first},
          {"reply_bytes", f.wire_bytes.second},
          {"ratio_p50_vs_echo_plus_inprocess", f.dds.p50_us / (f.echo.p50_us + inproc.p50_us)},
          // Tails do not add, so p99 has no floor: what the DDS run adds to the in-process one.
          {"p99_added_ms", (f.dds.p99_us - inproc.p99_us) / 1000},
          {"status_p50_ms", f.status.p50_us / 1000},
          {"verified_per_call", static_cast<double>(f.decided.verified) / n_calls},
          {"selected_share", static_cast<double>(f.decided.selected) / n_calls},
          {"no_explore_share", static_cast<double>(f.decided.no_explore) / n_calls}};
}

// Where the graphs of a run came from.
std::string BuildNote(double build_s) {
  if (build_s <= 0) return "graphs and maps from an earlier run";
  char buf[96];
  std::snprintf(buf, sizeof buf, "a start before it built the graphs and maps in %.1f s", build_s);
  return buf;
}

void Print(const nlohmann::json& r) {
  std::printf(
      "N=%zu index=%s\n"
      "  recall over DDS    p50 %8.2f ms  p99 %8.2f ms\n"
      "  in-process         p50 %8.2f ms  p99 %8.2f ms  (the better of two runs)\n"
      "  raw echo           p50 %8.3f ms  p99 %8.3f ms  (%zu B request, %zu B reply)\n"
      "  DDS / (echo + in-process) at p50: %.2f; DDS adds %.2f ms at p99\n"
      "  verified %.1f of 10, episode selected %.0f%%, I_explore=0 %.0f%%\n"
      "  himmd start: serving after %.1f s, index and maps ready after %.1f s (%s)\n",
      r["observations"].get<size_t>(), r["index"].get<std::string>().c_str(),
      r["recall_dds_p50_ms"].get<double>(), r["recall_dds_p99_ms"].get<double>(),
      r["recall_inprocess_p50_ms"].get<double>(), r["recall_inprocess_p99_ms"].get<double>(),
      r["raw_echo_p50_ms"].get<double>(), r["raw_echo_p99_ms"].get<double>(),
      r["request_bytes"].get<size_t>(), r["reply_bytes"].get<size_t>(),
      r["ratio_p50_vs_echo_plus_inprocess"].get<double>(), r["p99_added_ms"].get<double>(),
      r["verified_per_call"].get<double>(), 100 * r["selected_share"].get<double>(),
      100 * r["no_explore_share"].get<double>(), r["himmd_serving_s"].get<double>(),
      r["himmd_index_ready_s"].get<double>(), BuildNote(r["graph_build_s"].get<double>()).c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr(kProgram, "warn");
  CLI::App app{"himm-bench-recall - episodic recall latency over DDS at N stored observations"};
  std::vector<size_t> sizes = {10000, 100000};
  size_t episodes = 100;
  int calls = 300;
  std::string index = "auto", workdir;
  bool json_out = false;
  himm::bench::EchoServerArgs echo_server;
  app.add_option("--observations", sizes, "Stored observations per run")->delimiter(',');
  app.add_option("--episodes", episodes, "Episodes they are spread over");
  app.add_option("--calls", calls, "Recall calls timed per size")->check(CLI::PositiveNumber);
  app.add_option("--index", index, "index.kind for himmd")
      ->check(CLI::IsMember({"auto", "exact", "hnsw"}));
  app.add_option("--workdir", workdir,
                 "Keep the filled stores and their graph snapshots here and reuse them in the "
                 "next run (default: a temporary directory, removed at the end)");
  app.add_flag("--json", json_out, "Print the results as one JSON object");
  himm::bench::AddEchoServerOptions(app, echo_server);
  CLI11_PARSE(app, argc, argv);
  if (echo_server.serve) return himm::bench::RunEchoServer(echo_server);

  const bool keep = !workdir.empty();
  const fs::path dir =
      keep ? fs::path(workdir) : fs::temp_directory_path() / himm::RandomId("himm-bench-recall-");
  fs::create_directories(dir);
  const PlaceEmbedding embed(11);
  const std::vector<himm::RecallQuery> queries = CurrentViews(calls, embed);
  nlohmann::json results = nlohmann::json::array();
  for (size_t n : sizes) {
    const std::string db =
        (dir / ("recall-" + std::to_string(n) + "x" + std::to_string(episodes) + ".db")).string();
    // A store is reused only once it was filled completely.
    if (!fs::exists(db + ".filled")) {
      fs::remove(db);
      fs::remove_all(db + ".index");
      fs::remove(db + ".prepared");
      Fill(db, n, episodes, embed);
      std::ofstream(db + ".filled") << n << " observations\n";
    }
    SizeFigures f;
    f.n = n;
    Prepare(dir, db, index, f);
    f.inproc[0] = InProcess(db, index, queries, f);
    OverDds(dir, db, index, queries, f);
    f.inproc[1] = InProcess(db, index, queries, f);
    const nlohmann::json row = ToJson(f, index, queries.size());
    results.push_back(row);
    if (!json_out) Print(row);
    // The same work plus a round trip cannot take less than the two measured apart.
    if (row["ratio_p50_vs_echo_plus_inprocess"].get<double>() < 1.0) {
      std::fprintf(stderr,
                   "%s: recall over DDS at p50 took less than the in-process recall plus the raw "
                   "round trip: the floor is measured wrong\n",
                   kProgram);
      return 1;
    }
  }
  if (json_out) std::printf("%s\n", results.dump(2).c_str());
  if (!keep) fs::remove_all(dir);
  return 0;
}
