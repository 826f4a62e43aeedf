// himmctl observations show EPISODE STEP: one step's pose, intrinsics, regions; optionally
// writes its images to files.

#include <sstream>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"

namespace himm::ctl {
namespace {

class ObservationsShowCommand final : public Command {
 public:
  std::string group() const override { return "observations"; }

  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("show", "Show one observation step");
    app->add_option("EPISODE", episode_, "Episode id")->required();
    app->add_option("STEP", step_, "Step index")->required();
    app->add_option("--rgb", rgb_file_, "Write the colour image (as stored: JPEG or PNG) here");
    app->add_option("--depth", depth_file_, "Write the depth image (as stored) here");
    return app;
  }

  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    const bool images = !rgb_file_.empty() || !depth_file_.empty();
    auto obs = (*client)->GetObservation(episode_, step_, images, false, ctx.Call());
    if (!obs.ok()) return ctx.Fail(obs.status());
    const Observation& o = obs->observation;
    nlohmann::json j = ObservationJson(obs->observation_id, o);
    if (!rgb_file_.empty()) {
      if (auto st = WriteFileBytes(rgb_file_, o.rgb.data); !st.ok()) return ctx.Fail(st);
      j["rgb"]["written_to"] = rgb_file_;
    }
    if (!depth_file_.empty()) {
      if (o.depth.empty()) {
        return ctx.Fail(Status::NotFound("step " + std::to_string(step_) + " has no depth image"));
      }
      if (auto st = WriteFileBytes(depth_file_, o.depth.data); !st.ok()) return ctx.Fail(st);
      j["depth"]["written_to"] = depth_file_;
    }
    const auto& p = o.pose.position;
    const auto& q = o.pose.orientation;
    std::ostringstream t;
    t << "observation   " << obs->observation_id << " (episode " << o.episode_id << ", step "
      << o.step << ")\n"
      << "stamp         " << FormatUtc(o.stamp_ns) << "\n"
      << "position      " << p.x() << " " << p.y() << " " << p.z() << "\n"
      << "orientation   " << q.x() << " " << q.y() << " " << q.z() << " " << q.w() << " (xyzw)\n"
      << "intrinsics    " << o.intrinsics.width << "x" << o.intrinsics.height << " fx "
      << o.intrinsics.fx << " fy " << o.intrinsics.fy << " cx " << o.intrinsics.cx << " cy "
      << o.intrinsics.cy << "\n"
      << "rgb           " << ToString(o.rgb.encoding)
      << (rgb_file_.empty() ? "" : ", written to " + rgb_file_) << "\n"
      << "depth         "
      << (o.depth.encoding == ImageEncoding::kNone ? "none" : ToString(o.depth.encoding))
      << (depth_file_.empty() ? "" : ", written to " + depth_file_) << "\n";
    if (!o.global_embedding.empty()) {
      t << "embedding     " << o.global_embedding.space << " (" << o.global_embedding.values.size()
        << " d)\n";
    }
    t << "state         "
      << (o.cognitive_state == CognitiveState::kUnspecified ? "-" : ToString(o.cognitive_state))
      << "\n"
      << "regions       " << o.regions.size() << "\n";
    for (const Region& r : o.regions) {
      t << "  " << r.label << " " << r.score << " [" << r.box.x << ", " << r.box.y << ", "
        << r.box.width << ", " << r.box.height << "]" << (r.box_3d ? " +3D" : "") << "\n";
    }
    if (!o.decision_log.empty()) t << "log           " << o.decision_log << "\n";
    return ctx.Print(j, t.str());
  }

 private:
  std::string episode_;
  uint32_t step_ = 0;
  std::string rgb_file_, depth_file_;
};

}  // namespace

std::unique_ptr<Command> MakeObservationsShowCommand() {
  return std::make_unique<ObservationsShowCommand>();
}

}  // namespace himm::ctl
