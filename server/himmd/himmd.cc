#include "himmd.h"

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cerrno>
#include <ctime>
#include <iostream>

#include "himm/common/logging.h"
#include "himm/server/memory_service.h"

namespace himm::server {
namespace {

// Without DDS Security anyone on the network who joins the domain may read and change the
// fleet's memory: say so at start unless himmd listens on loopback alone.
void WarnIfOpen(const wire::DdsOptions& dds) {
  if (dds.security.enable) {
    spdlog::info("event=security_on keystore={} enclave={} strategy={}", dds.security.keystore,
                 dds.security.enclave, dds.security.strategy);
    return;
  }
  const bool loopback_only =
      !dds.interfaces.empty() &&
      std::all_of(dds.interfaces.begin(), dds.interfaces.end(),
                  [](const std::string& a) { return a.rfind("127.", 0) == 0; });
  if (!loopback_only) {
    spdlog::warn(
        "event=security_off reachable=network: any participant on DDS domain {} can read and "
        "change every episode; turn on security (docs/security.md) or set dds.interfaces to "
        "127.0.0.1",
        dds.domain);
  }
}

// The serving loop: waits for SIGINT or SIGTERM and returns it. Under a systemd watchdog it
// wakes every ping interval and pings only when the service still answers a ServerStatus
// (the read path, the store): a wedged himmd stops pinging and systemd restarts it.
int WaitForShutdown(const sigset_t& signals, const ServiceManager& manager,
                    MemoryService& service) {
  const auto interval = manager.ping_interval();
  if (!interval) {
    int sig = 0;
    sigwait(&signals, &sig);
    return sig;
  }
  timespec wait{};
  wait.tv_sec = static_cast<time_t>(interval->count() / 1000);
  wait.tv_nsec = static_cast<decltype(wait.tv_nsec)>(interval->count() % 1000 * 1000000);
  for (;;) {
    const int sig = sigtimedwait(&signals, nullptr, &wait);
    if (sig > 0) return sig;
    if (errno != EAGAIN) continue;  // EINTR
    if (auto st = service.ServerStatus(false); st.ok()) {
      manager.Ping();
    } else {
      spdlog::warn("event=watchdog_skipped reason=\"{}\"", st.status().ToString());
    }
  }
}

// What the command line says of the configuration.
struct CommandLine {
  std::string config_file;
  std::string db_path;
  int domain = -1;
  std::string partition;
  std::vector<std::string> overrides;
};

// The configuration and where each value came from: the defaults (the ROS_* environment
// among them), then the file's keys, then the flags.
Result<std::pair<ServerConfig, ConfigSources>> FromCommandLine(const CommandLine& flags) {
  HIMM_ASSIGN_OR_RETURN(ConfigSources sources, EnvironmentSources());
  ServerConfig config;
  if (!flags.config_file.empty()) {
    HIMM_ASSIGN_OR_RETURN(config, LoadConfigFile(flags.config_file, std::move(config), &sources));
  }
  for (const auto& o : flags.overrides) HIMM_RETURN_IF_ERROR(ApplyOverride(config, o, &sources));
  if (!flags.db_path.empty()) {
    config.store.path = flags.db_path;
    sources["store.path"] = "flag --db";
  }
  if (flags.domain >= 0) {
    config.dds.domain = flags.domain;
    sources["dds.domain"] = "flag --domain";
  }
  if (!flags.partition.empty()) {
    config.dds.partition = flags.partition;
    sources["dds.partition"] = "flag --partition";
  }
  return std::pair{std::move(config), std::move(sources)};
}

}  // namespace

Himmd::Himmd() = default;
Himmd::~Himmd() = default;

std::optional<int> Himmd::Configure(int argc, char** argv) {
  CLI::App app{
      "himmd - the himm long-term memory server for robot fleets.\n"
      "Stores episodes of posed RGB-D observations in SQLite and serves them over DDS."};
  CommandLine flags;
  bool print_config = false;
  app.add_option("-c,--config", flags.config_file,
                 "YAML configuration file (see deploy/himmd.example.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("--db", flags.db_path, "SQLite database file (store.path; default himm.db)");
  app.add_option("--domain", flags.domain,
                 "DDS domain (dds.domain; default $ROS_DOMAIN_ID, else 0)")
      ->check(CLI::Range(0, 232));
  app.add_option("--partition", flags.partition, "DDS partition (dds.partition; default none)");
  app.add_option("--set", flags.overrides,
                 "Override one setting: section.field=value (repeatable)");
  app.add_flag("--print-config", print_config,
               "Print the effective configuration, each value with where it came from (default, "
               "environment, file, flag), and exit");
  app.set_version_flag("--version", std::string(Version()));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  auto configured = FromCommandLine(flags);
  if (!configured.ok()) {
    std::cerr << "himmd: " << configured.status().ToString() << "\n";
    return 2;
  }
  std::tie(config_, sources_) = std::move(*configured);
  if (print_config) {
    std::cout << ToYaml(config_, &sources_);
    return 0;
  }
  return std::nullopt;
}

Status Himmd::Activate() {
  // Block the shutdown signals in every thread (before any starts); Run waits for them with
  // sigwait, so no signal handler runs at all.
  sigemptyset(&signals_);
  sigaddset(&signals_, SIGINT);
  sigaddset(&signals_, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals_, nullptr);
  RelayLibraryOutput("himmd", config_.log.level, config_.log.format);
  spdlog::info("event=starting version={} db={} domain={} partition=\"{}\" workers={}", Version(),
               config_.store.path, config_.dds.domain, config_.dds.partition,
               config_.workers.threads);
  auto failed = [](const Status& st) {
    spdlog::error("event=start_failed reason=\"{}\"", st.ToString());
    return st;
  };
  auto core = Core::Start(config_);
  if (!core.ok()) return failed(core.status());
  core_ = std::move(*core);
  pool_ = std::make_unique<WorkerPool>(config_.workers.threads, config_.workers.queue_capacity);
  auto dds = DdsServer::Start(config_.dds, config_.limits, core_->service(), *pool_,
                              config_.store.path, SystemClock(), config_.views);
  if (!dds.ok()) return failed(dds.status());
  dds_ = std::move(*dds);
  WarnIfOpen(config_.dds);
  auto stats = core_->store().Stats();
  spdlog::info("event=serving episodes={} observations={} schema_version={}",
               stats.ok() ? stats->episodes : 0, stats.ok() ? stats->observations : 0,
               stats.ok() ? stats->schema_version : 0);
  manager_.Ready("serving " + config_.store.path + " on DDS domain " +
                 std::to_string(config_.dds.domain));
  return Status::Ok();
}

int Himmd::Run() { return WaitForShutdown(signals_, manager_, core_->service()); }

int Himmd::Shutdown(int signal) {
  spdlog::info("event=draining signal={}", signal == SIGINT ? "SIGINT" : "SIGTERM");
  manager_.Stopping("draining requests");
  dds_->StopAccepting();
  const size_t dropped = pool_->Drain(std::chrono::milliseconds(config_.workers.drain_timeout_ms));
  if (dropped > 0) {
    spdlog::warn("event=drain_timeout dropped_requests={} (their clients retry)", dropped);
  }
  dds_->Close();
  const auto closed = core_->Stop();
  if (!closed.ok()) {
    spdlog::error("event=close_failed reason=\"{}\"", closed.ToString());
    return 1;
  }
  spdlog::info("event=stopped");
  return 0;
}

}  // namespace himm::server
