#pragma once

// The embedders of each embedding space: what the server embeds region labels, goal-query
// components and images with when the client sent no vector. A space's provider decides:
//  - "builtin": himm-image-v1 (images) and himm-text-v1 (text), offline and deterministic;
//  - the name of a configured embeddings endpoint: text over HTTP (MiniLM, CLIP's text
//    tower), and images too when the endpoint takes them (CLIP's image tower);
//  - "client": only clients send vectors of the space; the server embeds nothing into it.

#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "himm/common/health.h"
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
class SpaceEmbedders {
 public:
  // INVALID_ARGUMENT when a space names an endpoint that is not configured, or asks the
  // built-in provider for a space it does not implement.
  static Result<std::unique_ptr<SpaceEmbedders>> Create(
      const std::vector<EmbeddingSpace>& spaces, const std::vector<NamedEndpoint>& endpoints);

  bool CanEmbedText(const std::string& space) const;
  bool CanEmbedImages(const std::string& space) const;
  // One vector per text, in order. FAILED_PRECONDITION for a space text cannot be embedded
  // into here; the endpoint's errors otherwise.
  Result<std::vector<std::vector<float>>> EmbedTexts(const std::string& space,
                                                     const std::vector<std::string>& texts) const;
  // The vector of one image: `encoded` for an endpoint, `bgr` (its decoded pixels) for the
  // built-in embedder. FAILED_PRECONDITION for a space images cannot be embedded into here.
  Result<std::vector<float>> EmbedImage(const std::string& space, const Image& encoded,
                                        const cv::Mat& bgr) const;
  // How many pixels a side EmbedImage needs `bgr` to have for `space` (DecodeRgbAtLeast):
  // the built-in embedder's input size; {0, 0} for an endpoint, which reads `encoded`.
  cv::Size DecodedImageSize(const std::string& space) const;
  // One "embedder <space>" per space the server embeds into, for /diagnostics: its provider
  // and, for an endpoint, its calls' outcomes.
  void Report(std::vector<ComponentHealth>& out) const;

 private:
  struct Provider {
    std::string name;  // as configured: builtin or an endpoint's name
    bool builtin_text = false;
    bool builtin_image = false;
    std::unique_ptr<RemoteEmbedder> remote;
  };
  const Provider* Find(const std::string& space) const;
  std::map<std::string, Provider> providers_;
};

}  // namespace himm::server
