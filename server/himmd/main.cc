// himmd: the himm memory server. Lifecycle: configure -> serve -> drain -> close.

#include <signal.h>
#include <spdlog/spdlog.h>

#include <cerrno>
#include <ctime>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <iostream>

#include "himm/common/logging.h"
#include "himm/server/config.h"
#include "himm/server/core.h"
#include "himm/server/dds_server.h"
#include "himm/server/memory_service.h"
#include "himm/server/worker_pool.h"
#include "service_manager.h"

namespace {

// Without DDS Security anyone on the network who joins the domain may read and change the
// fleet's memory: say so at start unless himmd listens on loopback alone.
void WarnIfOpen(const himm::wire::DdsOptions& dds) {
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
int WaitForShutdown(const sigset_t& signals, const himm::server::ServiceManager& manager,
                    himm::server::MemoryService& service) {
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
himm::Result<std::pair<himm::server::ServerConfig, himm::server::ConfigSources>> Configure(
    const CommandLine& flags) {
  using namespace himm::server;  // NOLINT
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

int main(int argc, char** argv) {
  using namespace himm::server;  // NOLINT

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
  CLI11_PARSE(app, argc, argv);

  auto configured = Configure(flags);
  if (!configured.ok()) {
    std::cerr << "himmd: " << configured.status().ToString() << "\n";
    return 2;
  }
  const auto& [config, sources] = *configured;
  if (print_config) {
    std::cout << ToYaml(config, &sources);
    return 0;
  }

  // Block the shutdown signals in every thread; main waits for them with sigwait, so no
  // signal handler runs at all.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  himm::RelayLibraryOutput("himmd", config.log.level, config.log.format);
  spdlog::info("event=starting version={} db={} domain={} partition=\"{}\" workers={}", Version(),
               config.store.path, config.dds.domain, config.dds.partition, config.workers.threads);

  auto core = Core::Start(config);
  if (!core.ok()) {
    spdlog::error("event=start_failed reason=\"{}\"", core.status().ToString());
    return 1;
  }
  MemoryService& service = (*core)->service();
  WorkerPool pool(config.workers.threads, config.workers.queue_capacity);
  auto dds = DdsServer::Start(config.dds, config.limits, service, pool, config.store.path);
  if (!dds.ok()) {
    spdlog::error("event=start_failed reason=\"{}\"", dds.status().ToString());
    return 1;
  }
  WarnIfOpen(config.dds);
  auto stats = (*core)->store().Stats();
  spdlog::info("event=serving episodes={} observations={} schema_version={}",
               stats.ok() ? stats->episodes : 0, stats.ok() ? stats->observations : 0,
               stats.ok() ? stats->schema_version : 0);
  const ServiceManager manager;
  manager.Ready("serving " + config.store.path + " on DDS domain " +
                std::to_string(config.dds.domain));

  const int sig = WaitForShutdown(signals, manager, service);
  spdlog::info("event=draining signal={}", sig == SIGINT ? "SIGINT" : "SIGTERM");
  manager.Stopping("draining requests");
  (*dds)->StopAccepting();
  const size_t dropped = pool.Drain(std::chrono::milliseconds(config.workers.drain_timeout_ms));
  if (dropped > 0) {
    spdlog::warn("event=drain_timeout dropped_requests={} (their clients retry)", dropped);
  }
  (*dds)->Close();
  const auto closed = (*core)->Stop();
  if (!closed.ok()) {
    spdlog::error("event=close_failed reason=\"{}\"", closed.ToString());
    return 1;
  }
  spdlog::info("event=stopped");
  return 0;
}
