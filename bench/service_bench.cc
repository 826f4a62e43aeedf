// himm-bench-service: ingest throughput and call latency of himmd over DDS, each printed as
// a ratio against the same work done in-process (MemoryService on the same store code, no
// DDS) measured in the same run; the ServerStatus round trip also against a raw Fast DDS echo
// of the same request and reply sizes (raw_echo.h), its server in its own process as himmd
// is; with --secure also under DDS Security (authentication, access control, AES-GCM), as a
// ratio against the plain DDS run.
//
//   himm-bench-service [--observations N] [--width W] [--height H] [--status-calls N]
//                      [--window N] [--set KEY=VALUE]... [--secure] [--json]

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <future>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "bench_util.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/common/clock.h"
#include "himm/common/digest.h"
#include "himm/common/image_codec.h"
#include "himm/common/logging.h"
#include "himm/common/occupancy_grid.h"
#include "himm/common/occupancy_map.h"
#include "himm/server/config.h"
#include "himm/server/core.h"
#include "himm/server/embedders.h"
#include "himm/server/memory_service.h"
#include "himm/sim/fleet.h"
#include "himm/wire/services.h"
#include "raw_echo.h"
#include "wire_sizes.h"
#include "workload.h"

namespace {

namespace fs = std::filesystem;
using himm::SystemClock;

using himm::bench::Latency;
using himm::bench::Seconds;

template <typename Fn>
Latency Time(int calls, Fn&& fn) {
  return himm::bench::Time(calls, [&](int) { fn(); });
}

[[noreturn]] void Die(const std::string& what, const himm::Status& st) {
  himm::bench::Die("himm-bench-service", what, st);
}

himm::Episode BenchEpisode(const std::string& id) {
  himm::Episode e;
  e.episode_id = id;
  e.environment_id = "bench-room";
  e.robot_id = himm::sim::RobotId(0);  // the robot identity of a secure run
  return e;
}

struct Figures {
  double ingest_rate = 0;  // observations/s
  Latency sync_ingest;     // over DDS only
  Latency status;
  Latency raw_echo;                        // over DDS only: the echo of ServerStatus's sizes
  std::pair<size_t, size_t> status_bytes;  // request, reply
};

std::string Self() { return himm::SelfPath("himm-bench-service"); }

// The stages himmd runs for each observation, timed one at a time on one thread: where an
// observation's CPU goes (docs/benchmarks.md). The depth is decoded once, by validation; the
// region boxes and the map builder take that decode (the map builder reads the stored row only
// past its budget, maps.decoded_depth_bytes). The colour image is decoded as large as the
// built-in image embedder needs.
struct Stage {
  std::string name;
  double ms = 0;  // mean per observation
};

std::vector<Stage> StageBreakdown(const std::vector<himm::Observation>& obs) {
  std::vector<Stage> stages = {{"rgb JPEG decode (scaled)"}, {"depth PNG decode"},
                               {"region mask PNG decodes"},  {"built-in image embedding"},
                               {"region 3D boxes"},          {"content digest"},
                               {"map integration"}};
  himm::OccupancyMap map;
  for (const himm::Observation& o : obs) {
    int64_t t = SystemClock().MonotonicNs();
    auto lap = [&](Stage& s) {
      const int64_t now = SystemClock().MonotonicNs();
      s.ms += static_cast<double>(now - t) * 1e-6 / static_cast<double>(obs.size());
      t = now;
    };
    auto bgr = himm::DecodeRgbAtLeast(o.rgb, cv::Size(himm::server::kBuiltinImageInputWidth,
                                                      himm::server::kBuiltinImageInputHeight));
    lap(stages[0]);
    auto depth = himm::DecodeDepth(o.depth, static_cast<int>(o.intrinsics.width),
                                   static_cast<int>(o.intrinsics.height));
    lap(stages[1]);
    if (!bgr.ok() || !depth.ok())
      Die("decode the workload", bgr.ok() ? depth.status() : bgr.status());
    std::vector<cv::Mat> masks;
    for (const himm::Region& r : o.regions) {
      masks.push_back(r.mask_png.empty() ? cv::Mat()
                                         : cv::imdecode(r.mask_png, cv::IMREAD_UNCHANGED));
    }
    lap(stages[2]);
    (void)himm::server::EmbedImage(*bgr);
    lap(stages[3]);
    for (size_t i = 0; i < o.regions.size(); ++i) {
      (void)himm::server::RegionBox3D(*depth, o.intrinsics, o.pose, o.regions[i].box, masks[i]);
    }
    lap(stages[4]);
    (void)himm::ContentDigest(o);
    lap(stages[5]);
    (void)map.grid().Integrate(o.pose, o.intrinsics, *depth);
    lap(stages[6]);
  }
  return stages;
}

// Baseline: the same validation, enrichment, store and map building, in-process, with as many
// threads as himmd has workers.
Figures InProcess(const fs::path& tmp, const std::vector<himm::Observation>& obs, int status_calls,
                  const std::vector<std::string>& settings) {
  Figures f;
  himm::server::ServerConfig config;
  for (const std::string& s : settings) {
    if (auto st = himm::server::ApplyOverride(config, s); !st.ok()) Die("--set " + s, st);
  }
  config.store.path = (tmp / "inproc.db").string();
  auto core = himm::server::Core::Start(config);
  if (!core.ok()) Die("start the server core", core.status());
  himm::server::MemoryService& svc = (*core)->service();
  if (auto r = svc.BeginEpisode(BenchEpisode("bench-inproc")); !r.ok()) Die("begin", r.status());
  const int threads = 4;
  const int64_t t0 = SystemClock().MonotonicNs();
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (size_t i = static_cast<size_t>(t); i < obs.size(); i += threads) {
        himm::Observation o = obs[i];
        o.episode_id = "bench-inproc";
        if (auto r = svc.IngestObservation(o); !r.ok()) Die("in-process ingest", r.status());
      }
    });
  }
  for (auto& th : pool) th.join();
  f.ingest_rate = static_cast<double>(obs.size()) / Seconds(SystemClock().MonotonicNs() - t0);
  if (auto m = svc.GetMap(himm::MapQuery{"bench-inproc", {}}); !m.ok()) {
    Die("get map", m.status());
  }
  f.status = Time(status_calls, [&] {
    if (auto r = svc.ServerStatus(false); !r.ok()) Die("in-process status", r.status());
  });
  return f;
}

