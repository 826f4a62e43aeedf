#pragma once

// Structured questions to an OpenAI-compatible chat-completions endpoint (POST
// {base_url}/chat/completions): a system and a user message from a versioned prompt template
// (server/prompts/<name>.v1.txt), images as base64 data URLs (content parts of type
// image_url), and response_format json_schema (strict). Every answer is checked against the
// schema and an optional check; a malformed answer is asked again, up to max_attempts, and so
// are transport failures and 5xx. Calls in flight are bounded by max_concurrency; each HTTP
// attempt has timeout_ms. Used by the remote reasoner and by the LLM-Match judge.

#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"

namespace himm::server {

struct ChatEndpoint {
  // Base URL up to and including /v1. Default: http://127.0.0.1:8000/v1 (vLLM).
  std::string base_url = "http://127.0.0.1:8000/v1";
  // Model name sent with each request. Default: Qwen/Qwen2.5-VL-7B-Instruct.
  std::string model = "Qwen/Qwen2.5-VL-7B-Instruct";
  // Environment variable holding the API key (a Bearer token when set). Default:
  // OPENAI_API_KEY.
  std::string api_key_env = "OPENAI_API_KEY";
  // Deadline of one HTTP attempt. Default: 60000 ms.
  int timeout_ms = 60000;
  // Attempts per decision (malformed answers, 5xx, time-outs). Default: 3.
  int max_attempts = 3;
  // Decisions in flight at once; more wait. Default: 4.
  int max_concurrency = 4;
  // Directory to read prompt templates from instead of the compiled-in ones. Default: empty.
  std::string prompt_dir;
};

std::string_view ChatPromptVersion();  // "v1": the template generation requests use

// Checks `v` against the subset of JSON Schema the answers use: type (object, array, string,
// boolean, integer), properties, required, additionalProperties false, items; integers may
// carry minimum and maximum.
Status CheckSchema(const nlohmann::json& v, const nlohmann::json& schema,
                   const std::string& at = "");
// An object schema: these properties, all required, no others.
nlohmann::json ObjectSchema(nlohmann::json properties);

// The answer in a chat-completions reply body: choices[0].message.content parsed as JSON
// and checked against `schema` and `check`. INVALID_ARGUMENT (naming what is wrong) for
// anything else; never throws, whatever the body holds.
Result<nlohmann::json> ParseChatAnswer(
    const std::string& body, const nlohmann::json& schema,
    const std::function<Status(const nlohmann::json&)>& check = nullptr);

class ChatClient {
 public:
  // A client asking with the templates "<name>.<version>.txt" of `names` (from
  // endpoint.prompt_dir when set, else compiled in). INVALID_ARGUMENT for a bad URL or a
  // missing or broken template.
  static Result<std::unique_ptr<ChatClient>> Make(ChatEndpoint endpoint,
                                                  const std::vector<std::string>& names);
  ~ChatClient();

  // Asks with template `name`, its {{placeholders}} filled from `values`, until an answer
  // passes `schema` and `check` or the attempts run out.
  Result<nlohmann::json> Ask(const std::string& name,
                             const std::map<std::string, std::string>& values,
                             const std::vector<Image>& images, const nlohmann::json& schema,
                             const std::function<Status(const nlohmann::json&)>& check = nullptr);
  const ChatEndpoint& endpoint() const;

 private:
  struct Impl;
  explicit ChatClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace himm::server
