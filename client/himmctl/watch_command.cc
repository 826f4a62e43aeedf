// himmctl watch: himmd's change events as they happen — episodes begun, ended and deleted,
// rules added and deleted — starting with the recent ones himmd still holds. One line per
// event; with --json one JSON object per line (JSON Lines). Ends on Ctrl-C or SIGTERM
// (exit 0), after --count events, or after --for seconds.

#include <csignal>

#include <chrono>
#include <iostream>
#include <sstream>

#include "himm/common/mutex.h"

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

nlohmann::json EventJson(const MemoryEvent& e) {
  return {{"sequence", e.sequence},
          {"server_start_ns", e.server_start_ns},
          {"stamp_ns", e.stamp_ns},
          {"kind", ToString(e.kind)},
          {"episode_id", e.episode_id},
          {"environment_id", e.environment_id},
          {"robot_id", e.robot_id},
          {"rule_ids", e.rule_ids},
          {"count", e.count}};
}

std::string EventText(const MemoryEvent& e) {
  std::ostringstream t;
  t << FormatUtc(e.stamp_ns) << "  #" << e.sequence << "  " << ToString(e.kind);
  switch (e.kind) {
    case EventKind::kEpisodeBegun:
    case EventKind::kEpisodeEnded:
      t << "  " << e.episode_id;
      break;
    case EventKind::kEpisodeDeleted:
      t << "  " << e.episode_id << " (" << e.count << " observations)";
      break;
    case EventKind::kRulesAdded:
      t << "  " << e.count << (e.episode_id.empty() ? " imported" : " from " + e.episode_id);
      for (size_t i = 0; i < e.rule_ids.size(); ++i) t << (i == 0 ? ": " : ", ") << e.rule_ids[i];
      if (e.rule_ids.size() < e.count && !e.rule_ids.empty()) t << ", ...";
      break;
    case EventKind::kRuleDeleted:
      t << "  " << (e.rule_ids.empty() ? "" : e.rule_ids.front());
      break;
  }
  if (!e.robot_id.empty()) t << "  robot " << e.robot_id;
  if (!e.environment_id.empty()) t << "  environment " << e.environment_id;
  return t.str();
}

class WatchCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "watch",
        "Print himmd's change events live (episodes begun, ended, deleted; rules added, "
        "deleted), the recent ones first; Ctrl-C ends");
    app->add_option("--count", count_, "End after this many events")->check(CLI::PositiveNumber);
    app->add_option("--for", seconds_, "End after this many seconds")->check(CLI::PositiveNumber);
    return app;
  }

  int Run(Context& ctx) override {
    StopSignals stop;

    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    Mutex mu;
    uint64_t seen HIMM_GUARDED_BY(mu) = 0;
    const bool json = ctx.json();
    auto watch = (*client)->WatchEvents([&](const MemoryEvent& e) {
      MutexLock lock(mu);
      if (count_ > 0 && seen >= count_) return;
      ++seen;
      if (json) {
        std::cout << DumpJson(EventJson(e)) << std::endl;
      } else {
        std::cout << EventText(e) << std::endl;
      }
    });
    if (!watch.ok()) return ctx.Fail(watch.status());
    if (!json) std::cerr << "himmctl: watching himmd's change events; Ctrl-C ends\n";

    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds_);
    while (true) {
      if (stop.Came(100)) break;
      {
        MutexLock lock(mu);
        if (count_ > 0 && seen >= count_) break;
      }
      if (seconds_ > 0 && std::chrono::steady_clock::now() >= until) break;
    }
    const uint64_t unreadable = (*watch)->unreadable();
    watch->reset();  // no callback runs past here
    if (unreadable > 0) {
      std::cerr << "himmctl: " << unreadable << " change event samples could not be read\n";
    }
    return kExitOk;
  }

 private:
  uint64_t count_ = 0;
  double seconds_ = 0;
};

}  // namespace

std::unique_ptr<Command> MakeWatchCommand() { return std::make_unique<WatchCommand>(); }

}  // namespace himm::ctl