// Over DDS: himmd as its own process, a client in this one, loopback only. `secure`: with a
// keystore made for the run, himmd as its server identity and the client as robot-0.
Figures OverDds(const fs::path& tmp, const std::vector<himm::Observation>& obs, size_t window,
                int status_calls, const std::vector<std::string>& settings, bool secure = false) {
  Figures f;
  himm::wire::DdsOptions dds = himm::bench::LoopbackDds();
  const std::string name = secure ? "secure" : "dds";
  if (secure) {
    const std::string keystore = (tmp / "keystore").string();
    if (auto st = himm::sim::MakeFleetKeystore(HIMM_KEYSTORE_TOOL, keystore, dds.partition, 1);
        !st.ok()) {
      Die("make the keystore", st);
    }
    dds.security = {true, keystore, himm::sim::RobotEnclave(himm::sim::RobotId(0)), "Enforce"};
  }
  // himmd as the keystore's server identity when secure; waited for by the client's.
  auto server = himm::sim::ServeDatabase(HIMMD_BIN, (tmp / (name + ".db")).string(), dds,
                                         (tmp / (name + "-himmd.log")).string(), settings);
  if (!server.ok()) Die("start himmd", server.status());
  himm::client::ClientOptions co;
  co.dds = dds;
  co.ingest_window = window;
  co.default_timeout_ms = 30000;
  auto client = himm::client::Client::Connect(co);
  if (!client.ok()) Die("connect", client.status());
  if (auto st = (*client)->WaitForServer(15000); !st.ok()) Die("wait for himmd", st);
  auto& c = **client;
  if (auto r = c.BeginEpisode(BenchEpisode("bench-dds")); !r.ok()) Die("begin", r.status());
  // Warm up discovery and the connections, then measure.
  for (int i = 0; i < 20; ++i) (void)c.ServerStatus();

  const int64_t t0 = SystemClock().MonotonicNs();
  std::vector<std::future<himm::Result<himm::IngestResult>>> inflight;
  for (const auto& o : obs) {
    himm::Observation copy = o;
    copy.episode_id = "bench-dds";
    inflight.push_back(c.IngestAsync(copy));
  }
  for (auto& fut : inflight) {
    if (auto r = fut.get(); !r.ok()) Die("ingest over DDS", r.status());
  }
  f.ingest_rate = static_cast<double>(obs.size()) / Seconds(SystemClock().MonotonicNs() - t0);

  // The map builder works behind the acknowledgements; let it finish before the next phase.
  if (auto m = c.GetMap("bench-dds", {}, {60000}); !m.ok()) Die("get map", m.status());

  // One at a time: the latency a robot sees per acknowledged observation.
  if (auto r = c.BeginEpisode(BenchEpisode("bench-dds-sync")); !r.ok()) Die("begin", r.status());
  size_t next = 0;
  f.sync_ingest = Time(std::min<int>(100, static_cast<int>(obs.size())), [&] {
    himm::Observation copy = obs[next++ % obs.size()];
    copy.episode_id = "bench-dds-sync";
    if (auto r = c.Ingest(copy); !r.ok()) Die("sync ingest", r.status());
  });
  // Let the map builder catch up, so that the round trips below measure the call alone.
  if (auto m = c.GetMap("bench-dds-sync", {}, {60000}); !m.ok()) Die("get map", m.status());
  himm::ServerInfo info;
  auto status = [&] {
    auto r = c.ServerStatus();
    if (!r.ok()) Die("status over DDS", r.status());
    info = std::move(r).value();
  };
  if (secure) {
    f.status = Time(status_calls, status);
  } else {
    status();
    f.status_bytes = himm::bench::WireSizes<himm::wire::ServerStatusService>(false, info);
    // The same sizes through Fast DDS alone, with the same participant set-up and QoS, timed
    // in blocks taken in turn with himm's, so that both see the machine in the same state.
    auto echo = himm::bench::EchoInChild::Start(Self(), (tmp / "echo.log").string(), dds);
    if (!echo.ok()) Die("raw echo", echo.status());
    himm::bench::EchoClient& raw = (*echo)->client();
    auto raw_block = [&](int calls, std::vector<double>& us) {
      auto st = raw.RoundTripsInto(calls, f.status_bytes.first, f.status_bytes.second, us);
      if (!st.ok()) Die("raw echo", st);
    };
    std::vector<double> warm_up, himm_us, raw_us;
    himm::bench::TimeInto(
        status_calls / 4, [&](int) { status(); }, warm_up);
    raw_block(status_calls / 4, warm_up);
    constexpr int kBlocks = 20;
    for (int b = 0; b < kBlocks; ++b) {
      himm::bench::TimeInto(
          status_calls / kBlocks, [&](int) { status(); }, himm_us);
      raw_block(status_calls / kBlocks, raw_us);
    }
    f.status = himm::bench::Summarise(std::move(himm_us));
    f.raw_echo = himm::bench::Summarise(std::move(raw_us));
  }
  (*server)->Stop(SIGTERM);
  return f;
}

