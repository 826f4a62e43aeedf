// himmctl rules extraction: how one episode's rules were extracted.

#include <sstream>

#include "command.h"

namespace himm::ctl {
namespace {

class RulesExtractionCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "extraction", "Show how an episode's rules were extracted: S, the deviations, P");
    app->add_option("EPISODE", episode_id_, "Episode id")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto record = (*client)->GetExtraction(episode_id_, ctx.Call());
    if (!record.ok()) return ctx.Fail(record.status());
    const ExtractionRecord& r = *record;
    const nlohmann::json j = {{"episode_id", r.episode_id},    {"extractor", r.extractor},
                              {"threshold", r.threshold},      {"outcome", r.outcome},
                              {"deviations", r.deviations},    {"pseudocode", r.pseudocode},
                              {"rules_added", r.rules_added},  {"rules_merged", r.rules_merged},
                              {"extracted_ns", r.extracted_ns}};
    std::ostringstream t;
    t << "episode     " << r.episode_id << "\nextractor   " << r.extractor << "\nthreshold   "
      << r.threshold << " (" << r.outcome << ")\ndeviations ";
    for (uint32_t step : r.deviations) t << " " << step;
    t << "\nrules       " << r.rules_added << " added, " << r.rules_merged
      << " merged into near-duplicates\nP\n"
      << r.pseudocode << (r.pseudocode.ends_with('\n') ? "" : "\n");
    return ctx.Print(j, t.str());
  }

 private:
  std::string episode_id_;
};

}  // namespace

std::unique_ptr<Command> MakeRulesExtractionCommand() {
  return std::make_unique<RulesExtractionCommand>();
}

}  // namespace himm::ctl
