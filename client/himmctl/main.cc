// himmctl: the himm admin CLI. Talks to himmd over DDS.

#include <algorithm>
#include <iostream>
#include <string>
#include <vector>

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
                 "himmd's IP:PORT)")
      ->allow_extra_args(false);  // one value a flag: `--peer A statu` is no second peer
  app.add_option("--interface", global.interfaces,
                 "Network interface address to use (repeatable; default all)")
      ->allow_extra_args(false);
  app.add_option("--transport", global.transport,
                 "udp (default), or tcp to connect to a himmd listening on TCP (--peer IP:PORT)")
      ->check(CLI::IsMember({"udp", "tcp"}));
  app.add_option("--discovery-server", global.discovery_servers,
                 "Discover through this Fast DDS Discovery Server, IP:PORT, repeatable in id "
                 "order (default $ROS_DISCOVERY_SERVER)")
      ->allow_extra_args(false);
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
  commands.push_back(MakeImportBagCommand());
  commands.push_back(MakeRulesExtractionCommand());
  commands.push_back(MakeRulesQueryCommand());
  commands.push_back(MakeRulesDeleteCommand());
  commands.push_back(MakeRulesValidateCommand());
  commands.push_back(MakeRulesExportCommand());
  commands.push_back(MakeRulesImportCommand());
  commands.push_back(MakeWatchCommand());
  return commands;
}

// Edits (insertions, deletions, substitutions) from `a` to `b`.
size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// For a command line that names no command CLI11 knows (`himmctl statu`, `episodes lst`):
// the word where a command was expected and the nearest command of that level. Empty when
// the line has no such word (a command is simply missing).
std::string UnknownCommandMessage(const CLI::App& app) {
  const CLI::App* level = &app;
  std::string path = "himmctl";
  for (;;) {
    const auto parsed = level->get_subcommands();
    if (parsed.empty()) break;
    level = parsed.front();
    path += " " + level->get_name();
  }
  // Unmatched words fall through to the top level (fallthrough()), whatever level missed.
  const std::vector<std::string> left = app.remaining(/*recurse=*/true);
  const auto word = std::find_if(left.begin(), left.end(),
                                 [](const std::string& w) { return !w.empty() && w[0] != '-'; });
  if (word == left.end()) return {};
  std::string nearest, names;
  size_t best = 4;  // more edits than this is no suggestion
  for (const CLI::App* sub : level->get_subcommands({})) {
    const std::string& name = sub->get_name();
    names += (names.empty() ? "" : ", ") + name;
    const size_t d = name.rfind(*word, 0) == 0 ? 0 : EditDistance(*word, name);
    if (d < best) {
      best = d;
      nearest = name;
    }
  }
  std::string message = "unknown command '" + *word + "' for " + path;
  if (!nearest.empty()) message += "; did you mean '" + nearest + "'?";
  return message + " (commands: " + names + ")";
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
    if (const std::string unknown = UnknownCommandMessage(app);
        !unknown.empty() && e.get_exit_code() != 0) {
      std::cerr << "himmctl: " << unknown << "\n";
      return kExitUsage;
    }
    const int rc = app.exit(e);
    return rc == 0 ? kExitOk : kExitUsage;
  }
  Context ctx(global);
  for (auto& [sub, cmd] : registered) {
    if (!sub->parsed()) continue;
    const int rc = cmd->Run(ctx);
    ctx.WarnIfSeveralServers();
    return rc;
  }
  std::cerr << app.help();
  return kExitUsage;
}
