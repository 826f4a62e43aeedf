// himmctl rules import: store the rules of an export; near-duplicates merge into stored
// rules.

#include <cstdio>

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
    return app;
  }
  int Run(Context& ctx) override {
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
    auto added = (*client)->ImportRules(rules, ctx.Call());
    if (!added.ok()) return ctx.Fail(added.status());
    const size_t merged = rules.size() - *added;
    return ctx.Print({{"added", *added}, {"merged", merged}},
                     std::to_string(*added) + " rules added, " + std::to_string(merged) +
                         " merged into stored rules\n");
  }

 private:
  std::string file_;
};

}  // namespace

std::unique_ptr<Command> MakeRulesImportCommand() { return std::make_unique<RulesImportCommand>(); }

}  // namespace himm::ctl
