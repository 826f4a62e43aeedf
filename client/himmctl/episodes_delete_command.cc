// himmctl episodes delete ID: removes an episode and all its observations.

#include "command.h"

namespace himm::ctl {
namespace {

class EpisodesDeleteCommand final : public Command {
 public:
  std::string group() const override { return "episodes"; }

  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("delete", "Delete an episode and its observations");
    app->add_option("ID", id_, "Episode id")->required();
    return app;
  }

  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto n = (*client)->DeleteEpisode(id_, ctx.Call());
    if (!n.ok()) return ctx.Fail(n.status());
    return ctx.Print({{"episode_id", id_}, {"observations_deleted", *n}},
                     "deleted episode " + id_ + " and " + std::to_string(*n) + " observations\n");
  }

 private:
  std::string id_;
};

}  // namespace

std::unique_ptr<Command> MakeEpisodesDeleteCommand() {
  return std::make_unique<EpisodesDeleteCommand>();
}

}  // namespace himm::ctl
