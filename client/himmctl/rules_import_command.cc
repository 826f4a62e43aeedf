// himmctl rules import: store the rules of an export through the action
// /himm/import_rule_set, in batches with a progress bar; near-duplicates merge into stored
// rules; Ctrl-C stops before the next batch.

#include <cstdio>

#include "action_progress.h"
#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

class RulesImportCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "import", "Store the rules of an export; near-duplicates merge into stored rules");
    app->add_option("FILE", file_, "A file written by rules export")->required();
    app->add_flag("--no-progress", no_progress_, "No progress bar");
    return app;
  }
  int Run(Context& ctx) override {
    StopSignals stop;  // Ctrl-C cancels the import instead of ending himmctl
    auto bytes = ReadFileBytes(file_);
    if (!bytes.ok()) return ctx.Fail(bytes.status());
    json j;
    try {
      j = json::parse(bytes->begin(), bytes->end());
    } catch (const json::exception& e) {
      return ctx.Fail(Status::InvalidArgument(file_ + " is not JSON: " + e.what()));
    }
    if (!j.is_object() || j.value("format", "") != "himm-rules" || !j.contains("rules")) {
      return ctx.Fail(Status::InvalidArgument(file_ + " is not a himm rules export"));
    }
    std::vector<Rule> rules;
    for (size_t i = 0; i < j["rules"].size(); ++i) {
      auto r = RuleFromJson(j["rules"][i], i);
      if (!r.ok()) return ctx.Fail(r.status().WithContext(file_));
      rules.push_back(std::move(r).value());
    }
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    // Through the action /himm/import_rule_set: the bar follows its feedback, one step per
    // batch, and Ctrl-C stops before the next batch.
    ActionProgress<ImportProgress> progress(stop, "rules", !no_progress_ && !ctx.json(),
                                            "the rules stored so far stay");
    auto r = (*client)->ImportRuleSet(rules, progress.Control(), ctx.Call());
    progress.Finish();
    if (!r.ok()) return ctx.Fail(r.status());
    const int rc = ctx.Print(
        {{"added", r->added}, {"merged", r->merged}, {"done", r->done}, {"canceled", r->canceled}},
        std::to_string(r->added) + " rules added, " + std::to_string(r->merged) +
            " merged into stored rules" +
            (r->canceled ? "; canceled after " + std::to_string(r->done) + " of " +
                               std::to_string(rules.size())
                         : std::string()) +
            "\n");
    return r->canceled ? kExitCanceled : rc;
  }

 private:
  std::string file_;
  bool no_progress_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeRulesImportCommand() { return std::make_unique<RulesImportCommand>(); }

}  // namespace himm::ctl
