#include "himm/server/space_embedders.h"

#include <algorithm>

#include "himm/server/embedders.h"

namespace himm::server {

Result<std::unique_ptr<SpaceEmbedders>> SpaceEmbedders::Create(
    const std::vector<EmbeddingSpace>& spaces, const std::vector<NamedEndpoint>& endpoints) {
  auto out = std::unique_ptr<SpaceEmbedders>(new SpaceEmbedders());
  for (const EmbeddingSpace& s : spaces) {
    if (s.provider == "client" || s.provider.empty()) continue;
    Provider p;
    p.name = s.provider;
    if (s.provider == "builtin") {
      p.builtin_text = s.name == kBuiltinTextSpace && s.dimension == kBuiltinTextDimension;
      p.builtin_image = s.name == kBuiltinImageSpace && s.dimension == kBuiltinImageDimension;
      if (!p.builtin_text && !p.builtin_image) {
        return Status::InvalidArgument("embedding space '" + s.name +
                                       "': the builtin provider implements only " +
                                       std::string(kBuiltinTextSpace) + " (256, text) and " +
                                       std::string(kBuiltinImageSpace) + " (256, images)");
      }
    } else {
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
      HIMM_ASSIGN_OR_RETURN(p.remote, RemoteEmbedder::Create(std::move(endpoint)));
    }
    out->providers_[s.name] = std::move(p);
  }
  return out;
}

void SpaceEmbedders::Report(std::vector<ComponentHealth>& out) const {
  for (const auto& [space, p] : providers_) {
    ComponentHealth h{.name = "embedder " + space};
    h.Add("provider", p.name);
    const bool images = p.remote ? p.remote->endpoint().images : p.builtin_image;
    const bool text = p.remote != nullptr || p.builtin_text;
    h.Add("embeds", std::string(text && images ? "text and images" : images ? "images" : "text"));
    if (p.remote) {
      h.Add("url", p.remote->endpoint().base_url);
      h.Add("model", p.remote->endpoint().model);
      p.remote->health().Report(h);
    }
    out.push_back(std::move(h));
  }
}

const SpaceEmbedders::Provider* SpaceEmbedders::Find(const std::string& space) const {
  auto it = providers_.find(space);
  return it == providers_.end() ? nullptr : &it->second;
}

bool SpaceEmbedders::CanEmbedText(const std::string& space) const {
  const Provider* p = Find(space);
  return p != nullptr && (p->builtin_text || p->remote);
}

bool SpaceEmbedders::CanEmbedImages(const std::string& space) const {
  const Provider* p = Find(space);
  return p != nullptr && (p->builtin_image || (p->remote && p->remote->endpoint().images));
}

Result<std::vector<std::vector<float>>> SpaceEmbedders::EmbedTexts(
    const std::string& space, const std::vector<std::string>& texts) const {
  if (!CanEmbedText(space)) {
    return Status::FailedPrecondition("this server cannot embed text into space '" + space +
                                      "'; send the query embedding or configure a provider");
  }
  const Provider& p = *Find(space);
  if (p.remote) return p.remote->EmbedTexts(texts);
  std::vector<std::vector<float>> out;
  out.reserve(texts.size());
  for (const std::string& t : texts) out.push_back(EmbedText(t).values);
  return out;
}

cv::Size SpaceEmbedders::DecodedImageSize(const std::string& space) const {
  const Provider* p = Find(space);
  if (p == nullptr || !p->builtin_image) return {};
  return {kBuiltinImageInputWidth, kBuiltinImageInputHeight};
}

Result<std::vector<float>> SpaceEmbedders::EmbedImage(const std::string& space,
                                                      const Image& encoded,
                                                      const cv::Mat& bgr) const {
  if (!CanEmbedImages(space)) {
    return Status::FailedPrecondition("this server cannot embed images into space '" + space + "'");
  }
  const Provider& p = *Find(space);
  if (p.builtin_image) {
    HIMM_ASSIGN_OR_RETURN(Embedding e, himm::server::EmbedImage(bgr));
    return std::move(e.values);
  }
  HIMM_ASSIGN_OR_RETURN(auto vectors, p.remote->EmbedImages({encoded}));
  return std::move(vectors[0]);
}

}  // namespace himm::server
