#include "himm/server/remote_reasoner.h"

#include <spdlog/spdlog.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "himm/common/image_codec.h"
#include "himm/common/text.h"
#include "http_client.h"
#include "prompts.h"

namespace himm::server {

namespace {

using nlohmann::json;

const json kString = {{"type", "string"}};
const json kStrings = {{"type", "array"}, {"items", {{"type", "string"}}}};

class RemoteReasoner final : public Reasoner {
 public:
  explicit RemoteReasoner(std::unique_ptr<ChatClient> chat) : chat_(std::move(chat)) {}

  std::string_view name() const override { return "remote"; }
  bool SeesImages(std::string_view) const override { return true; }

  Result<Decomposition> Decompose(const std::string& instruction) override {
    static const json schema = ObjectSchema({{"target_object", kString},
                                             {"relative_objects", kStrings},
                                             {"relative_areas", kStrings},
                                             {"attributes", kStrings}});
    HIMM_ASSIGN_OR_RETURN(json a,
                          chat_->Ask("decompose", {{"instruction", instruction}}, {}, schema));
    Decomposition d;
    d.target_object = a["target_object"].get<std::string>();
    d.relative_objects = a["relative_objects"].get<std::vector<std::string>>();
    d.relative_areas = a["relative_areas"].get<std::vector<std::string>>();
    d.attributes = a["attributes"].get<std::vector<std::string>>();
    return d;
  }

  Result<PlaceVerdict> VerifyPlace(const View& current, const View& recalled,
                                   float similarity) override {
    static const json schema =
        ObjectSchema({{"same_place", {{"type", "boolean"}}}, {"reason", kString}});
    HIMM_ASSIGN_OR_RETURN(json a, chat_->Ask("verify_place",
                                             {{"recalled_episode", recalled.episode_id},
                                              {"recalled_step", std::to_string(recalled.step)},
                                              {"similarity", Fixed(similarity)}},
                                             {current.rgb, recalled.rgb}, schema));
    return PlaceVerdict{a["same_place"].get<bool>(), a["reason"].get<std::string>()};
  }

  Result<ExploreDecision> DecideExplore(const ExploreInput& in) override {
    static const json schema =
        ObjectSchema({{"explore", {{"type", "boolean"}}}, {"reason", kString}});
    std::ostringstream evidence, stale;
    for (const Evidence& e : in.evidence) {
      evidence << "- " << ToString(e.tier) << " '" << e.query << "': '" << e.region.label
               << "' at step " << e.region.step << ", similarity " << Fixed(e.similarity);
      if (e.object) {
        evidence << ", object " << e.object->instance.id << " " << ToString(e.object->state)
                 << " (confidence " << Fixed(e.object->confidence) << ", last seen "
                 << FormatUtc(e.object->instance.last_seen_ns) << ")";
      }
      evidence << "\n";
    }
    if (in.evidence.empty()) evidence << "(nothing)\n";
    for (const Evidence& e : in.stale) {
      stale << "- '" << e.region.label << "' at step " << e.region.step << " of episode "
            << e.region.episode_id << ": " << e.stale_reason << "\n";
    }
    if (in.stale.empty()) stale << "(nothing)\n";
    HIMM_ASSIGN_OR_RETURN(
        json a, chat_->Ask("decide_explore",
                           {{"instruction", in.instruction},
                            {"target_object", in.decomposition.target_object},
                            {"recalled_episode",
                             in.recalled_episode_id.empty() ? "(none)" : in.recalled_episode_id},
                            {"evidence", evidence.str()},
                            {"stale", stale.str()}},
                           in.evidence_images, schema));
    return ExploreDecision{a["explore"].get<bool>(), a["reason"].get<std::string>()};
  }

  // The episode's reasoning log, a line per step.
  static std::string StepLog(const ExtractionInput& in) {
    std::ostringstream log;
    for (const auto& s : in.steps) {
      const Observation& o = s.observation;
      log << "step " << o.step << " [" << ToString(o.cognitive_state) << "] at ("
          << Fixed(o.pose.position.x()) << ", " << Fixed(o.pose.position.y())
          << "): " << (o.decision_log.empty() ? "-" : o.decision_log) << "\n";
    }
    return log.str();
  }

  Result<Workflow> WritePseudocode(const ExtractionInput& in) override {
    static const json schema =
        ObjectSchema({{"pseudocode", kString}, {"variables", kStrings}, {"functions", kStrings}});
    auto check = [](const json& a) -> Status {
      if (a["functions"].empty()) return Status::InvalidArgument("P names no function");
      for (const char* list : {"variables", "functions"}) {
        for (const auto& name : a[list]) {
          if (!IsSymbolName(name.get<std::string>())) {
            return Status::InvalidArgument("'" + name.get<std::string>() + "' is not a name");
          }
        }
      }
      return Status::Ok();
    };
    HIMM_ASSIGN_OR_RETURN(
        json a,
        chat_->Ask("write_pseudocode", {{"question", in.episode.instruction}, {"log", StepLog(in)}},
                   {}, schema, check));
    Workflow w;
    w.pseudocode = a["pseudocode"].get<std::string>();
    w.variables = a["variables"].get<std::vector<std::string>>();
    w.functions = a["functions"].get<std::vector<std::string>>();
    return w;
  }

