// himmctl objects list | show: the object instances himmd keeps per environment, with their
// state, sightings and absences; `show` can render the history on a map.

#include <cstdio>
#include <sstream>

#include "command.h"
#include "format.h"
#include "himm/common/episode_format.h"
#include "himm/common/json_codec.h"

namespace himm::ctl {
namespace {

// "red sofa" from the category and its attributes.
std::string Named(const ObjectInstance& o) {
  return o.attributes.empty() ? o.label : JoinWords(o.attributes) + " " + o.label;
}

class ObjectsListCommand final : public Command {
 public:
  std::string group() const override { return "objects"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand("list", "List an environment's object instances and states");
    app->add_option("ENVIRONMENT", filter_.environment_id, "Environment id")->required();
    app->add_option("--label", filter_.label, "Only this category, attributes first: \"red sofa\"");
    app->add_option("--state", state_, "Only instances in this state")
        ->check(CLI::IsMember({"present", "absent", "uncertain"}));
    return app;
  }
  int Run(Context& ctx) override {
    if (!state_.empty()) filter_.state = *ParseObjectState(state_);
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto list = (*client)->ListObjects(filter_, ctx.Call());
    if (!list.ok()) return ctx.Fail(list.status());
    nlohmann::json j = {{"assessed_ns", list->assessed_ns}, {"objects", nlohmann::json::array()}};
    std::ostringstream text;
    char line[512];
    std::snprintf(line, sizeof line, "%-6s %-24s %-9s %5s %-20s %5s %5s  %s\n", "ID", "OBJECT",
                  "STATE", "CONF", "SINCE", "SEEN", "GONE", "LAST BOX CENTRE");
    text << line;
    for (const ObjectReport& r : list->objects) {
      j["objects"].push_back(ObjectJson(r));
      std::snprintf(line, sizeof line, "%-6lld %-24s %-9s %5.2f %-20s %5u %5u  %s\n",
                    static_cast<long long>(r.instance.id), Named(r.instance).c_str(),
                    std::string(ToString(r.state)).c_str(), r.confidence,
                    FormatUtc(r.state_since_ns).c_str(), r.instance.sightings, r.instance.absences,
                    CentreText(r.instance.box).c_str());
      text << line;
    }
    if (list->objects.empty()) text.str("no object instances\n");
    return ctx.Print(j, text.str());
  }

 private:
  ObjectFilter filter_;
  std::string state_;
};

class ObjectsShowCommand final : public Command {
 public:
  std::string group() const override { return "objects"; }
  CLI::App* Register(CLI::App& parent) override {
    auto* app = parent.add_subcommand(
        "show", "Show an object instance's sightings and absences; --png renders them on a map");
    app->add_option("ID", id_, "Object id (from objects list)")->required();
    app->add_option("--png", png_,
                    "Write the map of its latest evidence's episode, the camera poses of its "
                    "history drawn in red, to this PNG");
    return app;
  }
  int Run(Context& ctx) override {
    auto client = ctx.Client();
    if (!client.ok()) return ctx.Fail(client.status());
    auto h = (*client)->GetObject(id_, !png_.empty(), ctx.Call());
    if (!h.ok()) return ctx.Fail(h.status());
    nlohmann::json j = ObjectJson(h->object);
    j["events"] = nlohmann::json::array();
    std::ostringstream text;
    const ObjectReport& r = h->object;
    char confidence[16];
    std::snprintf(confidence, sizeof confidence, "%.2f", r.confidence);
    text << "object " << r.instance.id << ": " << Named(r.instance) << " in "
         << r.instance.environment_id << ", " << ToString(r.state) << " since "
         << FormatUtc(r.state_since_ns) << " (confidence " << confidence << "); "
         << r.instance.sightings << " sightings, " << r.instance.absences
         << " absences since the last\n";
    for (const ObjectEvent& e : h->events) {
      j["events"].push_back({{"kind", e.absent ? "absent" : "seen"},
                             {"episode_id", e.episode_id},
                             {"step", e.step},
                             {"stamp_ns", e.stamp_ns},
                             {"pose", ToJson(e.pose)},
                             {"box", ToJson(e.box)}});
      text << "  " << FormatUtc(e.stamp_ns) << "  " << (e.absent ? "absent" : "seen  ") << "  "
           << e.episode_id << " step " << e.step;
      if (!e.absent) text << "  box centre " << CentreText(e.box);
      text << "\n";
    }
    if (!png_.empty()) {
      if (h->png.empty()) return ctx.Fail(Status::NotFound("himmd rendered no map"));
      if (auto st = WriteFileBytes(png_, h->png); !st.ok()) return ctx.Fail(st);
      j["png"] = png_;
      j["map_episode_id"] = h->map_episode_id;
      text << "wrote " << png_ << " (the map of " << h->map_episode_id << ")\n";
    }
    return ctx.Print(j, text.str());
  }

 private:
  int64_t id_ = 0;
  std::string png_;
};

}  // namespace

std::unique_ptr<Command> MakeObjectsListCommand() { return std::make_unique<ObjectsListCommand>(); }
std::unique_ptr<Command> MakeObjectsShowCommand() { return std::make_unique<ObjectsShowCommand>(); }

}  // namespace himm::ctl
