#include "himm/server/remote_embedder.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <nlohmann/json.hpp>

#include "himm/common/image_codec.h"
#include "himm/common/json_codec.h"
#include "http_client.h"

namespace himm::server {
namespace {

using nlohmann::json;

}  // namespace

RemoteEmbedder::RemoteEmbedder(EmbeddingEndpoint endpoint) : endpoint_(std::move(endpoint)) {}
RemoteEmbedder::~RemoteEmbedder() = default;

Result<std::unique_ptr<RemoteEmbedder>> RemoteEmbedder::Create(EmbeddingEndpoint endpoint) {
  HIMM_ASSIGN_OR_RETURN(endpoint.base_url,
                        NormalizeBaseUrl(std::move(endpoint.base_url), "embeddings"));
  return std::unique_ptr<RemoteEmbedder>(new RemoteEmbedder(std::move(endpoint)));
}

Result<std::vector<std::vector<float>>> RemoteEmbedder::EmbedTexts(
    const std::vector<std::string>& texts) const {
  if (texts.empty()) return std::vector<std::vector<float>>{};
  return Call(
      DumpJson({{"model", endpoint_.model}, {"input", texts}, {"encoding_format", "float"}}),
      texts.size());
}

Result<std::vector<std::vector<float>>> RemoteEmbedder::EmbedImages(
    const std::vector<Image>& images) const {
  if (!endpoint_.images) {
    return Status::FailedPrecondition("embeddings endpoint " + endpoint_.base_url +
                                      " is not configured to take images (images: true)");
  }
  if (images.empty()) return std::vector<std::vector<float>>{};
  std::vector<std::string> urls;
  for (const Image& image : images) {
    HIMM_ASSIGN_OR_RETURN(std::string url, ImageDataUrl(image));
    urls.push_back(std::move(url));
  }
  return Call(json{{"model", endpoint_.model},
                   {"input", urls},
                   {"modality", "image"},
                   {"encoding_format", "float"}}
                  .dump(),
              images.size());
}

Result<std::vector<std::vector<float>>> RemoteEmbedder::Call(const std::string& body,
                                                             size_t count) const {
  Status last = Status::Unavailable("no attempt made");
  for (int attempt = 0; attempt < std::max(1, endpoint_.max_attempts); ++attempt) {
    auto r = Attempt(body, count);
    if (r.ok()) {
      health_.Record(Status::Ok());
      return r;
    }
    last = r.status();
    const Code c = last.code();
    if (c != Code::kUnavailable && c != Code::kDeadlineExceeded) break;  // not worth retrying
  }
  health_.Record(last);
  return last;
}

Result<std::vector<std::vector<float>>> ParseEmbeddingsReply(const std::string& body, size_t count,
                                                             uint32_t dimension,
                                                             const std::string& model) {
  std::vector<std::vector<float>> out(count);
  try {
    const auto j = json::parse(body);
    const auto& data = j.at("data");
    if (!data.is_array() || data.size() != count) {
      return Status::Internal("embeddings reply holds " +
                              std::to_string(data.is_array() ? data.size() : 0) + " vectors for " +
                              std::to_string(count) + " inputs");
    }
    for (const auto& item : data) {
      // Checked before converting: get<size_t>() of 5e50 or -1 is undefined or wraps.
      const json& index_json = item.at("index");
      if (!index_json.is_number_unsigned() || index_json.get<uint64_t>() >= count) {
        return Status::Internal("embeddings reply has a bad index " + index_json.dump());
      }
      const auto index = static_cast<size_t>(index_json.get<uint64_t>());
      if (!out[index].empty()) {
        return Status::Internal("embeddings reply repeats index " + std::to_string(index));
      }
      // Read as doubles: a value beyond float's range is refused, not converted.
      for (double v : item.at("embedding").get<std::vector<double>>()) {
        if (!std::isfinite(v) || std::abs(v) > std::numeric_limits<float>::max()) {
          return Status::Internal("embeddings reply has a non-finite value");
        }
        out[index].push_back(static_cast<float>(v));
      }
      if (out[index].size() != dimension) {
        return Status::Internal("embeddings reply vector " + std::to_string(index) + " has " +
                                std::to_string(out[index].size()) + " values, expected " +
                                std::to_string(dimension) + " (model " + model + ")");
      }
    }
  } catch (const json::exception& e) {
    return Status::Internal(std::string("embeddings reply is malformed: ") + e.what());
  }
  return out;
}

Result<std::vector<std::vector<float>>> RemoteEmbedder::Attempt(const std::string& body,
                                                                size_t count) const {
  HIMM_ASSIGN_OR_RETURN(HttpReply reply, PostJson(endpoint_.base_url + "/embeddings", body,
                                                  endpoint_.api_key_env, endpoint_.timeout_ms));
  if (reply.status != 200) {
    return HttpStatusError(reply, "embeddings endpoint", endpoint_.api_key_env);
  }
  return ParseEmbeddingsReply(reply.body, count, endpoint_.dimension, endpoint_.model);
}

}  // namespace himm::server
