// himm-crash-cycles: kills himmd with SIGKILL at random moments while writers ingest and a
// deleter deletes, restarts it, and checks after every restart that
//   - every acknowledged step is stored, with exactly the content that was sent;
//   - every step that was sent but not acknowledged is either absent or complete;
//   - every acknowledged delete stays deleted;
//   - each episode's observation count is the number of its stored steps;
//   - PRAGMA integrity_check says ok.
//
//   himm-crash-cycles [--cycles N] [--writers N] [--seed S] [--min-ms A] [--max-ms B]
//                     [--shared-memory] [--json]
// Exit codes: 0 every cycle held, 1 a check failed, 2 the harness could not run.

#include <signal.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <set>
#include <thread>

#include "bench_util.h"
#include "himm/client/client.h"
#include "himm/common/child_process.h"
#include "himm/common/clock.h"
#include "himm/common/image_codec.h"
#include "himm/common/logging.h"

namespace {

namespace fs = std::filesystem;
using himm::Code;
using himm::Observation;

constexpr int kCallMs = 2000;

std::string WriterEpisode(int w) { return "crash-writer-" + std::to_string(w); }

// The observation writer `w` sends for `step`: the same bytes every time, so that a stored
// step can be compared with what was sent.
Observation Sample(int w, uint32_t step) {
  Observation o;
  o.episode_id = WriterEpisode(w);
  o.step = step;
  o.stamp_ns = 1'700'000'000'000'000'000 + step;
  o.pose.position = {1.0 + 0.01 * step, 2.0 + 0.1 * w, 1.2};
  o.intrinsics = {64, 48, 50.0, 50.0, 32.0, 24.0};
  cv::Mat bgr(48, 64, CV_8UC3);
  cv::RNG rng(static_cast<uint64_t>(w) << 32 | step);
  rng.fill(bgr, cv::RNG::UNIFORM, cv::Scalar::all(0), cv::Scalar::all(255));
  o.rgb = *himm::EncodeRgb(bgr, himm::ImageEncoding::kJpeg);
  o.depth = *himm::EncodeDepth(cv::Mat(48, 64, CV_32FC1, cv::Scalar(1.0f + 0.01f * (step % 50))),
                               himm::ImageEncoding::kPng16Mm);
  o.decision_log = "writer " + std::to_string(w) + " step " + std::to_string(step);
  return o;
}

himm::Episode EpisodeFor(const std::string& id) {
  himm::Episode e;
  e.episode_id = id;
  e.environment_id = "crash-site";
  e.robot_id = "crash-robot";
  e.start_ns = 1'700'000'000'000'000'000;
  return e;
}

// What the writers and the deleter did in one cycle, and what they were told.
struct Ledger {
  std::mutex mu;
  std::map<int, std::set<uint32_t>> acked;    // writer -> steps acknowledged (ever)
  std::map<int, std::set<uint32_t>> unacked;  // writer -> steps sent this cycle, no answer
  std::set<std::string> deleted;              // deletes acknowledged (ever); unanswered
                                              // ones may have happened or not
  uint64_t acks_this_cycle = 0;
};

struct Totals {
  int cycles = 0;
  uint64_t acked = 0, lost = 0, corrupt = 0, resurrected = 0, count_mismatch = 0,
           integrity_errors = 0, unacked_present = 0, restart_failures = 0;
  bool ok() const {
    return lost == 0 && corrupt == 0 && resurrected == 0 && count_mismatch == 0 &&
           integrity_errors == 0 && restart_failures == 0;
  }
};

class Harness {
 public:
  Harness(int writers, bool shared_memory, fs::path dir)
      : writers_(writers), dir_(std::move(dir)), dds_(himm::bench::LoopbackDds()) {
    dds_.shared_memory = shared_memory;
    next_step_.assign(static_cast<size_t>(writers), 0);
  }

  bool Connect() {
    for (int w = 0; w <= writers_; ++w) {  // the last one is the deleter's
      himm::client::ClientOptions o;
      o.dds = dds_;
      o.default_timeout_ms = kCallMs;
      auto c = himm::client::Client::Connect(o);
      if (!c.ok()) return false;
      clients_.push_back(std::move(c).value());
    }
    return true;
  }

  bool StartServer() {
    std::vector<std::string> args = himm::bench::HimmdArgs((dir_ / "himm.db").string(), dds_);
    if (!dds_.shared_memory) args.insert(args.end(), {"--set", "dds.shared_memory=false"});
    const std::string log = (dir_ / "himmd.log").string();
    if (!server_.Start(HIMMD_BIN, args, log, log, /*append=*/true)) return false;
    return clients_.back()->WaitForServer(30000).ok();
  }

  void Kill() { server_.Stop(SIGKILL); }
  void StopServer() { server_.Stop(SIGTERM); }

