#include "himm/server/remote_reasoner.h"

#include <spdlog/spdlog.h>

#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "himm/common/image_codec.h"
#include "http_client.h"
#include "prompts.h"

namespace himm::server {

std::string_view ChatPromptVersion() { return "v1"; }

namespace {

using nlohmann::json;

// Checks `v` against the subset of JSON Schema the decisions use: type (object, array,
// string, boolean, integer), properties, required, additionalProperties false, items.
Status CheckSchema(const json& v, const json& schema, const std::string& at) {
  const std::string type = schema.value("type", "");
  auto bad = [&](const std::string& what) {
    return Status::InvalidArgument((at.empty() ? "answer" : at) + " " + what);
  };
  if (type == "object") {
    if (!v.is_object()) return bad("is not an object");
    const json props = schema.value("properties", json::object());
    for (const auto& r : schema.value("required", json::array())) {
      if (!v.contains(r.get<std::string>())) return bad("lacks '" + r.get<std::string>() + "'");
    }
    for (const auto& [key, value] : v.items()) {
      if (!props.contains(key)) return bad("has an unexpected field '" + key + "'");
      HIMM_RETURN_IF_ERROR(CheckSchema(value, props[key], at + (at.empty() ? "" : ".") + key));
    }
    return Status::Ok();
  }
  if (type == "array") {
    if (!v.is_array()) return bad("is not an array");
    for (size_t i = 0; i < v.size(); ++i) {
      HIMM_RETURN_IF_ERROR(CheckSchema(v[i], schema["items"], at + "[" + std::to_string(i) + "]"));
    }
    return Status::Ok();
  }
  if (type == "string" && !v.is_string()) return bad("is not a string");
  if (type == "boolean" && !v.is_boolean()) return bad("is not a boolean");
  if (type == "integer" && !v.is_number_integer()) return bad("is not an integer");
  return Status::Ok();
}

json Object(json properties) {
  json required = json::array();
  for (const auto& [key, value] : properties.items()) required.push_back(key);
  return {{"type", "object"},
          {"properties", std::move(properties)},
          {"required", std::move(required)},
          {"additionalProperties", false}};
}

const json kString = {{"type", "string"}};
const json kStrings = {{"type", "array"}, {"items", {{"type", "string"}}}};

std::string Fixed(double v) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(2);
  s << v;
  return s.str();
}

class RemoteReasoner final : public Reasoner {
 public:
  RemoteReasoner(ChatEndpoint e, std::map<std::string, Prompt> prompts)
      : e_(std::move(e)), prompts_(std::move(prompts)), slots_(std::max(1, e_.max_concurrency)) {}

  std::string_view name() const override { return "remote"; }
  bool SeesImages(std::string_view) const override { return true; }

  Result<Decomposition> Decompose(const std::string& instruction) override {
    static const json schema = Object({{"target_object", kString},
                                       {"relative_objects", kStrings},
                                       {"relative_areas", kStrings},
                                       {"attributes", kStrings}});
    HIMM_ASSIGN_OR_RETURN(json a, Ask("decompose", {{"instruction", instruction}}, {}, schema));
    Decomposition d;
    d.target_object = a["target_object"].get<std::string>();
    d.relative_objects = a["relative_objects"].get<std::vector<std::string>>();
    d.relative_areas = a["relative_areas"].get<std::vector<std::string>>();
    d.attributes = a["attributes"].get<std::vector<std::string>>();
    return d;
  }

  Result<PlaceVerdict> VerifyPlace(const View& current, const View& recalled,
                                   float similarity) override {
    static const json schema = Object({{"same_place", {{"type", "boolean"}}}, {"reason", kString}});
    HIMM_ASSIGN_OR_RETURN(json a, Ask("verify_place",
                                      {{"recalled_episode", recalled.episode_id},
                                       {"recalled_step", std::to_string(recalled.step)},
                                       {"similarity", Fixed(similarity)}},
                                      {current.rgb, recalled.rgb}, schema));
    return PlaceVerdict{a["same_place"].get<bool>(), a["reason"].get<std::string>()};
  }

