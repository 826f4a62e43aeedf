// himm-bench-recall: episodic recall latency over DDS with the built-in reasoner, for a
// building holding N stored observations, printed as a ratio against the DDS round trip of a
// ServerStatus call measured in the same run (the floor every call pays).
//
//   himm-bench-recall [--observations 10000,100000] [--episodes 100] [--calls 300]
//                     [--index auto|exact|hnsw] [--json]
//
// The store is filled in-process through the same Store code himmd uses (the ingest path is
// himm-bench-service's subject), then himmd serves it as its own process. Each observation is
// a pose on a robot's path through a 40 x 40 m building with a global embedding that varies
// smoothly with the pose (random Fourier features of position and heading, as place
// embeddings do: near views look alike), one region with a household label, and a small JPEG.

#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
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
#include "himm/server/embedders.h"
#include "himm/server/store.h"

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

// Waits until himmd's graphs hold every vector; returns how long that took, in seconds.
double WaitForIndex(himm::client::Client& client) {
  const int64_t t0 = himm::SystemClock().MonotonicNs();
  while (true) {
    auto info = client.ServerStatus();
    if (!info.ok()) Die("status", info.status());
    uint32_t pending = 0;
    for (const auto& q : info->queues) pending += q.name == "index_pending" ? q.depth : 0;
    if (pending == 0) break;
    std::fprintf(stderr, "\r  himmd indexing: %u vectors pending   ", pending);
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  const double index_s = himm::bench::Seconds(himm::SystemClock().MonotonicNs() - t0);
  std::fprintf(stderr, "\n  index ready after %.1f s\n", index_s);
  return index_s;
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

// Recall over DDS against himmd serving `db`: latency against the ServerStatus round trip of
// the same run, and what the recalls decided.
nlohmann::json BenchSize(const fs::path& tmp, const std::string& db, size_t n,
                         const std::string& index, int calls, const PlaceEmbedding& embed) {
  const himm::wire::DdsOptions dds = himm::bench::LoopbackDds();
  himm::ChildProcess server;
  const std::string log = (tmp / ("himmd-" + std::to_string(n) + ".log")).string();
  auto args = himm::bench::HimmdArgs(db, dds);
  args.insert(args.end(), {"--set", "index.kind=" + index});
  server.Start(HIMMD_BIN, args, log, log);
  himm::client::ClientOptions co;
  co.dds = dds;
  co.default_timeout_ms = 60000;
  auto client = himm::client::Client::Connect(co);
  if (!client.ok()) Die("connect", client.status());
  if (auto st = (*client)->WaitForServer(60000); !st.ok()) Die("wait for himmd", st);
  // Graphs are built in the background; time recall once they are complete.
  const double index_s = WaitForIndex(**client);
  const std::vector<himm::RecallQuery> queries = CurrentViews(calls, embed);
  size_t verified = 0, selected = 0, explore0 = 0;
  for (int i = 0; i < 20; ++i) (void)(*client)->Recall(queries[static_cast<size_t>(i)]);  // warm
  const Latency recall = himm::bench::Time(calls, [&](int i) {
    auto r = (*client)->Recall(queries[static_cast<size_t>(i)]);
    if (!r.ok()) Die("recall", r.status());
    for (const auto& c : r->candidates) verified += c.verified ? 1 : 0;
    selected += r->selected_episode_id.empty() ? 0 : 1;
    explore0 += r->explore ? 0 : 1;
  });
  const Latency status = himm::bench::Time(calls * 3, [&](int) {
    if (auto r = (*client)->ServerStatus(); !r.ok()) Die("status", r.status());
  });
  (*client).reset();  // leave the DDS domain before himmd stops
  server.Stop(SIGTERM);
  return {{"observations", n},
          {"index", index},
          {"index_ready_s", index_s},
          {"recall_p50_ms", recall.p50_us / 1000},
          {"recall_p99_ms", recall.p99_us / 1000},
          {"status_p50_ms", status.p50_us / 1000},
          {"ratio_p50", recall.p50_us / status.p50_us},
          {"verified_per_call", static_cast<double>(verified) / calls},
          {"selected_share", static_cast<double>(selected) / calls},
          {"no_explore_share", static_cast<double>(explore0) / calls}};
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-bench-recall", "warn");
  CLI::App app{"himm-bench-recall - episodic recall latency over DDS at N stored observations"};
  std::vector<size_t> sizes = {10000, 100000};
  size_t episodes = 100;
  int calls = 300;
  std::string index = "auto";
  bool json_out = false;
  app.add_option("--observations", sizes, "Stored observations per run")->delimiter(',');
  app.add_option("--episodes", episodes, "Episodes they are spread over");
  app.add_option("--calls", calls, "Recall calls timed per size");
  app.add_option("--index", index, "index.kind for himmd")
      ->check(CLI::IsMember({"auto", "exact", "hnsw"}));
  app.add_flag("--json", json_out, "Print the results as one JSON object");
  CLI11_PARSE(app, argc, argv);

  const fs::path tmp = fs::temp_directory_path() / himm::RandomId("himm-bench-recall-");
  fs::create_directories(tmp);
  const PlaceEmbedding embed(11);
  nlohmann::json results = nlohmann::json::array();
  for (size_t n : sizes) {
    const std::string db = (tmp / ("recall-" + std::to_string(n) + ".db")).string();
    Fill(db, n, episodes, embed);
    const nlohmann::json row = BenchSize(tmp, db, n, index, calls, embed);
    results.push_back(row);
    if (!json_out) {
      std::printf(
          "N=%-7zu index=%-5s recall p50 %7.2f ms  p99 %7.2f ms  (%.1fx the ServerStatus round "
          "trip, p50 %.3f ms)  verified %.1f of 10, episode selected %.0f%%, I_explore=0 "
          "%.0f%%\n",
          n, index.c_str(), row["recall_p50_ms"].get<double>(), row["recall_p99_ms"].get<double>(),
          row["ratio_p50"].get<double>(), row["status_p50_ms"].get<double>(),
          row["verified_per_call"].get<double>(), 100 * row["selected_share"].get<double>(),
          100 * row["no_explore_share"].get<double>());
      std::fflush(stdout);
    }
  }
  if (json_out) std::printf("%s\n", results.dump(2).c_str());
  fs::remove_all(tmp);
  return 0;
}