  // Runs the writers and the deleter until `stop`.
  void Load(std::atomic<bool>& stop) {
    std::vector<std::thread> threads;
    for (int w = 0; w < writers_; ++w) threads.emplace_back([this, w, &stop] { Write(w, stop); });
    threads.emplace_back([this, &stop] { Delete(stop); });
    for (auto& t : threads) t.join();
  }

  // Checks everything the ledger says against the restarted server; adds to `t`.
  void Verify(Totals& t) {
    for (int w = 0; w < writers_; ++w) {
      auto& c = *clients_[static_cast<size_t>(w)];
      for (uint32_t step : ledger_.acked[w]) {
        if (step < verified_[w]) continue;  // checked after an earlier restart
        switch (Check(c, w, step)) {
          case kMissing:
            ++t.lost;
            std::fprintf(stderr, "LOST: writer %d step %u was acknowledged\n", w, step);
            break;
          case kCorrupt:
            ++t.corrupt;
            break;
          default:
            break;
        }
      }
      for (uint32_t step : ledger_.unacked[w]) {
        const auto r = Check(c, w, step);
        if (r == kCorrupt) ++t.corrupt;
        if (r == kIntact) {
          ++t.unacked_present;
          ledger_.acked[w].insert(step);  // stored: from now on it must stay
        }
      }
      ledger_.unacked[w].clear();
      verified_[w] = next_step_[static_cast<size_t>(w)];
      auto e = c.GetEpisode(WriterEpisode(w), {10000});
      if (e.ok() && e->observation_count != ledger_.acked[w].size()) {
        ++t.count_mismatch;
        std::fprintf(stderr, "COUNT: writer %d episode holds %u steps, %zu are known stored\n", w,
                     e->observation_count, ledger_.acked[w].size());
      }
    }
    auto& d = *clients_.back();
    for (const auto& id : ledger_.deleted) {
      if (auto e = d.GetEpisode(id, {10000}); e.ok()) {
        ++t.resurrected;
        std::fprintf(stderr, "RESURRECTED: %s was deleted\n", id.c_str());
      }
    }
    auto st = d.ServerStatus(/*check_integrity=*/true, {60000});
    if (!st.ok() || st->integrity != "ok") {
      ++t.integrity_errors;
      std::fprintf(stderr, "INTEGRITY: %s\n",
                   st.ok() ? st->integrity.c_str() : st.status().ToString().c_str());
    }
    uint64_t acked = 0;
    for (const auto& [w, steps] : ledger_.acked) acked += steps.size();
    t.acked = acked;
  }

  uint64_t TakeCycleAcks() { return std::exchange(ledger_.acks_this_cycle, 0); }

 private:
  enum Found { kIntact, kMissing, kCorrupt };

  Found Check(himm::client::Client& c, int w, uint32_t step) {
    auto got = c.GetObservation(WriterEpisode(w), step, /*include_images=*/true, false, {10000});
    if (!got.ok()) {
      if (got.status().code() != Code::kNotFound) {
        std::fprintf(stderr, "READ: writer %d step %u: %s\n", w, step,
                     got.status().ToString().c_str());
      }
      return kMissing;
    }
    const Observation want = Sample(w, step);
    const Observation& o = got->observation;
    if (o.rgb.data != want.rgb.data || o.depth.data != want.depth.data ||
        o.decision_log != want.decision_log || o.pose.position != want.pose.position) {
      std::fprintf(stderr, "HALF-WRITTEN: writer %d step %u differs from what was sent\n", w, step);
      return kCorrupt;
    }
    return kIntact;
  }

