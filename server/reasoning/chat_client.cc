#include "himm/server/chat_client.h"

#include <spdlog/spdlog.h>

#include <semaphore>

#include "himm/common/image_codec.h"
#include "himm/common/json_codec.h"
#include "http_client.h"
#include "prompts.h"

namespace himm::server {

using nlohmann::json;

std::string_view ChatPromptVersion() { return "v1"; }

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
  if (type == "integer") {
    if (!v.is_number_integer()) return bad("is not an integer");
    if (schema.contains("minimum") && v.get<int64_t>() < schema["minimum"].get<int64_t>()) {
      return bad("is below " + schema["minimum"].dump());
    }
    if (schema.contains("maximum") && v.get<int64_t>() > schema["maximum"].get<int64_t>()) {
      return bad("is above " + schema["maximum"].dump());
    }
  }
  return Status::Ok();
}

json ObjectSchema(json properties) {
  json required = json::array();
  for (const auto& [key, value] : properties.items()) required.push_back(key);
  return {{"type", "object"},
          {"properties", std::move(properties)},
          {"required", std::move(required)},
          {"additionalProperties", false}};
}

struct ChatClient::Impl {
  Impl(ChatEndpoint e, std::map<std::string, Prompt> prompts)
      : e_(std::move(e)), prompts_(std::move(prompts)), slots_(std::max(1, e_.max_concurrency)) {}

  // One decision: the request built from the template, sent until an answer passes the
  // schema and `check`, or the attempts run out.
  Result<json> Ask(const std::string& decision, const std::map<std::string, std::string>& values,
                   const std::vector<Image>& images, const json& schema,
                   const std::function<Status(const json&)>& check) {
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
    const std::string text = DumpJson(body);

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
      auto answer = ParseChatAnswer(reply->body, schema, check);
      if (answer.ok()) return answer;
      last = answer.status().WithContext("model " + e_.model + " gave a malformed " + decision +
                                         " answer");
      spdlog::warn("event=reasoner_malformed decision={} attempt={} reason=\"{}\"", decision,
                   attempt + 1, last.message());
    }
    return last;
  }

  const ChatEndpoint e_;
  const std::map<std::string, Prompt> prompts_;
  std::counting_semaphore<> slots_;
};

Result<json> ParseChatAnswer(const std::string& body, const json& schema,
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

Result<std::unique_ptr<ChatClient>> ChatClient::Make(ChatEndpoint endpoint,
                                                     const std::vector<std::string>& names) {
  HIMM_ASSIGN_OR_RETURN(endpoint.base_url, NormalizeBaseUrl(std::move(endpoint.base_url), "chat"));
  std::map<std::string, Prompt> prompts;
  for (const std::string& name : names) {
    const std::string file = name + "." + std::string(ChatPromptVersion()) + ".txt";
    HIMM_ASSIGN_OR_RETURN(prompts[name], LoadPrompt(file, endpoint.prompt_dir));
  }
  return std::unique_ptr<ChatClient>(
      new ChatClient(std::make_unique<Impl>(std::move(endpoint), std::move(prompts))));
}

ChatClient::ChatClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ChatClient::~ChatClient() = default;

Result<json> ChatClient::Ask(const std::string& name,
                             const std::map<std::string, std::string>& values,
                             const std::vector<Image>& images, const json& schema,
                             const std::function<Status(const json&)>& check) {
  return impl_->Ask(name, values, images, schema, check);
}

const ChatEndpoint& ChatClient::endpoint() const { return impl_->e_; }

}  // namespace himm::server
