// himmctl recall --episode E --step S: replay episodic recall for a stored observation
// (candidates, verdicts, the chosen episode and its evidence).

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"
#include "himm/common/json_codec.h"
#include "replay_options.h"

namespace himm::ctl {
namespace {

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

}  // namespace

std::unique_ptr<Command> MakeRecallCommand() { return std::make_unique<RecallCommand>(); }

}  // namespace himm::ctl
