#pragma once

// Text embedding per embedding space: what goal queries and region labels are embedded with.
// A space's provider decides: "builtin" for himm-text-v1 (offline, deterministic), the name
// of a configured embeddings endpoint for model spaces (MiniLM or CLIP's text tower behind
// an OpenAI-compatible /v1/embeddings), "client" when only clients send vectors of it.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/server/remote_embedder.h"

namespace himm::server {

// An embeddings endpoint as configured: a name spaces refer to in their provider.
struct NamedEndpoint {
  std::string name;
  EmbeddingEndpoint endpoint;  // its dimension is taken from the space that uses it
};

// Thread-safe after construction.
class TextEmbedders {
 public:
  // INVALID_ARGUMENT when a space names an endpoint that is not configured, or asks the
  // built-in provider for a space it does not implement.
  static Result<std::unique_ptr<TextEmbedders>> Create(const std::vector<EmbeddingSpace>& spaces,
                                                       const std::vector<NamedEndpoint>& endpoints);

  // Whether text can be embedded into `space` here.
  bool CanEmbed(const std::string& space) const { return providers_.count(space) != 0; }
  // One vector per text, in order. FAILED_PRECONDITION for a space text cannot be embedded
  // into here; the endpoint's errors otherwise.
  Result<std::vector<std::vector<float>>> Embed(const std::string& space,
                                                const std::vector<std::string>& texts) const;

 private:
  // A null embedder is the built-in himm-text-v1.
  std::map<std::string, std::unique_ptr<RemoteEmbedder>> providers_;
};

}  // namespace himm::server
