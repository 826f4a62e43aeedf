#include "himm/server/text_embedders.h"

#include <algorithm>

#include "himm/server/embedders.h"

namespace himm::server {

Result<std::unique_ptr<TextEmbedders>> TextEmbedders::Create(
    const std::vector<EmbeddingSpace>& spaces, const std::vector<NamedEndpoint>& endpoints) {
  auto out = std::unique_ptr<TextEmbedders>(new TextEmbedders());
  for (const EmbeddingSpace& s : spaces) {
    if (s.provider == "client" || s.provider.empty()) continue;
    if (s.provider == "builtin") {
      // The built-in image space is embedded from images, not text.
      if (s.name == kBuiltinImageSpace) continue;
      if (s.name != kBuiltinTextSpace || s.dimension != kBuiltinTextDimension) {
        return Status::InvalidArgument("embedding space '" + s.name +
                                       "': the builtin provider implements only " +
                                       std::string(kBuiltinTextSpace) + " (256) for text and " +
                                       std::string(kBuiltinImageSpace) + " (256) for images");
      }
      out->providers_[s.name] = nullptr;
      continue;
    }
    auto e = std::find_if(endpoints.begin(), endpoints.end(),
                          [&](const NamedEndpoint& n) { return n.name == s.provider; });
    if (e == endpoints.end()) {
      return Status::InvalidArgument("embedding space '" + s.name + "' names provider '" +
                                     s.provider +
                                     "', which is neither builtin, client nor a configured "
                                     "embedding_endpoints entry");
    }
    EmbeddingEndpoint endpoint = e->endpoint;
    endpoint.dimension = s.dimension;
    HIMM_ASSIGN_OR_RETURN(auto remote, RemoteEmbedder::Create(std::move(endpoint)));
    out->providers_[s.name] = std::move(remote);
  }
  return out;
}

Result<std::vector<std::vector<float>>> TextEmbedders::Embed(
    const std::string& space, const std::vector<std::string>& texts) const {
  auto it = providers_.find(space);
  if (it == providers_.end()) {
    return Status::FailedPrecondition("this server cannot embed text into space '" + space +
                                      "'; send the query embedding or configure a provider");
  }
  if (it->second) return it->second->EmbedTexts(texts);
  std::vector<std::vector<float>> out;
  out.reserve(texts.size());
  for (const std::string& t : texts) out.push_back(EmbedText(t).values);
  return out;
}

}  // namespace himm::server