// One run's figures, as main prints them.
struct Results {
  size_t observations = 0;
  int width = 0, height = 0;
  double mean_kb = 0;
  size_t window = 0;
  std::vector<std::string> settings;
  std::vector<Stage> stages;
  Figures inproc{}, dds{}, sec{};
  bool secure = false;
};

// Were the stages all an observation cost: its CPU, ms.
double StagesMs(const std::vector<Stage>& stages) {
  double ms = 0;
  for (const Stage& st : stages) ms += st.ms;
  return ms;
}

nlohmann::json ResultsJson(const Results& r) {
  const Figures &dds = r.dds, &inproc = r.inproc, &sec = r.sec;
  nlohmann::json j = {
      {"observations", r.observations},
      {"image", std::to_string(r.width) + "x" + std::to_string(r.height)},
      {"mean_payload_kib", r.mean_kb},
      {"ingest_dds_obs_per_s", dds.ingest_rate},
      {"ingest_inprocess_obs_per_s", inproc.ingest_rate},
      {"ingest_ratio_dds_vs_inprocess", dds.ingest_rate / inproc.ingest_rate},
      {"ingest_sync_p50_us", dds.sync_ingest.p50_us},
      {"ingest_sync_p99_us", dds.sync_ingest.p99_us},
      {"status_dds_p50_us", dds.status.p50_us},
      {"status_dds_p99_us", dds.status.p99_us},
      {"status_inprocess_p50_us", inproc.status.p50_us},
      {"status_inprocess_p99_us", inproc.status.p99_us},
      {"status_ratio_p50_dds_vs_inprocess", dds.status.p50_us / inproc.status.p50_us},
      {"status_request_bytes", dds.status_bytes.first},
      {"status_reply_bytes", dds.status_bytes.second},
      {"raw_echo_p50_us", dds.raw_echo.p50_us},
      {"raw_echo_p99_us", dds.raw_echo.p99_us},
      {"status_ratio_p50_dds_vs_raw_echo", dds.status.p50_us / dds.raw_echo.p50_us},
      {"window", r.window},
      {"settings", r.settings}};
  for (const Stage& st : r.stages) j["stages_ms"][st.name] = st.ms;
  // Were these stages all an observation cost, two cores would ingest this many per second.
  j["stages_bound_obs_per_s_2_cores"] = 2e3 / StagesMs(r.stages);
  if (r.secure) {
    j["ingest_secure_obs_per_s"] = sec.ingest_rate;
    j["ingest_ratio_secure_vs_dds"] = sec.ingest_rate / dds.ingest_rate;
    j["ingest_sync_secure_p50_us"] = sec.sync_ingest.p50_us;
    j["status_secure_p50_us"] = sec.status.p50_us;
    j["status_secure_p99_us"] = sec.status.p99_us;
    j["status_ratio_p50_secure_vs_dds"] = sec.status.p50_us / dds.status.p50_us;
  }
  return j;
}

