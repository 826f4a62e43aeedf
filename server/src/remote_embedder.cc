#include "himm/server/remote_embedder.h"

#include <curl/curl.h>

#include <cmath>
#include <cstdlib>
#include <mutex>
#include <nlohmann/json.hpp>

#include "himm/common/image_codec.h"

namespace himm::server {
namespace {

using nlohmann::json;

size_t Collect(char* data, size_t size, size_t n, void* out) {
  static_cast<std::string*>(out)->append(data, size * n);
  return size * n;
}

void GlobalInit() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}

std::string ErrorMessage(const std::string& body) {
  try {
    const auto j = json::parse(body);
    if (j.contains("error")) {
      const auto& e = j["error"];
      if (e.is_object() && e.contains("message")) return e["message"].get<std::string>();
      if (e.is_string()) return e.get<std::string>();
    }
  } catch (const json::exception&) {
  }
  return body.substr(0, 200);
}

}  // namespace

RemoteEmbedder::RemoteEmbedder(EmbeddingEndpoint endpoint) : endpoint_(std::move(endpoint)) {}
RemoteEmbedder::~RemoteEmbedder() = default;

Result<std::unique_ptr<RemoteEmbedder>> RemoteEmbedder::Create(EmbeddingEndpoint endpoint) {
  if (endpoint.base_url.rfind("http://", 0) != 0 && endpoint.base_url.rfind("https://", 0) != 0) {
    return Status::InvalidArgument("embeddings base_url '" + endpoint.base_url +
                                   "' must start with http:// or https://");
  }
  while (!endpoint.base_url.empty() && endpoint.base_url.back() == '/')
    endpoint.base_url.pop_back();
  GlobalInit();
  return std::unique_ptr<RemoteEmbedder>(new RemoteEmbedder(std::move(endpoint)));
}

Result<std::vector<std::vector<float>>> RemoteEmbedder::EmbedTexts(
    const std::vector<std::string>& texts) const {
  if (texts.empty()) return std::vector<std::vector<float>>{};
  return Call(
      json{{"model", endpoint_.model}, {"input", texts}, {"encoding_format", "float"}}.dump(),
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
    if (r.ok()) return r;
    last = r.status();
    const Code c = last.code();
    if (c != Code::kUnavailable && c != Code::kDeadlineExceeded) break;  // not worth retrying
  }
  return last;
}

Result<std::vector<std::vector<float>>> RemoteEmbedder::Attempt(const std::string& body,
                                                                size_t count) const {
  std::unique_ptr<CURL, decltype(&curl_easy_cleanup)> curl(curl_easy_init(), curl_easy_cleanup);
  if (!curl) return Status::Internal("curl_easy_init failed");
  const std::string url = endpoint_.base_url + "/embeddings";
  std::string reply;
  curl_slist* headers = curl_slist_append(nullptr, "Content-Type: application/json");
  if (const char* key = std::getenv(endpoint_.api_key_env.c_str()); key != nullptr && *key) {
    headers = curl_slist_append(headers, ("Authorization: Bearer " + std::string(key)).c_str());
  }
  std::unique_ptr<curl_slist, decltype(&curl_slist_free_all)> header_guard(headers,
                                                                           curl_slist_free_all);
  curl_easy_setopt(curl.get(), CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl.get(), CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl.get(), CURLOPT_POSTFIELDS, body.c_str());
  curl_easy_setopt(curl.get(), CURLOPT_POSTFIELDSIZE, static_cast<long>(body.size()));
  curl_easy_setopt(curl.get(), CURLOPT_TIMEOUT_MS, static_cast<long>(endpoint_.timeout_ms));
  curl_easy_setopt(curl.get(), CURLOPT_NOSIGNAL, 1L);
  curl_easy_setopt(curl.get(), CURLOPT_WRITEFUNCTION, Collect);
  curl_easy_setopt(curl.get(), CURLOPT_WRITEDATA, &reply);
  const CURLcode rc = curl_easy_perform(curl.get());
  if (rc == CURLE_OPERATION_TIMEDOUT) {
    return Status::DeadlineExceeded("embeddings endpoint " + url + " did not answer within " +
                                    std::to_string(endpoint_.timeout_ms) + " ms");
  }
  if (rc != CURLE_OK) {
    return Status::Unavailable("embeddings endpoint " + url + ": " + curl_easy_strerror(rc));
  }
  long http = 0;
  curl_easy_getinfo(curl.get(), CURLINFO_RESPONSE_CODE, &http);
  if (http >= 500) {
    return Status::Unavailable("embeddings endpoint answered " + std::to_string(http) + ": " +
                               ErrorMessage(reply));
  }
  if (http == 401 || http == 403) {
    return Status::FailedPrecondition("embeddings endpoint refused the credentials (" +
                                      std::to_string(http) + "; set $" + endpoint_.api_key_env +
                                      "): " + ErrorMessage(reply));
  }
  if (http != 200) {
    return Status::InvalidArgument("embeddings endpoint answered " + std::to_string(http) + ": " +
                                   ErrorMessage(reply));
  }
  std::vector<std::vector<float>> out(count);
  try {
    const auto j = json::parse(reply);
    const auto& data = j.at("data");
    if (!data.is_array() || data.size() != count) {
      return Status::Internal("embeddings reply holds " +
                              std::to_string(data.is_array() ? data.size() : 0) + " vectors for " +
                              std::to_string(count) + " inputs");
    }
    for (const auto& item : data) {
      const size_t index = item.at("index").get<size_t>();
      if (index >= count || !out[index].empty()) {
        return Status::Internal("embeddings reply has a bad or repeated index " +
                                std::to_string(index));
      }
      out[index] = item.at("embedding").get<std::vector<float>>();
      if (out[index].size() != endpoint_.dimension) {
        return Status::Internal("embeddings reply vector " + std::to_string(index) + " has " +
                                std::to_string(out[index].size()) + " values, expected " +
                                std::to_string(endpoint_.dimension) + " (model " + endpoint_.model +
                                ")");
      }
      for (float v : out[index]) {
        if (!std::isfinite(v)) return Status::Internal("embeddings reply has a non-finite value");
      }
    }
  } catch (const json::exception& e) {
    return Status::Internal(std::string("embeddings reply is malformed: ") + e.what());
  }
  return out;
}

}  // namespace himm::server