  void Write(int w, std::atomic<bool>& stop) {
    auto& c = *clients_[static_cast<size_t>(w)];
    bool begun = false;
    uint32_t& step = next_step_[static_cast<size_t>(w)];
    while (!stop) {
      if (!begun) {
        begun = c.BeginEpisode(EpisodeFor(WriterEpisode(w))).ok();
        continue;
      }
      {
        std::lock_guard lock(ledger_.mu);
        ledger_.unacked[w].insert(step);
      }
      auto r = c.Ingest(Sample(w, step));
      if (r.ok()) {
        std::lock_guard lock(ledger_.mu);
        ledger_.unacked[w].erase(step);
        ledger_.acked[w].insert(step);
        ++ledger_.acks_this_cycle;
        ++step;
      } else if (r.status().code() != Code::kDeadlineExceeded &&
                 r.status().code() != Code::kUnavailable) {
        std::fprintf(stderr, "writer %d step %u: %s\n", w, step, r.status().ToString().c_str());
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    }
  }

  void Delete(std::atomic<bool>& stop) {
    auto& c = *clients_.back();
    while (!stop) {
      const std::string id = "crash-deleted-" + std::to_string(deletes_++);
      if (!c.BeginEpisode(EpisodeFor(id)).ok()) continue;
      Observation o = Sample(0, 0);
      o.episode_id = id;
      (void)c.Ingest(o);
      if (c.DeleteEpisode(id).ok()) {
        std::lock_guard lock(ledger_.mu);
        ledger_.deleted.insert(id);
      }
    }
  }

  const int writers_;
  const fs::path dir_;
  himm::wire::DdsOptions dds_;
  himm::ChildProcess server_;
  std::vector<std::unique_ptr<himm::client::Client>> clients_;
  std::vector<uint32_t> next_step_;
  std::map<int, uint32_t> verified_;  // writer -> steps below this were verified
  Ledger ledger_;
  int deletes_ = 0;
};

nlohmann::json ToJson(const Totals& t, int writers, uint32_t seed) {
  return {{"cycles", t.cycles},
          {"writers", writers},
          {"seed", seed},
          {"acknowledged_steps", t.acked},
          {"lost", t.lost},
          {"half_written", t.corrupt},
          {"resurrected_deletes", t.resurrected},
          {"count_mismatches", t.count_mismatch},
          {"integrity_errors", t.integrity_errors},
          {"restart_failures", t.restart_failures},
          {"unacknowledged_but_stored", t.unacked_present},
          {"ok", t.ok()}};
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-crash-cycles", "warn");
  CLI::App app{
      "himm-crash-cycles - kill -9 himmd at random moments under write load, restart it and "
      "check that nothing acknowledged is lost and nothing half-written is visible"};
  int cycles = 100, writers = 8, min_ms = 200, max_ms = 1500;
  uint32_t seed = 1;
  bool shared_memory = false, json_out = false;
  app.add_option("--cycles", cycles, "Kill-restart cycles")->check(CLI::Range(1, 100000));
  app.add_option("--writers", writers, "Concurrent ingesting clients")->check(CLI::Range(1, 64));
  app.add_option("--seed", seed, "Seed of the kill times");
  app.add_option("--min-ms", min_ms, "Earliest kill after the load starts");
  app.add_option("--max-ms", max_ms, "Latest kill after the load starts");
  app.add_flag("--shared-memory", shared_memory,
               "Use the shared-memory transport (default: UDP on loopback only)");
  app.add_flag("--json", json_out, "Print the totals as one JSON object on stdout");
  CLI11_PARSE(app, argc, argv);
  if (max_ms < min_ms) max_ms = min_ms;

  const fs::path dir = fs::temp_directory_path() / himm::RandomId("himm-crash-");
  fs::create_directories(dir);
  Harness h(writers, shared_memory, dir);
  if (!h.Connect() || !h.StartServer()) {
    std::fprintf(stderr, "himm-crash-cycles: himmd did not start (log: %s/himmd.log)\n",
                 dir.c_str());
    return 2;
  }
  std::mt19937 rng(seed);
  Totals totals;
  for (int cycle = 1; cycle <= cycles; ++cycle) {
    std::atomic<bool> stop{false};
    const int kill_after =
        min_ms + static_cast<int>(rng() % static_cast<uint32_t>(max_ms - min_ms + 1));
    std::thread load([&] { h.Load(stop); });
    std::this_thread::sleep_for(std::chrono::milliseconds(kill_after));
    h.Kill();
    stop = true;
    load.join();
    if (!h.StartServer()) {
      ++totals.restart_failures;
      std::fprintf(stderr, "cycle %d: himmd did not restart (log: %s/himmd.log)\n", cycle,
                   dir.c_str());
      break;
    }
    h.Verify(totals);
    totals.cycles = cycle;
    std::fprintf(
        stderr,
        "cycle %d/%d: killed after %d ms, %llu steps acknowledged (%llu in all), lost %llu, "
        "half-written %llu, integrity errors %llu\n",
        cycle, cycles, kill_after, static_cast<unsigned long long>(h.TakeCycleAcks()),
        static_cast<unsigned long long>(totals.acked), static_cast<unsigned long long>(totals.lost),
        static_cast<unsigned long long>(totals.corrupt),
        static_cast<unsigned long long>(totals.integrity_errors));
  }
  h.StopServer();
  const nlohmann::json result = ToJson(totals, writers, seed);
  if (json_out) {
    std::printf("%s\n", result.dump().c_str());
  } else {
    std::printf(
        "%d/%d cycles, %llu acknowledged steps, %llu lost, %llu half-written, "
        "%llu resurrected deletes, %llu count mismatches, %llu integrity errors: %s\n",
        totals.cycles, cycles, static_cast<unsigned long long>(totals.acked),
        static_cast<unsigned long long>(totals.lost),
        static_cast<unsigned long long>(totals.corrupt),
        static_cast<unsigned long long>(totals.resurrected),
        static_cast<unsigned long long>(totals.count_mismatch),
        static_cast<unsigned long long>(totals.integrity_errors), totals.ok() ? "ok" : "FAILED");
  }
  if (totals.ok() && totals.cycles == cycles) fs::remove_all(dir);
  return totals.ok() && totals.cycles == cycles ? 0 : 1;
}
