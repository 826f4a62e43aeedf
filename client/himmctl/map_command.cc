// himmctl map show EPISODE and himmctl map render EPISODE -o FILE: an episode's occupancy
// exploration map and its frontiers, as text or as a PNG.

#include <cstdio>
#include <sstream>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"

namespace himm::ctl {
namespace {

nlohmann::json MapJson(const client::MapView& m) {
  return {{"cell_size", m.cell_size},
          {"origin", {m.origin.x(), m.origin.y()}},
          {"width", m.width},
          {"height", m.height},
          {"observations", m.observations},
          {"frontiers", FrontiersJson(m.frontiers)}};
}

class MapShowCommand final : public Command {
 public:
  std::string group() const override { return "map"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app =
        parent.add_subcommand("show", "Show an episode's map: size, explored area, frontiers");
    app->add_option("EPISODE", episode_, "Episode id")->required();
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    client::MapRequest req;
    req.include_grid = true;
    auto m = (*client)->GetMap(episode_, req, ctx.Call());
    if (!m.ok()) return ctx.Fail(m.status());
    size_t free = 0, occupied = 0, explored = 0;
    for (uint8_t c : m->cells) {
      if (c == 1) ++free;
      if (c == 2) ++occupied;
    }
    for (uint8_t e : m->explored) explored += e;
    const double area = m->cell_size * m->cell_size;
    nlohmann::json j = MapJson(*m);
    j["free_m2"] = static_cast<double>(free) * area;
    j["occupied_m2"] = static_cast<double>(occupied) * area;
    j["explored_m2"] = static_cast<double>(explored) * area;
    std::ostringstream t;
    t << "map of " << episode_ << ": " << m->width << "x" << m->height << " cells of "
      << m->cell_size << " m, " << m->observations << " observations\n"
      << "free " << static_cast<double>(free) * area << " m2, obstacles "
      << static_cast<double>(occupied) * area << " m2, explored "
      << static_cast<double>(explored) * area << " m2\n"
      << m->frontiers.size() << " frontiers\n"
      << FrontierLines(m->frontiers);
    return ctx.Print(j, t.str());
  }

 private:
  std::string episode_;
};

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
    client::MapRequest req;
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
    return ctx.Print(j, "wrote " + output_ + " (" + std::to_string(m->width) + "x" +
                            std::to_string(m->height) + " cells, " +
                            std::to_string(m->observations) + " observations, " +
                            std::to_string(m->frontiers.size()) + " frontiers)\n" +
                            (frontiers_ ? FrontierLines(m->frontiers) : ""));
  }

 private:
  std::string episode_, output_;
  bool frontiers_ = false;
  std::vector<uint32_t> steps_;
  int scale_ = 4;
};

}  // namespace

std::unique_ptr<Command> MakeMapShowCommand() { return std::make_unique<MapShowCommand>(); }
std::unique_ptr<Command> MakeMapRenderCommand() { return std::make_unique<MapRenderCommand>(); }

}  // namespace himm::ctl
