// himmctl rules list: list the stored rules.

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

class RulesListCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("list", "List the stored rules");
    app->add_option("--category", category_, "Only rules of this question category");
    app->add_option("--key", key_, "Only rules keyed to this variable or function of P");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto rules = (*client)->ListRules(category_, key_, ctx.Call());
    if (!rules.ok()) return ctx.Fail(rules.status());
    json j = json::array();
    std::string t;
    for (const Rule& r : *rules) {
      j.push_back(RuleJson(r));
      t += RuleLine(r);
    }
    return ctx.Print(j, t + std::to_string(rules->size()) + " rules\n");
  }

 private:
  std::string category_, key_;
};

}  // namespace

std::unique_ptr<Command> MakeRulesListCommand() { return std::make_unique<RulesListCommand>(); }

}  // namespace himm::ctl
