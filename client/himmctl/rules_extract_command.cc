// himmctl rules extract: extract rules from ended episodes with ground truth; resumable,
// episodes already extracted are skipped.

#include <sstream>

#include "command.h"
#include "format.h"
#include "progress.h"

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
        "extracted are skipped");
    app->add_option("--split", split_, "Only episodes of this split (default train)");
    app->add_option("--env", env_, "Only episodes of this environment");
    app->add_option("--episodes", episodes_, "Exactly these episodes (repeatable)");
    app->add_flag("--no-progress", no_progress_, "No progress bar");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    std::vector<std::string> ids = episodes_;
    if (ids.empty()) {
      EpisodeFilter f;
      f.environment_id = env_;
      auto split = ParseSplit(split_);
      if (!split.ok()) return ctx.Fail(split.status());
      f.split = *split;
      f.page_size = 1000;
      do {
        auto page = (*client)->ListEpisodes(f, ctx.Call());
        if (!page.ok()) return ctx.Fail(page.status());
        for (const Episode& e : page->episodes) {
          if (e.ended()) ids.push_back(e.episode_id);
        }
        f.page_token = page->next_page_token;
      } while (!f.page_token.empty());
    }
    std::unique_ptr<Progress> bar;
    if (!no_progress_ && !ctx.json()) bar = std::make_unique<Progress>("rules", ids.size());
    json done = json::array();
    size_t extracted = 0, skipped = 0, failed = 0, added = 0, merged = 0;
    std::ostringstream errors;
    for (size_t i = 0; i < ids.size(); ++i) {
      // Extraction may call a model: allow it time.
      auto r = (*client)->ExtractRules(ids[i], {std::max(ctx.options().timeout_ms, 120000)});
      if (!r.ok()) {
        ++failed;
        errors << "  " << ids[i] << ": " << r.status().ToString() << "\n";
        done.push_back({{"episode_id", ids[i]}, {"error", r.status().ToString()}});
      } else {
        (r->already_extracted ? skipped : extracted) += 1;
        added += r->added.size();
        merged += r->merged.size();
        done.push_back({{"episode_id", ids[i]},
                        {"already_extracted", r->already_extracted},
                        {"threshold", r->record.threshold},
                        {"outcome", r->record.outcome},
                        {"deviations", r->record.deviations},
                        {"added", r->added.size()},
                        {"merged", r->merged.size()}});
      }
      if (bar) bar->Update(i + 1);
    }
    if (bar) bar->Finish();
    std::ostringstream t;
    t << ids.size() << " episodes: " << extracted << " extracted, " << skipped
      << " already extracted, " << failed << " failed; " << added << " rules added, " << merged
      << " merged into near-duplicates\n"
      << errors.str();
    const int rc = ctx.Print({{"episodes", done},
                              {"extracted", extracted},
                              {"skipped", skipped},
                              {"failed", failed},
                              {"added", added},
                              {"merged", merged}},
                             t.str());
    return failed > 0 ? kExitFailed : rc;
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