void PrintResults(const Results& r) {
  const Figures &dds = r.dds, &inproc = r.inproc, &sec = r.sec;
  // One figure measured two ways, and the ratio of the first to the second.
  auto row = [](const char* name, double a, double b) {
    std::printf("%-38s %12.0f %12.1f %8.2f\n", name, a, b, a / b);
  };
  auto head = [](const char* a, const char* b) {
    std::printf("\n%-38s %12s %12s %8s\n", "", a, b, "ratio");
  };
  std::printf("workload: %zu observations, %dx%d JPEG + 16-bit depth PNG, %.1f KiB each\n",
              r.observations, r.width, r.height, r.mean_kb);
  head("over DDS", "in-process");
  row("ingest (obs/s, window / 4 threads)", dds.ingest_rate, inproc.ingest_rate);
  row("ServerStatus p50 (us)", dds.status.p50_us, inproc.status.p50_us);
  row("ServerStatus p99 (us)", dds.status.p99_us, inproc.status.p99_us);
  head("himm", "raw echo");
  row("ServerStatus p50 (us)", dds.status.p50_us, dds.raw_echo.p50_us);
  // Tails do not compose: no ratio, the two side by side.
  std::printf("%-38s %12.0f %12.1f %8s\n", "ServerStatus p99 (us)", dds.status.p99_us,
              dds.raw_echo.p99_us, "-");
  std::printf(
      "  (%zu-byte requests, %zu-byte replies; the echo's server in its own process; the two\n"
      "   timed in 20 blocks taken in turn)\n\n",
      dds.status_bytes.first, dds.status_bytes.second);
  std::printf("per observation, one thread (ms):\n");
  for (const Stage& st : r.stages) {
    std::printf("  %-36s %8.2f\n", st.name.c_str(), st.ms);
  }
  std::printf("  %-36s %8.2f  -> at most %.0f obs/s on 2 cores\n\n", "these stages",
              StagesMs(r.stages), 2e3 / StagesMs(r.stages));
  std::printf("%-38s %12.0f\n", "ingest one at a time p50 (us)", dds.sync_ingest.p50_us);
  std::printf("%-38s %12.0f\n", "ingest one at a time p99 (us)", dds.sync_ingest.p99_us);
  if (r.secure) {
    head("secure DDS", "plain DDS");
    row("ingest (obs/s, window)", sec.ingest_rate, dds.ingest_rate);
    row("ServerStatus p50 (us)", sec.status.p50_us, dds.status.p50_us);
    row("ServerStatus p99 (us)", sec.status.p99_us, dds.status.p99_us);
    row("ingest one at a time p50 (us)", sec.sync_ingest.p50_us, dds.sync_ingest.p50_us);
  }
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-bench-service", "warn");
  CLI::App app{"himm-bench-service - himmd ingest rate and call latency over DDS vs in-process"};
  int observations = 300, width = 640, height = 480, status_calls = 2000;
  size_t window = 16;
  bool json_out = false, secure = false;
  himm::bench::EchoServerArgs echo_server;
  std::vector<std::string> settings;
  app.add_option("--observations", observations, "Observations to ingest per run");
  app.add_option("--width", width, "Image width");
  app.add_option("--height", height, "Image height");
  app.add_option("--status-calls", status_calls, "ServerStatus calls to time");
  app.add_option("--window", window, "Async ingest window over DDS");
  app.add_flag("--secure", secure,
               "Also run over DDS Security (a keystore made with deploy/himm-keystore)");
  app.add_flag("--json", json_out, "Print the results as one JSON object");
  app.add_option("--set", settings,
                 "A himmd setting (KEY=VALUE, as himmd --set), for himmd and the in-process "
                 "baseline alike; repeatable");
  // The raw echo's server process (this program started again by itself).
  himm::bench::AddEchoServerOptions(app, echo_server);
  CLI11_PARSE(app, argc, argv);
  if (echo_server.serve) return himm::bench::RunEchoServer(echo_server);

  const fs::path tmp = fs::temp_directory_path() / himm::RandomId("himm-bench-");
  fs::create_directories(tmp);
  std::fprintf(stderr, "generating %d observations of %dx%d ...\n", observations, width, height);
  if (himm::Status st = himm::bench::MakeWorkload(MAKE_EPISODE_BIN, (tmp / "episode").string(),
                                                  observations, width, height);
      !st.ok()) {
    Die("generator", st);
  }
  auto loaded = himm::bench::LoadWorkload((tmp / "episode").string());
  if (!loaded.ok()) Die("read episode", loaded.status());
  const std::vector<himm::Observation> obs = std::move(loaded).value();
  size_t payload = 0;
  for (const auto& o : obs) payload += o.rgb.data.size() + o.depth.data.size();
  Results r{.observations = obs.size(),
            .width = width,
            .height = height,
            .mean_kb = static_cast<double>(payload) / static_cast<double>(obs.size()) / 1024,
            .window = window,
            .settings = settings,
            .stages = StageBreakdown(obs),
            .secure = secure};
  r.inproc = InProcess(tmp, obs, status_calls, settings);
  r.dds = OverDds(tmp, obs, window, status_calls, settings);
  // himm's call does all the echo does and more: faster means the baseline is wrong.
  if (r.dds.status.p50_us < r.dds.raw_echo.p50_us) {
    std::fprintf(stderr,
                 "himm-bench-service: ServerStatus p50 %.1f us is below the raw echo's %.1f us "
                 "measured beside it: the baseline is measured wrong\n",
                 r.dds.status.p50_us, r.dds.raw_echo.p50_us);
    return 1;
  }
  if (secure) r.sec = OverDds(tmp, obs, window, status_calls, settings, true);
  if (json_out) {
    std::printf("%s\n", ResultsJson(r).dump(2).c_str());
  } else {
    PrintResults(r);
  }
  std::error_code ec;
  fs::remove_all(tmp, ec);
  return 0;
}
