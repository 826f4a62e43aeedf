// himmctl export EPISODE TARGET [--format dir|mcap]: writes a stored episode back as a
// recorded-episode directory (images byte for byte, so ingest followed by export is
// lossless) or as an MCAP bag of standard ROS 2 messages (himm/bridge/episode_bag.h) for
// RViz, Foxglove and `ros2 bag play`, which `himmctl import-bag` reads back.

#include <functional>

#include "command.h"
#include "himm/bridge/episode_bag.h"
#include "himm/common/episode_format.h"
#include "progress.h"

namespace himm::ctl {
namespace {

class ExportCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "export", "Write a stored episode to a directory, or to an MCAP bag of ROS 2 messages");
    app->add_option("EPISODE", episode_, "Episode id")->required();
    app->add_option("TARGET", target_,
                    "Directory (absent or empty); with --format mcap a .mcap file, or else a "
                    "rosbag2 bag directory (metadata.yaml beside the .mcap)")
        ->required();
    app->add_option("--format", format_, "dir (himm's episode directory) or mcap (a ROS 2 bag)")
        ->check(CLI::IsMember({"dir", "mcap"}));
    app->add_option("--compression", compression_, "mcap: chunk compression (zstd, lz4, none)")
        ->check(CLI::IsMember({"zstd", "lz4", "none"}));
    app->add_flag("--no-progress", quiet_, "Do not draw the progress bar");
    return app;
  }

  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto episode = (*client)->GetEpisode(episode_, ctx.Call());
    if (!episode.ok()) return ctx.Fail(episode.status());
    Result<size_t> written =
        format_ == "mcap" ? ToMcap(ctx, **client, *episode) : ToDirectory(ctx, **client, *episode);
    if (!written.ok()) return ctx.Fail(written.status());
    return ctx.Print({{"episode_id", episode_},
                      {"format", format_},
                      {target_.ends_with(".mcap") ? "file" : "directory", target_},
                      {"observations", *written}},
                     "exported episode " + episode_ + " (" + std::to_string(*written) +
                         " observations) to " + target_ + "\n");
  }

 private:
  // Hands each stored observation of the episode, with its images, to `add`, in order.
  Result<size_t> EachObservation(Context& ctx, client::Client& client, const Episode& episode,
                                 const std::function<Status(const Observation&)>& add) const {
    Progress progress("export " + episode_, episode.observation_count);
    size_t written = 0;
    uint32_t next = 0;
    while (true) {
      auto obs = client.GetObservation(episode_, next, true, true, ctx.Call());
      if (obs.status().IsNotFound()) break;
      if (!obs.ok()) return obs.status();
      const Observation& o = obs->observation;
      HIMM_RETURN_IF_ERROR(add(o));
      ++written;
      if (!quiet_) progress.Update(written);
      if (o.step == UINT32_MAX) break;
      next = o.step + 1;
    }
    if (!quiet_) progress.Finish();
    return written;
  }

  Result<size_t> ToDirectory(Context& ctx, client::Client& client, const Episode& episode) const {
    HIMM_ASSIGN_OR_RETURN(auto writer, EpisodeWriter::Create(target_, episode));
    std::vector<EmbeddingSpace> spaces;
    HIMM_ASSIGN_OR_RETURN(size_t written,
                          EachObservation(ctx, client, episode, [&](const Observation& o) {
                            NoteSpace(spaces, o.global_embedding);
                            for (const auto& r : o.regions) NoteSpace(spaces, r.embedding);
                            return writer->AddStep(o);
                          }));
    writer->SetEmbeddingSpaces(spaces);
    HIMM_RETURN_IF_ERROR(writer->Finish());
    return written;
  }

  Result<size_t> ToMcap(Context& ctx, client::Client& client, const Episode& episode) const {
    bridge::EpisodeBagOptions options;
    HIMM_ASSIGN_OR_RETURN(options.mcap.compression, bridge::mcap::ParseCompression(compression_));
    HIMM_ASSIGN_OR_RETURN(auto bag, bridge::EpisodeBagWriter::Create(target_, options));
    HIMM_ASSIGN_OR_RETURN(size_t written, EachObservation(ctx, client, episode, [&](const auto& o) {
                            return bag->Add(o);
                          }));
    std::optional<MapView> map;
    MapRequest grid;
    grid.include_grid = true;
    if (auto view = client.GetMap(episode_, grid, ctx.Call()); view.ok()) {
      map = std::move(*view);
    } else if (!view.status().IsNotFound()) {
      return view.status();
    }
    ObjectFilter filter;
    filter.environment_id = episode.environment_id;
    HIMM_ASSIGN_OR_RETURN(ObjectList objects, client.ListObjects(filter, ctx.Call()));
    HIMM_RETURN_IF_ERROR(bag->Finish(map, objects.objects));
    return written;
  }

  static void NoteSpace(std::vector<EmbeddingSpace>& spaces, const Embedding& e) {
    if (e.empty()) return;
    for (const auto& s : spaces) {
      if (s.name == e.space) return;
    }
    spaces.push_back({e.space, static_cast<uint32_t>(e.values.size()), ""});
  }

  std::string episode_, target_;
  std::string format_ = "dir", compression_ = "zstd";
  bool quiet_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeExportCommand() { return std::make_unique<ExportCommand>(); }

}  // namespace himm::ctl
