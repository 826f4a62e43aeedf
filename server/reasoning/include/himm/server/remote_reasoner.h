#pragma once

// The reasoner over an OpenAI-compatible chat-completions endpoint (POST
// {base_url}/chat/completions): GPT-4o, Qwen2.5-VL on vLLM (:8000/v1), Ollama (:11434/v1).
// Each decision is one request: a system and a user message from the decision's prompt
// template, the images as base64 data URLs (content parts of type image_url), and
// response_format json_schema (strict) with the decision's schema. Every answer is checked
// against that schema (and against the inputs: frontier ids must exist); a malformed answer
// is asked again, up to max_attempts. Transport failures and 5xx are retried too. Calls in
// flight are bounded by max_concurrency; each HTTP attempt has timeout_ms.

#include <memory>
#include <semaphore>
#include <string>

#include "himm/server/chat_client.h"
#include "himm/server/reasoner.h"

namespace himm::server {

// INVALID_ARGUMENT for a bad URL or a missing or broken prompt template.
Result<std::unique_ptr<Reasoner>> MakeRemoteReasoner(ChatEndpoint endpoint);

// Which backend takes each decision, and what a remote failure does.
struct ReasonerRoutes {
  // "builtin" or "remote", per decision. Default: builtin everywhere.
  std::string decompose = "builtin";
  std::string verify_place = "builtin";
  std::string decide_explore = "builtin";
  std::string choose_frontiers = "builtin";
  std::string extract_rules = "builtin";
  // "fallback": a failed remote decision is taken by the built-in reasoner (logged);
  // "fail": the request fails with the remote error. Default: fallback.
  std::string on_remote_failure = "fallback";
};

// A reasoner that sends each decision to `builtin` or `remote` (may be null when no route
// names it) as `routes` say.
std::unique_ptr<Reasoner> MakeRoutedReasoner(std::unique_ptr<Reasoner> builtin,
                                             std::unique_ptr<Reasoner> remote,
                                             ReasonerRoutes routes);

}  // namespace himm::server