  Result<std::vector<RuleDraft>> ExtractRules(const ExtractionInput& in) override {
    static const json kRule =
        ObjectSchema({{"key", kString},
                      {"form", kString},
                      {"when", kString},
                      {"then", kString},
                      {"steps", {{"type", "array"}, {"items", {{"type", "integer"}}}}}});
    static const json schema = ObjectSchema({{"rules", {{"type", "array"}, {"items", kRule}}}});
    std::ostringstream deviations;
    std::vector<Image> images;
    for (uint32_t t : in.deviations.deviations) {
      if (t >= in.steps.size()) continue;
      const Observation& o = in.steps[t].observation;
      deviations << "- step " << o.step << ": " << Fixed(in.h[t]) << " m off the path\n";
      if (!o.rgb.empty()) images.push_back(o.rgb);
    }
    auto check = [&in](const json& a) -> Status {
      for (const auto& r : a["rules"]) {
        if (!in.workflow.Has(r["key"].get<std::string>())) {
          return Status::InvalidArgument("rule key '" + r["key"].get<std::string>() +
                                         "' is not a variable or function of P");
        }
        if (auto form = ParseRuleForm(r["form"].get<std::string>()); !form.ok()) {
          return form.status();
        }
      }
      return Status::Ok();
    };
    HIMM_ASSIGN_OR_RETURN(
        json a,
        chat_->Ask("extract_rules",
                   {{"pseudocode", in.workflow.pseudocode},
                    {"question", in.episode.instruction},
                    {"category", in.episode.category.empty() ? "-" : in.episode.category},
                    {"ground_truth_answer",
                     in.episode.ground_truth_answer.empty() ? "-" : in.episode.ground_truth_answer},
                    {"answer", in.episode.outcome.answer.empty() ? "-" : in.episode.outcome.answer},
                    {"threshold", Fixed(in.deviations.threshold)},
                    {"deviations", deviations.str().empty() ? "(none)\n" : deviations.str()},
                    {"log", StepLog(in)}},
                   images, schema, check));
    std::vector<RuleDraft> out;
    for (const auto& r : a["rules"]) {
      RuleDraft d;
      d.key = r["key"];
      d.form = *ParseRuleForm(r["form"].get<std::string>());  // checked above
      d.when = r["when"];
      d.then = r["then"];
      for (const auto& s : r["steps"]) d.steps.push_back(s.get<uint32_t>());
      out.push_back(std::move(d));
    }
    return out;
  }

  Result<FrontierChoice> ChooseFrontiers(const FrontierInput& in) override {
    static const json schema = ObjectSchema(
        {{"keep", {{"type", "array"}, {"items", {{"type", "integer"}}}}}, {"reason", kString}});
    std::ostringstream frontiers, poses;
    std::set<int64_t> ids;
    for (const Frontier& f : in.frontiers) {
      frontiers << "- " << f.id << ": " << Fixed(f.point.x()) << ", " << Fixed(f.point.y()) << "\n";
      ids.insert(f.id);
    }
    for (const Pose& p : in.recalled_poses) {
      poses << "- " << Fixed(p.position.x()) << ", " << Fixed(p.position.y()) << "\n";
    }
    const std::string rule =
        in.explore ? (in.target_gone.empty()
                          ? ""
                          : "Memory sent the robot to the target, but " + in.target_gone + ". ") +
                         "Keep the frontiers that lead to regions unexplored in both maps."
                   : "The target is known from memory: keep only frontiers that are still worth "
                     "visiting given the recalled poses; the robot will head for the target.";
    std::vector<Image> images;
    if (!in.current_png.empty()) images.push_back({ImageEncoding::kPng, in.current_png});
    if (!in.recalled_png.empty()) images.push_back({ImageEncoding::kPng, in.recalled_png});
    auto check_ids = [&](const json& a) -> Status {
      for (const auto& id : a["keep"]) {
        if (!ids.contains(id.get<int64_t>())) {
          return Status::InvalidArgument("answer keeps frontier " + id.dump() +
                                         ", which is not on the map");
        }
      }
      return Status::Ok();
    };
    HIMM_ASSIGN_OR_RETURN(
        json a, chat_->Ask("choose_frontiers",
                           {{"instruction", in.instruction},
                            {"explore", in.explore ? "1 (yes)" : "0 (no)"},
                            {"frontiers", frontiers.str().empty() ? "(none)\n" : frontiers.str()},
                            {"recalled_poses", poses.str().empty() ? "(none)\n" : poses.str()},
                            {"rule", rule}},
                           images, schema, check_ids));
    FrontierChoice c;
    for (const auto& id : a["keep"]) c.keep.push_back(id.get<uint32_t>());
    c.reason = a["reason"].get<std::string>();
    return c;
  }

