// himmctl export EPISODE DIR: writes a stored episode back as a recorded-episode directory.
// Images are written byte for byte, so ingest followed by export is lossless.

#include "command.h"
#include "himm/common/episode_format.h"
#include "progress.h"

namespace himm::ctl {
namespace {

class ExportCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("export", "Write a stored episode to a directory");
    app->add_option("EPISODE", episode_, "Episode id")->required();
    app->add_option("DIR", dir_, "Target directory (absent or empty)")->required();
    app->add_flag("--no-progress", quiet_, "Do not draw the progress bar");
    return app;
  }

  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto episode = (*client)->GetEpisode(episode_, ctx.Call());
    if (!episode.ok()) return ctx.Fail(episode.status());
    auto writer = EpisodeWriter::Create(dir_, *episode);
    if (!writer.ok()) return ctx.Fail(writer.status());

    Progress progress("export " + episode_, episode->observation_count);
    std::vector<EmbeddingSpace> spaces;
    size_t written = 0;
    uint32_t next = 0;
    while (true) {
      auto obs = (*client)->GetObservation(episode_, next, true, true, ctx.Call());
      if (obs.status().IsNotFound()) break;
      if (!obs.ok()) return ctx.Fail(obs.status());
      const Observation& o = obs->observation;
      NoteSpace(spaces, o.global_embedding);
      for (const auto& r : o.regions) NoteSpace(spaces, r.embedding);
      if (auto st = (*writer)->AddStep(o); !st.ok()) return ctx.Fail(st);
      ++written;
      if (!quiet_) progress.Update(written);
      if (o.step == UINT32_MAX) break;
      next = o.step + 1;
    }
    if (!quiet_) progress.Finish();
    (*writer)->SetEmbeddingSpaces(spaces);
    if (auto st = (*writer)->Finish(); !st.ok()) return ctx.Fail(st);
    return ctx.Print({{"episode_id", episode_}, {"directory", dir_}, {"observations", written}},
                     "exported episode " + episode_ + " (" + std::to_string(written) +
                         " observations) to " + dir_ + "\n");
  }

 private:
  static void NoteSpace(std::vector<EmbeddingSpace>& spaces, const Embedding& e) {
    if (e.empty()) return;
    for (const auto& s : spaces) {
      if (s.name == e.space) return;
    }
    spaces.push_back({e.space, static_cast<uint32_t>(e.values.size()), ""});
  }

  std::string episode_, dir_;
  bool quiet_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeExportCommand() { return std::make_unique<ExportCommand>(); }

}  // namespace himm::ctl
