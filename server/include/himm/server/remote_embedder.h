#pragma once

// A client of an OpenAI-compatible embeddings endpoint (POST {base_url}/embeddings), for text
// spaces such as MiniLM served by vLLM, Ollama (:11434/v1) or llama.cpp's server. Every reply
// is checked: one embedding per input, each index once, the declared dimension, finite values.
// Failed calls are retried on 5xx, timeouts and refused connections. Thread-safe.

#include <memory>
#include <string>
#include <vector>

#include "himm/common/status.h"

namespace himm::server {

struct EmbeddingEndpoint {
  // Base URL up to and including /v1. Default: http://127.0.0.1:8000/v1 (vLLM).
  std::string base_url = "http://127.0.0.1:8000/v1";
  // Model name sent in the request. Default: sentence-transformers/all-MiniLM-L6-v2.
  std::string model = "sentence-transformers/all-MiniLM-L6-v2";
  // Dimension every returned vector must have. Default: 384.
  uint32_t dimension = 384;
  // Environment variable holding the API key (sent as a Bearer token when set); the key is
  // never read from a configuration file. Default: OPENAI_API_KEY.
  std::string api_key_env = "OPENAI_API_KEY";
  // Deadline of one HTTP attempt. Default: 10000 ms.
  int timeout_ms = 10000;
  // Attempts per call. Default: 3.
  int max_attempts = 3;
};

class RemoteEmbedder {
 public:
  // INVALID_ARGUMENT for a URL that is not http(s)://.
  static Result<std::unique_ptr<RemoteEmbedder>> Create(EmbeddingEndpoint endpoint);
  ~RemoteEmbedder();

  // One vector per text, in order. UNAVAILABLE when the endpoint cannot be reached,
  // DEADLINE_EXCEEDED on time-out, FAILED_PRECONDITION / INVALID_ARGUMENT for a 4xx with the
  // endpoint's message, INTERNAL for a malformed reply.
  Result<std::vector<std::vector<float>>> EmbedTexts(const std::vector<std::string>& texts) const;

 private:
  explicit RemoteEmbedder(EmbeddingEndpoint endpoint);
  Result<std::vector<std::vector<float>>> Attempt(const std::string& body, size_t count) const;
  EmbeddingEndpoint endpoint_;
};

}  // namespace himm::server