 private:
  const std::unique_ptr<ChatClient> chat_;
};

// Sends each decision where the routes say, falling back or failing as configured.
class RoutedReasoner final : public Reasoner {
 public:
  RoutedReasoner(std::unique_ptr<Reasoner> builtin, std::unique_ptr<Reasoner> remote,
                 ReasonerRoutes routes)
      : builtin_(std::move(builtin)), remote_(std::move(remote)), routes_(std::move(routes)) {}

  std::string_view name() const override { return "router"; }
  // The routes, and the remote decisions' outcomes: WARN while the latest failed (the
  // built-in reasoner answered if on_remote_failure is fallback), ERROR from three in a row.
  void Report(ComponentHealth& h) const override {
    h.Add("backend", remote_ ? "remote, routed" : "builtin");
    for (const auto& [decision, route] : {std::pair{"decompose", &routes_.decompose},
                                          {"verify_place", &routes_.verify_place},
                                          {"decide_explore", &routes_.decide_explore},
                                          {"choose_frontiers", &routes_.choose_frontiers},
                                          {"extract_rules", &routes_.extract_rules}}) {
      h.Add(std::string("route ") + decision, remote_ ? *route : std::string("builtin"));
    }
    if (!remote_) return;
    h.Add("on remote failure", routes_.on_remote_failure);
    h.Add("fallbacks", fallbacks_.load());
    remote_health_.Report(h);
  }
  bool SeesImages(std::string_view decision) const override {
    return remote_ && RouteOf(decision) == "remote" && remote_->SeesImages(decision);
  }

  Result<Decomposition> Decompose(const std::string& instruction) override {
    return Route<Decomposition>(routes_.decompose, "decompose",
                                [&](Reasoner& r) { return r.Decompose(instruction); });
  }
  Result<PlaceVerdict> VerifyPlace(const View& current, const View& recalled,
                                   float similarity) override {
    return Route<PlaceVerdict>(routes_.verify_place, "verify_place", [&](Reasoner& r) {
      return r.VerifyPlace(current, recalled, similarity);
    });
  }
  Result<ExploreDecision> DecideExplore(const ExploreInput& in) override {
    return Route<ExploreDecision>(routes_.decide_explore, "decide_explore",
                                  [&](Reasoner& r) { return r.DecideExplore(in); });
  }
  Result<FrontierChoice> ChooseFrontiers(const FrontierInput& in) override {
    return Route<FrontierChoice>(routes_.choose_frontiers, "choose_frontiers",
                                 [&](Reasoner& r) { return r.ChooseFrontiers(in); });
  }
  Result<Workflow> WritePseudocode(const ExtractionInput& in) override {
    return Route<Workflow>(routes_.extract_rules, "write_pseudocode",
                           [&](Reasoner& r) { return r.WritePseudocode(in); });
  }
  Result<std::vector<RuleDraft>> ExtractRules(const ExtractionInput& in) override {
    return Route<std::vector<RuleDraft>>(routes_.extract_rules, "extract_rules",
                                         [&](Reasoner& r) { return r.ExtractRules(in); });
  }

 private:
  const std::string& RouteOf(std::string_view decision) const {
    if (decision == "decompose") return routes_.decompose;
    if (decision == "verify_place") return routes_.verify_place;
    if (decision == "decide_explore") return routes_.decide_explore;
    if (decision == "choose_frontiers") return routes_.choose_frontiers;
    return routes_.extract_rules;  // extract_rules and write_pseudocode
  }

  template <typename T, typename Fn>
  Result<T> Route(const std::string& route, const char* decision, Fn&& fn) {
    if (route != "remote" || !remote_) return fn(*builtin_);
    Result<T> r = fn(*remote_);
    remote_health_.Record(r.status());
    if (r.ok() || routes_.on_remote_failure == "fail") {
      if (!r.ok()) return r.status().WithContext("remote reasoner, " + std::string(decision));
      return r;
    }
    spdlog::warn("event=reasoner_fallback decision={} reason=\"{}\"", decision,
                 r.status().ToString());
    ++fallbacks_;
    return fn(*builtin_);
  }

  std::unique_ptr<Reasoner> builtin_, remote_;
  const ReasonerRoutes routes_;
  CallHealth remote_health_;
  std::atomic<uint64_t> fallbacks_{0};
};

}  // namespace

Result<std::unique_ptr<Reasoner>> MakeRemoteReasoner(ChatEndpoint endpoint) {
  HIMM_ASSIGN_OR_RETURN(
      auto chat, ChatClient::Make(std::move(endpoint),
                                  {"decompose", "verify_place", "decide_explore",
                                   "choose_frontiers", "write_pseudocode", "extract_rules"}));
  return std::unique_ptr<Reasoner>(new RemoteReasoner(std::move(chat)));
}

std::unique_ptr<Reasoner> MakeRoutedReasoner(std::unique_ptr<Reasoner> builtin,
                                             std::unique_ptr<Reasoner> remote,
                                             ReasonerRoutes routes) {
  return std::make_unique<RoutedReasoner>(std::move(builtin), std::move(remote), std::move(routes));
}

}  // namespace himm::server
