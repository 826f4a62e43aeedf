// himmctl map render: render an episode's map to PNG (trajectory, headings, frontiers,
// highlighted poses).

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"

namespace himm::ctl {
namespace {

class MapRenderCommand final : public Command {
 public:
  std::string group() const override { return "map"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "render", "Render an episode's map to PNG: trajectory, headings, frontiers, poses");
    app->add_option("EPISODE", episode_, "Episode id")->required();
    app->add_option("-o,--output", output_, "PNG file to write")->required();
    app->add_flag("--frontiers", frontiers_, "Draw the numbered frontiers");
    app->add_option("--poses", steps_, "Highlight the camera poses of these steps (repeatable)");
    app->add_option("--scale", scale_, "Pixels per cell")->check(CLI::Range(1, 32));
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    MapRequest req;
    req.include_png = true;
    req.draw_frontiers = frontiers_;
    req.pixels_per_cell = scale_;
    for (uint32_t step : steps_) {
      auto o = (*client)->GetObservation(episode_, step, false, false, ctx.Call());
      if (!o.ok()) return ctx.Fail(o.status());
      req.highlight.push_back(o->observation.pose);
    }
    auto m = (*client)->GetMap(episode_, req, ctx.Call());
    if (!m.ok()) return ctx.Fail(m.status());
    if (auto st = WriteFileBytes(output_, m->png); !st.ok()) return ctx.Fail(st);
    nlohmann::json j = MapJson(*m);
    j["png"] = output_;
    j["pixels_per_cell"] = m->png_pixels_per_cell;
    // Drawn smaller than asked when the asked scale was past himmd's pixel budget.
    const bool scaled_down =
        m->png_pixels_per_cell > 0 && m->png_pixels_per_cell < static_cast<double>(scale_);
    return ctx.Print(
        j, "wrote " + output_ + " (" + std::to_string(m->width) + "x" + std::to_string(m->height) +
               " cells, " + std::to_string(m->observations) + " observations, " +
               std::to_string(m->frontiers.size()) + " frontiers)\n" +
               (scaled_down ? "drawn at " + Fixed(m->png_pixels_per_cell, 2) +
                                  " pixels per cell, not " + std::to_string(scale_) +
                                  ": past himmd's render budget (limits.max_render_pixels)\n"
                            : "") +
               (frontiers_ ? FrontierLines(m->frontiers) : ""));
  }

 private:
  std::string episode_, output_;
  bool frontiers_ = false;
  std::vector<uint32_t> steps_;
  int scale_ = 4;
};

}  // namespace

std::unique_ptr<Command> MakeMapRenderCommand() { return std::make_unique<MapRenderCommand>(); }

}  // namespace himm::ctl
