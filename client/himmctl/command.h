#pragma once

// The himmctl command interface: every command lives in its own file, registers its
// options on a CLI11 (sub)app and runs against a Context.

#include <CLI/CLI.hpp>
#include <csignal>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "himm/client/client.h"
#include "himm/common/status.h"

namespace himm::ctl {

// Exit codes, also listed in `himmctl --help`.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailed = 1,       // the server refused or the operation failed
  kExitUsage = 2,        // bad command line
  kExitUnavailable = 3,  // no server answered in time
  kExitNotFound = 4,     // the episode or step does not exist
  kExitInvalid = 5,      // the server rejected the input as invalid
  kExitDenied = 6,       // this identity may not do that (DDS Security)
  kExitCanceled = 130,   // Ctrl-C (or SIGTERM) canceled a long operation; what finished stays
};

// SIGINT and SIGTERM held for the command to take when it asks, instead of ending himmctl:
// make it before the client (the DDS threads inherit the mask, so the signals come here).
class StopSignals {
 public:
  StopSignals();
  // Whether one came, waiting up to `wait_ms` for it.
  bool Came(int wait_ms = 0);

 private:
  sigset_t set_;
};

int ExitCodeFor(const Status& status);

struct GlobalOptions {
  int domain = wire::DdsOptions::DefaultDomain();
  std::string partition;
  int timeout_ms = 5000;
  bool json = false;
  std::vector<std::string> peers;
  std::vector<std::string> interfaces;
  std::string transport = "udp";
  std::vector<std::string> discovery_servers = wire::DdsOptions::DiscoveryServersFromEnvironment();
  // Link tuning for UDP over lossy, rate-limited links (docs/operations.md).
  uint32_t udp_max_message_bytes = wire::DdsOptions().udp_max_message_bytes;
  uint64_t max_bytes_per_second = 0;
  // DDS Security: defaults from ROS_SECURITY_ENABLE, _KEYSTORE, _ENCLAVE and _STRATEGY.
  wire::SecurityOptions security = wire::SecurityOptions::FromEnvironment();
};

// What a command runs with: the global options, a lazily connected client, and output.
class Context {
 public:
  explicit Context(GlobalOptions options) : options_(std::move(options)) {}

  const GlobalOptions& options() const { return options_; }
  bool json() const { return options_.json; }
  // Connects and waits for the server (up to the timeout) on first use.
  Result<client::Client*> Client();
  client::CallOptions Call() const { return {options_.timeout_ms}; }

  // Prints `j` (with --json) or `text`, and returns kExitOk.
  int Print(const nlohmann::json& j, const std::string& text) const;
  // Prints the error to stderr (a JSON object on stdout with --json) and returns its exit code.
  int Fail(const Status& status) const;
  // The himmd that answered or were seen, when more than one: a warning on stderr naming
  // them (each keeps its own memory, so what one command saw another may not).
  void WarnIfSeveralServers() const;

 private:
  GlobalOptions options_;
  std::unique_ptr<client::Client> client_;
};

class Command {
 public:
  virtual ~Command() = default;
  // Where the command goes: "" for top level, or a group ("episodes", "observations").
  virtual std::string group() const { return ""; }
  // Adds the subcommand and its options to `parent`; returns it.
  virtual CLI::App* Register(CLI::App& parent) = 0;
  virtual int Run(Context& ctx) = 0;
};

std::unique_ptr<Command> MakeStatusCommand();
std::unique_ptr<Command> MakeBackupCommand();
std::unique_ptr<Command> MakeEpisodesListCommand();
std::unique_ptr<Command> MakeEpisodesShowCommand();
std::unique_ptr<Command> MakeEpisodesDeleteCommand();
std::unique_ptr<Command> MakeObservationsShowCommand();
std::unique_ptr<Command> MakeIngestCommand();
std::unique_ptr<Command> MakeExportCommand();
std::unique_ptr<Command> MakeMapShowCommand();
std::unique_ptr<Command> MakeMapRenderCommand();
std::unique_ptr<Command> MakeQueryCommand();
std::unique_ptr<Command> MakeDecomposeCommand();
std::unique_ptr<Command> MakeRecallCommand();
std::unique_ptr<Command> MakeFrontiersPruneCommand();
std::unique_ptr<Command> MakeRulesExtractCommand();
std::unique_ptr<Command> MakeRulesListCommand();
std::unique_ptr<Command> MakeRulesShowCommand();
std::unique_ptr<Command> MakeImportBagCommand();
std::unique_ptr<Command> MakeRulesExtractionCommand();
std::unique_ptr<Command> MakeRulesQueryCommand();
std::unique_ptr<Command> MakeRulesDeleteCommand();
std::unique_ptr<Command> MakeRulesValidateCommand();
std::unique_ptr<Command> MakeRulesExportCommand();
std::unique_ptr<Command> MakeRulesImportCommand();
std::unique_ptr<Command> MakeWatchCommand();
std::unique_ptr<Command> MakeObjectsListCommand();
std::unique_ptr<Command> MakeObjectsShowCommand();

}  // namespace himm::ctl
