// himmctl query TEXT: where the parts of an instruction were seen, target object first, as
// a table or JSON, optionally drawn onto the map of the best episode.

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"

namespace himm::ctl {
namespace {

class QueryCommand final : public Command {
 public:
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "query",
        "Find where the parts of an instruction were seen: target object first, then "
        "relative objects, then relative areas");
    app->add_option("TEXT", query_.text, "Instruction or question, e.g. \"where is the fridge?\"")
        ->required();
    app->add_option("--env", query_.environment_id, "Only this environment");
    app->add_option("--episode", query_.episode_ids, "Only these episodes (repeatable)");
    app->add_option("--exclude-episode", query_.excluded_episode_id, "Leave this episode out");
    app->add_option("-k", query_.k, "Evidence per component")
        ->capture_default_str()
        ->check(CLI::Range(1, 100));
    app->add_option("--space", query_.space,
                    "Region embedding space (default: the server's label space)");
    app->add_option("--render", render_,
                    "Write the map of the best evidence's episode with its evidence poses to "
                    "this PNG");
    return app;
  }

  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto r = (*client)->QueryRegions(query_, ctx.Call());
    if (!r.ok()) return ctx.Fail(r.status());
    nlohmann::json j = {{"text", query_.text},
                        {"decomposition", DecompositionJson(r->decomposition)},
                        {"space", r->space},
                        {"evidence", EvidenceJson(r->evidence)},
                        {"stale", EvidenceJson(r->stale)}};

    std::ostringstream t;
    t << DecompositionText(r->decomposition);
    if (r->evidence.empty()) {
      t << "no stored region matches (space " << r->space << ")\n";
    } else {
      char line[256];
      std::snprintf(line, sizeof line, "%-3s %-16s %-14s %5s %-14s %-24s %5s  %s\n", "#", "tier",
                    "query", "sim", "label", "episode", "step", "camera (x, y, z) -> box centre");
      t << line;
      for (size_t i = 0; i < r->evidence.size(); ++i) {
        const Evidence& e = r->evidence[i];
        const auto& p = e.region.pose.position;
        const std::string box = e.region.box_3d ? CentreText(*e.region.box_3d) : "-";
        std::snprintf(
            line, sizeof line,
            "%-3zu %-16s %-14.14s %5.2f %-14.14s %-24.24s %5u  (%.2f, %.2f, %.2f) -> %s\n", i + 1,
            std::string(ToString(e.tier)).c_str(), e.query.c_str(), e.similarity,
            e.region.label.c_str(), e.region.episode_id.c_str(), e.region.step, p.x(), p.y(), p.z(),
            box.c_str());
        t << line;
      }
    }
    t << StaleText(r->stale);
    if (!render_.empty()) {
      if (r->evidence.empty()) {
        return ctx.Fail(Status::NotFound("no evidence to render; nothing written to " + render_));
      }
      // The map of the best evidence's episode, with every evidence pose of that episode.
      const std::string& episode = r->evidence.front().region.episode_id;
      MapRequest req;
      req.include_png = true;
      for (const Evidence& e : r->evidence) {
        if (e.region.episode_id != episode) continue;
        req.highlight.push_back(e.region.pose);
        // What each sighting saw, named where it stood (once per place and label).
        if (!e.region.box_3d) continue;
        const MapMark mark{e.region.box_3d->centre(), e.region.label};
        const bool known = std::any_of(req.marks.begin(), req.marks.end(), [&](const MapMark& m) {
          return m.label == mark.label && (m.at - mark.at).head<2>().norm() < 0.5;
        });
        if (!known) req.marks.push_back(mark);
      }
      auto m = (*client)->GetMap(episode, req, ctx.Call());
      if (!m.ok()) return ctx.Fail(m.status());
      if (auto st = WriteFileBytes(render_, m->png); !st.ok()) return ctx.Fail(st);
      j["png"] = render_;
      t << "wrote " << render_ << " (map of " << episode << ", " << req.highlight.size()
        << " evidence poses)\n";
    }
    return ctx.Print(j, t.str());
  }

 private:
  GoalQuery query_;
  std::string render_;
};

}  // namespace

std::unique_ptr<Command> MakeQueryCommand() { return std::make_unique<QueryCommand>(); }

}  // namespace himm::ctl
