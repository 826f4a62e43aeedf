// himmctl rules delete: delete a rule.

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

class RulesDeleteCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("delete", "Delete a rule");
    app->add_option("RULE", rule_id_, "Rule id")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto deleted = (*client)->DeleteRule(rule_id_, ctx.Call());
    if (!deleted.ok()) return ctx.Fail(deleted.status());
    if (!*deleted) return ctx.Fail(Status::NotFound("unknown rule '" + rule_id_ + "'"));
    return ctx.Print({{"deleted", rule_id_}}, "deleted " + rule_id_ + "\n");
  }

 private:
  std::string rule_id_;
};

}  // namespace

std::unique_ptr<Command> MakeRulesDeleteCommand() { return std::make_unique<RulesDeleteCommand>(); }

}  // namespace himm::ctl
