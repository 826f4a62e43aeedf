// himmctl backup PATH: an online backup of himmd's database into PATH on himmd's host.

#include <algorithm>
#include <sstream>

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

// A backup copies the whole database; give it more than a call's usual deadline.
constexpr int kBackupTimeoutMs = 30 * 60 * 1000;

class BackupCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "backup",
        "Copy the database while robots write (SQLite online backup) into PATH on himmd's "
        "host: absolute, ending in .db, not existing. Restore by starting himmd on the copy "
        "(docs/operations.md)");
    app->add_option("path", path_, "Where himmd writes the copy")->required();
    return app;
  }

  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    client::CallOptions call = ctx.Call();
    call.timeout_ms = std::max(call.timeout_ms, kBackupTimeoutMs);
    auto r = (*client)->BackupDatabase(path_, call);
    if (!r.ok()) return ctx.Fail(r.status());
    std::ostringstream text;
    text << "backed up to " << r->path << ": " << FormatBytes(r->bytes) << ", " << r->episodes
         << " episodes, " << r->observations << " observations, integrity " << r->integrity << ", "
         << r->seconds << " s\n";
    return ctx.Print({{"path", r->path},
                      {"bytes", r->bytes},
                      {"episodes", r->episodes},
                      {"observations", r->observations},
                      {"seconds", r->seconds},
                      {"integrity", r->integrity}},
                     text.str());
  }

 private:
  std::string path_;
};

}  // namespace

std::unique_ptr<Command> MakeBackupCommand() { return std::make_unique<BackupCommand>(); }

}  // namespace himm::ctl
