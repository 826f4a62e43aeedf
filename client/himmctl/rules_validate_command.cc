// himmctl rules validate: cross-validate the stored place rules across the houses they were
// learned in (leave one house out), and with --drop delete the ones that did not transfer.

#include "command.h"
#include "format.h"
#include "himm/client/rule_validation.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

class RulesValidateCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "validate",
        "Cross-validate the rules that say where things are across the houses they were "
        "learned in, one house left out at a time; --drop deletes those that did not hold");
    app->add_option("--key", options_.keys,
                    "Validate rules keyed to this (repeatable; default select_frontier)");
    app->add_option("--min-precision", options_.min_precision,
                    "Least share of the left-out houses where a rule must hold (default 0.5)")
        ->check(CLI::Range(0.0, 1.0));
    app->add_flag("--drop", drop_, "Delete the rules that did not hold");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto verdicts = client::CrossValidateStoredRules(**client, options_, ctx.Call());
    if (!verdicts.ok()) return ctx.Fail(verdicts.status());
    json j = json::array();
    std::string t;
    uint32_t kept = 0, dropped = 0, untested = 0;
    for (const client::RuleVerdict& v : *verdicts) {
      if (!v.validated) {
        ++untested;
        continue;
      }
      bool deleted = false;
      if (!v.kept && drop_) {
        auto d = (*client)->DeleteRule(v.rule.rule_id, ctx.Call());
        if (!d.ok()) return ctx.Fail(d.status());
        deleted = *d;
      }
      (v.kept ? kept : dropped) += 1;
      json r = RuleJson(v.rule);
      r["houses"] = v.houses;
      r["looked"] = v.looked;
      r["tested"] = v.tested;
      r["confirmed"] = v.confirmed;
      r["kept"] = v.kept;
      r["deleted"] = deleted;
      r["reason"] = v.reason;
      j.push_back(std::move(r));
      t += RuleLine(v.rule) + "    " + v.reason + (deleted ? " (deleted)" : "") + "\n";
    }
    t += std::to_string(kept + dropped) + " rules validated: " + std::to_string(kept) + " kept, " +
         std::to_string(dropped) + " dropped" +
         (drop_ ? " and deleted" : " (--drop deletes them)") + "; " + std::to_string(untested) +
         " other rules kept untested\n";
    return ctx.Print(j, t);
  }

 private:
  client::RuleValidationOptions options_;
  bool drop_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeRulesValidateCommand() {
  return std::make_unique<RulesValidateCommand>();
}

}  // namespace himm::ctl
