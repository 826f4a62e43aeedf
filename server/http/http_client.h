#pragma once

// One JSON POST over libcurl, shared by the model clients (embeddings, chat completions):
// bearer key from an environment variable, a deadline, and the transport failures mapped to
// Status codes a caller can retry on (UNAVAILABLE, DEADLINE_EXCEEDED).

#include <string>

#include "himm/common/status.h"

namespace himm::server {

struct HttpReply {
  long status = 0;
  std::string body;
};

// POSTs `body` as application/json to `url`. Transport failures are errors; any HTTP status
// is a reply. Thread-safe.
Result<HttpReply> PostJson(const std::string& url, const std::string& body,
                           const std::string& api_key_env, int timeout_ms);

// `url` without trailing slashes; INVALID_ARGUMENT (naming `what`) unless http:// or https://.
Result<std::string> NormalizeBaseUrl(std::string url, const std::string& what);

// The "error.message" of an OpenAI-style error body, else the body's start.
std::string HttpErrorMessage(const std::string& body);

// Maps a non-200 reply to a Status: 5xx UNAVAILABLE (worth retrying), 401/403
// FAILED_PRECONDITION naming the key variable, others INVALID_ARGUMENT. `what` names the
// endpoint in messages ("embeddings endpoint").
Status HttpStatusError(const HttpReply& reply, const std::string& what,
                       const std::string& api_key_env);

}  // namespace himm::server
