// himmctl map show: show an episode's map: size, explored area, frontiers.

#include <sstream>

#include "command.h"
#include "format.h"

namespace himm::ctl {
namespace {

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
    MapRequest req;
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

}  // namespace

std::unique_ptr<Command> MakeMapShowCommand() { return std::make_unique<MapShowCommand>(); }

}  // namespace himm::ctl
