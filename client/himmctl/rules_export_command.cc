// himmctl rules export: write every rule to a JSON file.

#include <cstdio>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

class RulesExportCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("export", "Write every rule to a JSON file");
    app->add_option("FILE", file_, "Output file")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto rules = (*client)->ListRules("", "", ctx.Call());
    if (!rules.ok()) return ctx.Fail(rules.status());
    json j = {{"format", "himm-rules"}, {"version", 1}, {"rules", json::array()}};
    for (const Rule& r : *rules) j["rules"].push_back(RuleJson(r));
    const std::string text = DumpJson(j, 1) + "\n";
    if (auto st = WriteFileBytes(file_, std::vector<uint8_t>(text.begin(), text.end())); !st.ok()) {
      return ctx.Fail(st);
    }
    return ctx.Print({{"file", file_}, {"rules", rules->size()}},
                     "wrote " + std::to_string(rules->size()) + " rules to " + file_ + "\n");
  }

 private:
  std::string file_;
};

}  // namespace

std::unique_ptr<Command> MakeRulesExportCommand() { return std::make_unique<RulesExportCommand>(); }

}  // namespace himm::ctl
