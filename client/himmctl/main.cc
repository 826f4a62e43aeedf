// himmctl: the himm admin CLI. Talks to himmd over DDS.

#include <iostream>

#include "command.h"
#include "himm/common/logging.h"

namespace {

using namespace himm::ctl;  // NOLINT

// The options every command takes, into `global`.
void AddGlobalOptions(CLI::App& app, GlobalOptions& global) {
  app.add_option("--domain", global.domain, "DDS domain (default $ROS_DOMAIN_ID, else 0)")
      ->check(CLI::Range(0, 232));
  app.add_option("--partition", global.partition, "DDS partition of the server (default none)");
  app.add_option("--peer", global.peers,
                 "Unicast discovery peer, IP or IP:PORT (repeatable; with --transport tcp, "
                 "himmd's IP:PORT)");
  app.add_option("--interface", global.interfaces,
                 "Network interface address to use (repeatable; default all)");
  app.add_option("--transport", global.transport,
                 "udp (default), or tcp to connect to a himmd listening on TCP (--peer IP:PORT)")
      ->check(CLI::IsMember({"udp", "tcp"}));
  app.add_option("--discovery-server", global.discovery_servers,
                 "Discover through this Fast DDS Discovery Server, IP:PORT, repeatable in id "
                 "order (default $ROS_DISCOVERY_SERVER)");
  app.add_option("--udp-max-message-bytes", global.udp_max_message_bytes,
                 "Largest UDP datagram to send; 1400 on lossy links (default 65500)")
      ->check(CLI::Range(1000, 65500));
  app.add_option("--max-bytes-per-second", global.max_bytes_per_second,
                 "Send at most this many bytes per second; below the link's rate on slow UDP "
                 "links (default 0: no limit)");
  app.add_option("--timeout", global.timeout_ms, "Per-call deadline in ms (default 5000)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--secure", global.security.enable,
               "Use DDS Security with --keystore and --enclave (default $ROS_SECURITY_ENABLE)");
  app.add_option("--keystore", global.security.keystore,
                 "Security keystore directory (default $ROS_SECURITY_KEYSTORE)");
  app.add_option("--enclave", global.security.enclave,
                 "This identity's enclave, e.g. /himm/admins/ops (default $ROS_SECURITY_ENCLAVE)");
  app.add_flag("--json", global.json, "Print machine-readable JSON on stdout");
  app.set_version_flag("--version", HIMM_VERSION);
}

// Every command, each registered under its group's subcommand (or at the top level);
// returns the CLI11 app each one got.
std::vector<std::pair<CLI::App*, Command*>> RegisterCommands(
    CLI::App& app, const std::vector<std::unique_ptr<Command>>& commands) {
  auto* episodes = app.add_subcommand("episodes", "List, show and delete episodes");
  auto* observations = app.add_subcommand("observations", "Show observation steps");
  auto* map = app.add_subcommand("map", "Show and render episodes' occupancy maps");
  auto* frontiers = app.add_subcommand("frontiers", "Prune an episode's frontiers with recall");
  frontiers->require_subcommand(1);
  auto* rules = app.add_subcommand("rules", "Extract, query and manage semantic-memory rules");
  rules->require_subcommand(1);
  auto* objects =
      app.add_subcommand("objects", "Object instances: their states, sightings and absences");
  objects->require_subcommand(1);
  map->require_subcommand(1);
  episodes->require_subcommand(1);
  observations->require_subcommand(1);
  std::vector<std::pair<CLI::App*, Command*>> registered;
  for (auto& c : commands) {
    CLI::App* parent = &app;
    if (c->group() == "episodes") parent = episodes;
    if (c->group() == "observations") parent = observations;
    if (c->group() == "map") parent = map;
    if (c->group() == "frontiers") parent = frontiers;
    if (c->group() == "rules") parent = rules;
    if (c->group() == "objects") parent = objects;
    registered.emplace_back(c->Register(*parent), c.get());
  }
  return registered;
}

std::vector<std::unique_ptr<Command>> AllCommands() {
  std::vector<std::unique_ptr<Command>> commands;
  commands.push_back(MakeStatusCommand());
  commands.push_back(MakeBackupCommand());
  commands.push_back(MakeEpisodesListCommand());
  commands.push_back(MakeEpisodesShowCommand());
  commands.push_back(MakeEpisodesDeleteCommand());
  commands.push_back(MakeObservationsShowCommand());
  commands.push_back(MakeIngestCommand());
  commands.push_back(MakeExportCommand());
  commands.push_back(MakeMapShowCommand());
  commands.push_back(MakeMapRenderCommand());
  commands.push_back(MakeQueryCommand());
  commands.push_back(MakeDecomposeCommand());
  commands.push_back(MakeRecallCommand());
  commands.push_back(MakeFrontiersPruneCommand());
  commands.push_back(MakeRulesExtractCommand());
  commands.push_back(MakeRulesListCommand());
  commands.push_back(MakeObjectsListCommand());
  commands.push_back(MakeObjectsShowCommand());
  commands.push_back(MakeRulesShowCommand());
  commands.push_back(MakeRulesQueryCommand());
  commands.push_back(MakeRulesDeleteCommand());
  commands.push_back(MakeRulesValidateCommand());
  commands.push_back(MakeRulesExportCommand());
  commands.push_back(MakeRulesImportCommand());
  commands.push_back(MakeWatchCommand());
  return commands;
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himmctl", "warn");

  CLI::App app{"himmctl - inspect and manage the episodes stored by himmd (over DDS)."};
  app.require_subcommand(1);
  // Global options are also accepted after the command: `himmctl status --json`.
  app.fallthrough();
  app.footer(
      "Exit codes: 0 ok, 1 failed, 2 usage error, 3 no server answered in time,\n"
      "            4 not found, 5 input rejected as invalid, 6 permission denied,\n"
      "            130 canceled by Ctrl-C (what finished stays).");
  GlobalOptions global;
  AddGlobalOptions(app, global);
  const std::vector<std::unique_ptr<Command>> commands = AllCommands();
  const auto registered = RegisterCommands(app, commands);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitUsage;
  }
  Context ctx(global);
  for (auto& [sub, cmd] : registered) {
    if (sub->parsed()) return cmd->Run(ctx);
  }
  std::cerr << app.help();
  return kExitUsage;
}
