#pragma once

// A client of an OpenAI-compatible embeddings endpoint (POST {base_url}/embeddings), for text
// spaces such as MiniLM served by vLLM, Ollama (:11434/v1) or llama.cpp's server, and for
// image spaces (CLIP) where the endpoint takes images: those get each image as a base64 data
// URL in `input`, with "modality": "image" (the form Infinity and CLIP servers with an OpenAI
// front take; plain OpenAI embeddings take no images). Every reply
// is checked: one embedding per input, each index once, the declared dimension, finite values.
// Failed calls are retried on 5xx, timeouts and refused connections. Thread-safe.

#include <memory>
#include <string>
#include <vector>

#include "himm/common/health.h"
#include "himm/common/status.h"
#include "himm/common/types.h"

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
  // Whether the endpoint embeds images (sent as data URLs). Default: false.
  bool images = false;
};

// The vectors of an embeddings reply body: exactly `count`, each index once, each of
// `dimension` finite values. INTERNAL naming what is wrong otherwise (`model` goes in the
// message); never throws, whatever the body holds.
Result<std::vector<std::vector<float>>> ParseEmbeddingsReply(const std::string& body, size_t count,
                                                             uint32_t dimension,
                                                             const std::string& model);

class RemoteEmbedder {
 public:
  // INVALID_ARGUMENT for a URL that is not http(s)://.
  static Result<std::unique_ptr<RemoteEmbedder>> Create(EmbeddingEndpoint endpoint);
  ~RemoteEmbedder();

  // One vector per text, in order. UNAVAILABLE when the endpoint cannot be reached,
  // DEADLINE_EXCEEDED on time-out, FAILED_PRECONDITION / INVALID_ARGUMENT for a 4xx with the
  // endpoint's message, INTERNAL for a malformed reply.
  Result<std::vector<std::vector<float>>> EmbedTexts(const std::vector<std::string>& texts) const;
  // One vector per JPEG or PNG image. FAILED_PRECONDITION when the endpoint is not configured
  // to take images; otherwise as EmbedTexts.
  Result<std::vector<std::vector<float>>> EmbedImages(const std::vector<Image>& images) const;
  const EmbeddingEndpoint& endpoint() const { return endpoint_; }
  // The outcomes of its calls (after retries), for /diagnostics.
  const CallHealth& health() const { return health_; }

 private:
  explicit RemoteEmbedder(EmbeddingEndpoint endpoint);
  Result<std::vector<std::vector<float>>> Call(const std::string& body, size_t count) const;
  Result<std::vector<std::vector<float>>> Attempt(const std::string& body, size_t count) const;
  EmbeddingEndpoint endpoint_;
  mutable CallHealth health_;
};

}  // namespace himm::server