  Result<ExploreDecision> DecideExplore(const ExploreInput& in) override {
    static const json schema = Object({{"explore", {{"type", "boolean"}}}, {"reason", kString}});
    std::ostringstream evidence;
    for (const Evidence& e : in.evidence) {
      evidence << "- " << ToString(e.tier) << " '" << e.query << "': '" << e.region.label
               << "' at step " << e.region.step << ", similarity " << Fixed(e.similarity) << "\n";
    }
    if (in.evidence.empty()) evidence << "(nothing)\n";
    HIMM_ASSIGN_OR_RETURN(json a,
                          Ask("decide_explore",
                              {{"instruction", in.instruction},
                               {"target_object", in.decomposition.target_object},
                               {"recalled_episode",
                                in.recalled_episode_id.empty() ? "(none)" : in.recalled_episode_id},
                               {"evidence", evidence.str()}},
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
        Object({{"pseudocode", kString}, {"variables", kStrings}, {"functions", kStrings}});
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
    HIMM_ASSIGN_OR_RETURN(json a, Ask("write_pseudocode",
                                      {{"question", in.episode.instruction}, {"log", StepLog(in)}},
                                      {}, schema, check));
    Workflow w;
    w.pseudocode = a["pseudocode"].get<std::string>();
    w.variables = a["variables"].get<std::vector<std::string>>();
    w.functions = a["functions"].get<std::vector<std::string>>();
    return w;
  }

  Result<std::vector<RuleDraft>> ExtractRules(const ExtractionInput& in) override {
    static const json kRule =
        Object({{"key", kString},
                {"form", kString},
                {"when", kString},
                {"then", kString},
                {"steps", {{"type", "array"}, {"items", {{"type", "integer"}}}}}});
    static const json schema = Object({{"rules", {{"type", "array"}, {"items", kRule}}}});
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
        Ask("extract_rules",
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
    static const json schema = Object(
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
        in.explore ? "Keep the frontiers that lead to regions unexplored in both maps."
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
        json a, Ask("choose_frontiers",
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
  // One decision: the request built from the template, sent until an answer passes the
  // schema and `check`, or the attempts run out.
  Result<json> Ask(const std::string& decision, const std::map<std::string, std::string>& values,
                   const std::vector<Image>& images, const json& schema,
                   const std::function<Status(const json&)>& check = nullptr) {
    const Prompt& prompt = prompts_.at(decision);
    HIMM_ASSIGN_OR_RETURN(std::string user, FillPrompt(prompt.user, values));
    json content = json::array({{{"type", "text"}, {"text", user}}});
    for (const Image& image : images) {
      HIMM_ASSIGN_OR_RETURN(std::string url, ImageDataUrl(image));
      content.push_back({{"type", "image_url"}, {"image_url", {{"url", url}}}});
    }
    const json body = {
        {"model", e_.model},
        {"temperature", 0},
        {"messages", json::array({{{"role", "system"}, {"content", prompt.system}},
                                  {{"role", "user"}, {"content", content}}})},
        {"response_format",
         {{"type", "json_schema"},
          {"json_schema", {{"name", decision}, {"strict", true}, {"schema", schema}}}}}};
    const std::string text = body.dump();

    slots_.acquire();
    struct Release {
      std::counting_semaphore<>& s;
      ~Release() { s.release(); }
    } release{slots_};
    Status last = Status::Unavailable("no attempt made");
    for (int attempt = 0; attempt < std::max(1, e_.max_attempts); ++attempt) {
      auto reply = PostJson(e_.base_url + "/chat/completions", text, e_.api_key_env, e_.timeout_ms);
      if (!reply.ok()) {
        last = reply.status();
        continue;  // transport failure or time-out: try again
      }
      if (reply->status != 200) {
        last = HttpStatusError(*reply, "chat endpoint", e_.api_key_env);
        if (last.code() == Code::kUnavailable) continue;
        return last;  // 4xx: asking again will not help
      }
      auto answer = Parse(reply->body, schema, check);
      if (answer.ok()) return answer;
      last = answer.status().WithContext("model " + e_.model + " gave a malformed " + decision +
                                         " answer");
      spdlog::warn("event=reasoner_malformed decision={} attempt={} reason=\"{}\"", decision,
                   attempt + 1, last.message());
    }
    return last;
  }

  static Result<json> Parse(const std::string& body, const json& schema,
                            const std::function<Status(const json&)>& check) {
    json answer;
    try {
      const json reply = json::parse(body);
      const std::string content = reply.at("choices").at(0).at("message").at("content");
      answer = json::parse(content);
    } catch (const json::exception& e) {
      return Status::InvalidArgument(std::string("no JSON answer: ") + e.what());
    }
    HIMM_RETURN_IF_ERROR(CheckSchema(answer, schema, ""));
    if (check) HIMM_RETURN_IF_ERROR(check(answer));
    return answer;
  }

  const ChatEndpoint e_;
  const std::map<std::string, Prompt> prompts_;
  std::counting_semaphore<> slots_;
};

// Sends each decision where the routes say, falling back or failing as configured.
class RoutedReasoner final : public Reasoner {
 public:
  RoutedReasoner(std::unique_ptr<Reasoner> builtin, std::unique_ptr<Reasoner> remote,
                 ReasonerRoutes routes)
      : builtin_(std::move(builtin)), remote_(std::move(remote)), routes_(std::move(routes)) {}

  std::string_view name() const override { return "router"; }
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
    if (r.ok() || routes_.on_remote_failure == "fail") {
      if (!r.ok()) return r.status().WithContext("remote reasoner, " + std::string(decision));
      return r;
    }
    spdlog::warn("event=reasoner_fallback decision={} reason=\"{}\"", decision,
                 r.status().ToString());
    return fn(*builtin_);
  }

  std::unique_ptr<Reasoner> builtin_, remote_;
  const ReasonerRoutes routes_;
};

}  // namespace

Result<std::unique_ptr<Reasoner>> MakeRemoteReasoner(ChatEndpoint endpoint) {
  HIMM_ASSIGN_OR_RETURN(endpoint.base_url, NormalizeBaseUrl(std::move(endpoint.base_url), "chat"));
  std::map<std::string, Prompt> prompts;
  for (const char* decision : {"decompose", "verify_place", "decide_explore", "choose_frontiers",
                               "write_pseudocode", "extract_rules"}) {
    const std::string file =
        std::string(decision) + "." + std::string(ChatPromptVersion()) + ".txt";
    HIMM_ASSIGN_OR_RETURN(prompts[decision], LoadPrompt(file, endpoint.prompt_dir));
  }
  return std::unique_ptr<Reasoner>(new RemoteReasoner(std::move(endpoint), std::move(prompts)));
}

std::unique_ptr<Reasoner> MakeRoutedReasoner(std::unique_ptr<Reasoner> builtin,
                                             std::unique_ptr<Reasoner> remote,
                                             ReasonerRoutes routes) {
  return std::make_unique<RoutedReasoner>(std::move(builtin), std::move(remote), std::move(routes));
}

}  // namespace himm::server
