// himmctl rules extract: extract rules from ended episodes with ground truth through the
// action /himm/distill_rules; resumable, episodes already extracted are skipped; its progress
// bar follows the action's feedback and Ctrl-C cancels it.

#include <sstream>

#include "action_progress.h"
#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

class RulesExtractCommand final : public Command {
 public:
  std::string group() const override { return "rules"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "extract",
        "Extract rules from ended episodes with ground truth; resumable: episodes already "
        "extracted are skipped; Ctrl-C cancels, keeping the episodes extracted so far");
    app->add_option("--split", split_, "Only episodes of this split (default train)");
    app->add_option("--env", env_, "Only episodes of this environment");
    app->add_option("--episodes", episodes_, "Exactly these episodes (repeatable)");
    app->add_flag("--no-progress", no_progress_, "No progress bar");
    return app;
  }
  int Run(Context& ctx) override {
    StopSignals stop;  // Ctrl-C cancels the goal instead of ending himmctl
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    DistillGoal goal;
    goal.episode_ids = episodes_;
    goal.environment_id = env_;
    auto split = ParseSplit(split_);
    if (!split.ok()) return ctx.Fail(split.status());
    goal.split = *split;

    // The bar follows the action's feedback, one step per episode.
    ActionProgress<DistillProgress> progress(stop, "rules", !no_progress_ && !ctx.json(),
                                             "the episodes extracted so far stay extracted");
    auto r = (*client)->DistillRules(goal, progress.Control(), ctx.Call());
    progress.Finish();
    if (!r.ok()) return ctx.Fail(r.status());

    json done = json::array();
    std::ostringstream errors;
    for (const EpisodeExtraction& e : r->episodes) {
      if (!e.status.ok()) {
        errors << "  " << e.episode_id << ": " << e.status.ToString() << "\n";
        done.push_back({{"episode_id", e.episode_id}, {"error", e.status.ToString()}});
        continue;
      }
      done.push_back({{"episode_id", e.episode_id},
                      {"already_extracted", e.already_extracted},
                      {"threshold", e.record.threshold},
                      {"outcome", e.record.outcome},
                      {"deviations", e.record.deviations},
                      {"added", e.added},
                      {"merged", e.merged}});
    }
    const ExtractionTally& t = r->tally;
    std::ostringstream text;
    text << r->episodes.size() << " episodes: " << t.extracted << " extracted, " << t.skipped
         << " already extracted, " << t.failed << " failed; " << t.added << " rules added, "
         << t.merged << " merged into near-duplicates" << (r->canceled ? "; canceled" : "") << "\n"
         << errors.str();
    const int rc = ctx.Print({{"episodes", done},
                              {"extracted", t.extracted},
                              {"skipped", t.skipped},
                              {"failed", t.failed},
                              {"added", t.added},
                              {"merged", t.merged},
                              {"canceled", r->canceled}},
                             text.str());
    if (r->canceled) return kExitCanceled;
    return t.failed > 0 ? kExitFailed : rc;
  }

 private:
  std::string split_ = "train", env_;
  std::vector<std::string> episodes_;
  bool no_progress_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeRulesExtractCommand() {
  return std::make_unique<RulesExtractCommand>();
}

}  // namespace himm::ctl
