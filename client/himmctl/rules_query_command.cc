// himmctl rules query: the rules for a question, and the system-prompt block of them.

#include <cstdio>
#include <sstream>

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

class RulesQueryCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "query", "The rules for a question, and the system-prompt block of them");
    app->add_option("QUESTION", query_.question, "The question or instruction")->required();
    app->add_option("-k", query_.k, "How many rules")
        ->capture_default_str()
        ->check(CLI::Range(1, 100));
    app->add_option("--category", query_.category, "Only rules of this category");
    app->add_flag("--prompt", prompt_only_, "Print only the system-prompt block");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    query_.inspect_only = true;  // an operator's look: no rule counts as retrieved
    auto r = (*client)->QueryRules(query_, ctx.Call());
    if (!r.ok()) return ctx.Fail(r.status());
    json rules = json::array();
    std::ostringstream t;
    for (const ScoredRule& s : r->rules) {
      json j = RuleJson(s.rule);
      j["similarity"] = s.similarity;
      rules.push_back(j);
      char sim[32];
      std::snprintf(sim, sizeof sim, "%.2f  ", s.similarity);
      t << sim << RuleLine(s.rule);
    }
    if (prompt_only_ && !ctx.json()) {
      std::fputs(r->prompt.c_str(), stdout);
      return kExitOk;
    }
    t << "\n" << r->prompt;
    return ctx.Print({{"rules", rules}, {"prompt", r->prompt}}, t.str());
  }

 private:
  RuleQuery query_;
  bool prompt_only_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeRulesQueryCommand() { return std::make_unique<RulesQueryCommand>(); }

}  // namespace himm::ctl
