// himmctl recall --episode E --step S and himmctl frontiers prune --episode E --step S: episodic
// recall replayed for a stored observation, and frontier pruning against it.

#include <cstdio>
#include <filesystem>
#include <sstream>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"
#include "himm/common/json_codec.h"

namespace himm::ctl {
namespace {

nlohmann::json RecallJson(const RecallResult& r) {
  nlohmann::json candidates = nlohmann::json::array();
  for (const RecallCandidate& c : r.candidates) {
    candidates.push_back({{"observation_id", c.observation_id},
                          {"episode_id", c.episode_id},
                          {"step", c.step},
                          {"pose", ToJson(c.pose)},
                          {"similarity", c.similarity},
                          {"verified", c.verified},
                          {"reason", c.reason}});
  }
  nlohmann::json evidence = nlohmann::json::array();
  for (const Evidence& e : r.evidence) evidence.push_back(EvidenceJson(e));
  nlohmann::json j = {{"decomposition", DecompositionJson(r.decomposition)},
                      {"candidates", candidates},
                      {"selected_episode_id", r.selected_episode_id},
                      {"evidence", evidence},
                      {"explore", r.explore},
                      {"explore_reason", r.explore_reason}};
  if (r.target) j["target"] = ToJson(*r.target);
  return j;
}

std::string RecallText(const RecallResult& r) {
  std::ostringstream t;
  t << DecompositionText(r.decomposition);
  char line[256];
  std::snprintf(line, sizeof line, "%-3s %-24s %5s %5s  %-8s %s\n", "#", "episode", "step", "sim",
                "verified", "reason");
  t << r.candidates.size() << " candidates\n" << line;
  for (size_t i = 0; i < r.candidates.size(); ++i) {
    const RecallCandidate& c = r.candidates[i];
    std::snprintf(line, sizeof line, "%-3zu %-24.24s %5u %5.2f  %-8s %s\n", i + 1,
                  c.episode_id.c_str(), c.step, c.similarity, c.verified ? "yes" : "no",
                  c.reason.c_str());
    t << line;
  }
  t << "selected episode: " << (r.selected_episode_id.empty() ? "-" : r.selected_episode_id) << " ("
    << r.evidence.size() << " target evidence)\n";
  if (r.target) {
    std::snprintf(line, sizeof line, "target seen at (%.2f, %.2f, %.2f)\n", r.target->x(),
                  r.target->y(), r.target->z());
    t << line;
  }
  t << "I_explore = " << (r.explore ? 1 : 0) << ": " << r.explore_reason << "\n";
  return t.str();
}

// Options shared by both commands: which stored step to replay recall for.
struct ReplayOptions {
  std::string episode;
  uint32_t step = 0;
  uint32_t k = 10;
  std::string instruction;

  void Register(CLI::App* app) {
    app->add_option("--episode", episode, "The episode whose step is replayed")->required();
    app->add_option("--step", step, "The step whose view is the current one")->required();
    app->add_option("-k", k, "Candidates recalled (default 10)")->check(CLI::Range(1, 100));
    app->add_option("--instruction", instruction,
                    "Instruction to recall for (default: the episode's own)");
  }
  RecallQuery Query() const {
    RecallQuery q;
    q.episode_id = episode;
    q.replay_step = step;
    q.k = k;
    q.instruction = instruction;
    return q;
  }
};

class RecallCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "recall",
        "Replay episodic recall for a stored observation: candidates, verdicts, the chosen "
        "episode and I_explore");
    replay_.Register(app);
    app->add_option("--render", render_,
                    "Write the chosen episode's map with the evidence poses to this PNG");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    RecallQuery q = replay_.Query();
    q.render_map = !render_.empty();
    auto r = (*client)->Recall(q, ctx.Call());
    if (!r.ok()) return ctx.Fail(r.status());
    nlohmann::json j = RecallJson(*r);
    std::string text = RecallText(*r);
    if (!render_.empty()) {
      if (r->map_png.empty()) {
        return ctx.Fail(Status::NotFound("no episode was recalled; nothing written to " + render_));
      }
      if (auto st = WriteFileBytes(render_, r->map_png); !st.ok()) return ctx.Fail(st);
      j["png"] = render_;
      text += "wrote " + render_ + "\n";
    }
    return ctx.Print(j, text);
  }

 private:
  ReplayOptions replay_;
  std::string render_;
};

class FrontiersPruneCommand final : public Command {
 public:
  std::string group() const override { return "frontiers"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "prune",
        "Replay recall for a stored observation and prune the episode's frontiers against it");
    replay_.Register(app);
    app->add_option("-o,--output", dir_,
                    "Directory for current.png, recalled.png (the maps the reasoner judged)");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto recall = (*client)->Recall(replay_.Query(), ctx.Call());
    if (!recall.ok()) return ctx.Fail(recall.status());
    PruneQuery q;
    q.episode_id = replay_.episode;
    q.instruction = replay_.instruction;
    q.explore = recall->explore;
    q.recalled_episode_id = recall->selected_episode_id;
    for (const Evidence& e : recall->evidence) q.recalled_poses.push_back(e.region.pose);
    q.target = recall->target;
    q.render = !dir_.empty();
    auto pruned = (*client)->PruneFrontiers(q, ctx.Call());
    if (!pruned.ok()) return ctx.Fail(pruned.status());
    nlohmann::json j = {{"recall", RecallJson(*recall)},
                        {"kept", FrontiersJson(pruned->kept)},
                        {"pruned", FrontiersJson(pruned->pruned)},
                        {"reason", pruned->reason}};
    std::ostringstream t;
    t << "recalled episode: "
      << (recall->selected_episode_id.empty() ? "-" : recall->selected_episode_id)
      << ", I_explore = " << (recall->explore ? 1 : 0) << " (" << recall->explore_reason << ")\n"
      << pruned->kept.size() << " frontiers kept\n"
      << FrontierLines(pruned->kept) << pruned->pruned.size() << " pruned\n"
      << FrontierLines(pruned->pruned) << "reason: " << pruned->reason << "\n";
    if (pruned->goal) {
      j["goal"] = ToJson(*pruned->goal);
      char line[96];
      std::snprintf(line, sizeof line, "goal: (%.2f, %.2f, %.2f)\n", pruned->goal->x(),
                    pruned->goal->y(), pruned->goal->z());
      t << line;
    }
    if (!dir_.empty()) {
      std::error_code ec;
      std::filesystem::create_directories(dir_, ec);
      for (const auto& [name, png] : {std::pair{"current.png", &pruned->current_png},
                                      std::pair{"recalled.png", &pruned->recalled_png}}) {
        if (png->empty()) continue;
        const std::string path = (std::filesystem::path(dir_) / name).string();
        if (auto st = WriteFileBytes(path, *png); !st.ok()) return ctx.Fail(st);
        j["png"].push_back(path);
        t << "wrote " << path << "\n";
      }
    }
    return ctx.Print(j, t.str());
  }

 private:
  ReplayOptions replay_;
  std::string dir_;
};

}  // namespace

std::unique_ptr<Command> MakeRecallCommand() { return std::make_unique<RecallCommand>(); }
std::unique_ptr<Command> MakeFrontiersPruneCommand() {
  return std::make_unique<FrontiersPruneCommand>();
}

}  // namespace himm::ctl
