// himmctl rules show: show one rule with its provenance.

#include <sstream>

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

class RulesShowCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("show", "Show one rule with its provenance");
    app->add_option("RULE", rule_id_, "Rule id")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto rule = (*client)->GetRule(rule_id_, ctx.Call());
    if (!rule.ok()) return ctx.Fail(rule.status());
    const Rule& r = *rule;
    std::ostringstream t;
    t << RuleLine(r) << "question  " << r.question << "\n";
    for (const auto& s : r.sources) {
      t << "source    " << s.episode_id << " steps";
      for (uint32_t step : s.steps) t << " " << step;
      t << "\n";
    }
    return ctx.Print(RuleJson(r), t.str());
  }

 private:
  std::string rule_id_;
};

}  // namespace

std::unique_ptr<Command> MakeRulesShowCommand() { return std::make_unique<RulesShowCommand>(); }

}  // namespace himm::ctl
