// himmctl import-bag PATH: a ROS 2 robot's rosbag2 recording (a bag directory or a .db3
// file) stored as one episode: its camera's keyframes posed by its /tf, with the robot's
// calibration. --dry-run reads it and says what would be stored and why frames would not be.
// Idempotent: importing the same bag again under the same episode id stores nothing new.

#include <deque>
#include <filesystem>
#include <future>
#include <set>
#include <sstream>

#include "command.h"
#include "himm/bridge/bag.h"
#include "himm/bridge/bag_import.h"
#include "himm/bridge/feed_config.h"
#include "progress.h"

namespace himm::ctl {
namespace {

using nlohmann::json;

json ReportJson(const bridge::BagImportReport& r) {
  json dropped = json::object();
  for (size_t i = 0; i < r.dropped.size(); ++i) {
    dropped[std::string(bridge::ToString(static_cast<bridge::DropReason>(i)))] = r.dropped[i];
  }
  return {{"frames", r.frames},
          {"observations", r.observations},
          {"transforms", r.transforms},
          {"detections", r.detections},
          {"dropped", dropped},
          {"problems", r.problems},
          {"cut_short", r.cut_short},
          {"first_stamp_ns", r.first_stamp_ns},
          {"last_stamp_ns", r.last_stamp_ns}};
}

std::string ReportText(const bridge::BagImportReport& r) {
  std::ostringstream t;
  t << r.frames << " camera frames, " << r.transforms << " transforms: " << r.observations
    << " keyframes";
  for (size_t i = 0; i < r.dropped.size(); ++i) {
    if (r.dropped[i] != 0) {
      t << ", " << r.dropped[i] << " " << bridge::ToString(static_cast<bridge::DropReason>(i));
    }
  }
  t << "\n";
  for (const std::string& p : r.problems) t << "  " << p << "\n";
  if (!r.cut_short.empty()) t << "  " << r.cut_short << "\n";
  return t.str();
}

class ImportBagCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "import-bag",
        "Store a ROS 2 bag (directory, .db3 or .mcap) as an episode: its camera's keyframes");
    app->add_option("PATH", path_, "rosbag2 directory (with metadata.yaml), .db3 or .mcap file")
        ->required();
    app->add_option("--config", config_,
                    "The feed's YAML (himm-recorder's): robot_id, environment_id, "
                    "map_frame, topics, keyframes");
    app->add_option("--robot", robot_, "Robot id (default: the config's, else ros2-robot)");
    app->add_option("--environment", environment_, "Environment id (required here or in --config)");
    app->add_option("--episode-id", episode_id_, "Episode id (default: robot and bag name)");
    app->add_option("--colour-topic", colour_, "Colour image topic");
    app->add_option("--depth-topic", depth_, "Depth image topic, aligned to colour");
    app->add_option("--info-topic", info_, "Colour camera_info topic");
    app->add_option("--detections-topic", detections_,
                    "vision_msgs/Detection2DArray on the colour images: their regions");
    app->add_option("--depth-info-topic", depth_info_,
                    "Depth camera_info topic (to register depth that is not aligned to colour)");
    app->add_option("--map-frame", map_frame_, "The environment's frame in /tf (default map)");
    app->add_flag("--dry-run", dry_run_, "Read the bag and report; store nothing");
    app->add_option("--window", window_, "Observations in flight at once")
        ->check(CLI::Range(1, 64));
    app->add_flag("--no-progress", quiet_, "Do not draw the progress bar");
    return app;
  }

  int Run(Context& ctx) override {
    bridge::FeedConfig s;
    if (!config_.empty()) {
      if (Status st = bridge::ReadFeedConfig(config_, &s); !st.ok()) return ctx.Fail(st);
    }
    Override(s);
    const bool quiet = quiet_ || ctx.json();
    Progress progress(dry_run_ ? "read" : "import", 0);
    auto on_progress = [&](uint64_t done, uint64_t total) {
      if (quiet) return;
      progress.SetTotal(total);
      progress.Update(done);
    };
    if (dry_run_) return DryRun(ctx, s, on_progress, progress, quiet);
    if (s.environment_id.empty()) {
      return ctx.Fail(
          Status::InvalidArgument("--environment (or environment_id in --config) is "
                                  "required to store an episode"));
    }
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    Episode episode;
    episode.episode_id = episode_id_.empty()
                             ? s.robot_id + "-" + std::filesystem::path(path_).stem().string()
                             : episode_id_;
    episode.environment_id = s.environment_id;
    episode.robot_id = s.robot_id;
    episode.instruction = "imported from " + std::filesystem::path(path_).filename().string();
    std::deque<std::future<Result<IngestResult>>> inflight;
    uint64_t stored = 0, duplicates = 0;
    Status failure;
    auto settle_one = [&] {
      auto r = inflight.front().get();
      inflight.pop_front();
      if (!r.ok()) {
        if (failure.ok()) failure = r.status();
      } else {
        (r->duplicate ? duplicates : stored)++;
      }
    };
    uint32_t step = 0;
    bool begun = false;
    auto store = [&](Observation obs) -> Status {
      if (!begun) {
        episode.start_ns = obs.stamp_ns;
        auto b = (*client)->BeginEpisode(episode, ctx.Call());
        if (!b.ok()) return b.status().WithContext("begin episode " + episode.episode_id);
        begun = true;
      }
      obs.episode_id = episode.episode_id;
      obs.step = step++;
      while (inflight.size() >= window_) settle_one();
      if (!failure.ok()) return failure;
      inflight.push_back((*client)->IngestAsync(obs, ctx.Call()));
      return Status::Ok();
    };
    auto report = bridge::ImportBag(path_, s.feed, store, on_progress);
    while (!inflight.empty()) settle_one();
    if (!quiet) progress.Finish();
    if (!report.ok()) return ctx.Fail(report.status().WithContext(Stored(stored, duplicates)));
    if (!failure.ok()) return ctx.Fail(failure.WithContext(Stored(stored, duplicates)));
    if (begun) {
      auto ended =
          (*client)->EndEpisode(episode.episode_id, Outcome{}, report->last_stamp_ns, ctx.Call());
      if (!ended.ok()) return ctx.Fail(ended.status().WithContext("end episode"));
    }
    json j = ReportJson(*report);
    j["episode_id"] = begun ? episode.episode_id : "";
    j["stored"] = stored;
    j["duplicates"] = duplicates;
    return ctx.Print(j, (begun ? "episode " + episode.episode_id + ": " : "no keyframes: ") +
                            std::to_string(stored) + " observations stored, " +
                            std::to_string(duplicates) + " already stored; " + ReportText(*report));
  }

 private:
  void Override(bridge::FeedConfig& s) const {
    if (!robot_.empty()) s.robot_id = robot_;
    if (!environment_.empty()) s.environment_id = environment_;
    if (!colour_.empty()) s.feed.topics.colour = colour_;
    if (!depth_.empty()) s.feed.topics.depth = depth_;
    if (!info_.empty()) s.feed.topics.camera_info = info_;
    if (!depth_info_.empty()) s.feed.topics.depth_camera_info = depth_info_;
    if (!detections_.empty()) s.feed.topics.detections = detections_;
    if (!map_frame_.empty()) s.feed.topics.map_frame = map_frame_;
  }

  static std::string Stored(uint64_t stored, uint64_t duplicates) {
    return std::to_string(stored + duplicates) +
           " observations are stored; import the bag again to resume";
  }

  int DryRun(Context& ctx, const bridge::FeedConfig& s,
             const std::function<void(uint64_t, uint64_t)>& on_progress, Progress& progress,
             bool quiet) {
    auto bag = bridge::OpenBag(path_);
    if (!bag.ok()) return ctx.Fail(bag.status());
    json topics = json::array();
    std::ostringstream t;
    for (const bridge::BagTopic& topic : (*bag)->topics()) {
      topics.push_back({{"name", topic.name},
                        {"type", topic.type},
                        {"serialization_format", topic.serialization_format},
                        {"messages", topic.message_count}});
      t << topic.name << "  " << topic.type << "  " << topic.message_count << " messages\n";
    }
    auto report = bridge::ImportBag(
        path_, s.feed, [](Observation) { return Status::Ok(); }, on_progress);
    if (!quiet) progress.Finish();
    if (!report.ok()) return ctx.Fail(report.status());
    json j = ReportJson(*report);
    j["topics"] = topics;
    return ctx.Print(j, t.str() + "would store " + ReportText(*report));
  }

  std::string path_, config_, robot_, environment_, episode_id_, colour_, depth_, info_,
      depth_info_, detections_, map_frame_;
  size_t window_ = 16;
  bool dry_run_ = false, quiet_ = false;
};

}  // namespace

std::unique_ptr<Command> MakeImportBagCommand() { return std::make_unique<ImportBagCommand>(); }

}  // namespace himm::ctl
