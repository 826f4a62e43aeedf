#include "fake_chat.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

namespace himm::testing {
namespace {

using nlohmann::json;

std::vector<uint8_t> Base64Decode(const std::string& s) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  };
  std::vector<uint8_t> out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    const int v = value(c);
    if (v < 0) break;
    acc = (acc << 6) | static_cast<uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<uint8_t>((acc >> bits) & 0xff));
    }
  }
  return out;
}

}  // namespace

FakeChat::FakeChat() {
  server_.Post("/v1/chat/completions", [this](const httplib::Request& req, httplib::Response& res) {
    const int now = ++in_flight_;
    int seen = max_in_flight_.load();
    while (now > seen && !max_in_flight_.compare_exchange_weak(seen, now)) {
    }
    Reply reply{"", 500, 0};
    {
      std::lock_guard lock(mu_);
      const json body = json::parse(req.body);
      Check(body);
      const std::string name = body.at("response_format").at("json_schema").value("name", "");
      if (auto it = answers_.find(name); it != answers_.end()) {
        reply = it->second;
      } else if (!script_.empty()) {
        reply = script_.front();
        if (script_.size() > 1) script_.pop_front();
      }
    }
    if (reply.delay_ms) std::this_thread::sleep_for(std::chrono::milliseconds(reply.delay_ms));
    --in_flight_;
    res.status = reply.status;
    if (reply.status != 200) {
      res.set_content(R"({"error": {"message": "scripted failure"}})", "application/json");
      return;
    }
    const json body = {
        {"id", "chatcmpl-test"},
        {"object", "chat.completion"},
        {"choices", json::array({{{"index", 0},
                                  {"message", {{"role", "assistant"}, {"content", reply.content}}},
                                  {"finish_reason", "stop"}}})}};
    res.set_content(body.dump(), "application/json");
  });
  port_ = server_.bind_to_any_port("127.0.0.1");
  thread_ = std::thread([this] { server_.listen_after_bind(); });
  while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

FakeChat::~FakeChat() {
  server_.stop();
  thread_.join();
}

void FakeChat::Script(std::vector<Reply> replies) {
  std::lock_guard lock(mu_);
  script_.assign(replies.begin(), replies.end());
}

void FakeChat::Answer(const std::string& schema_name, Reply reply) {
  std::lock_guard lock(mu_);
  answers_[schema_name] = std::move(reply);
}

std::vector<FakeChat::Seen> FakeChat::seen() {
  std::lock_guard lock(mu_);
  return seen_;
}

void FakeChat::Check(const json& body) {
  Seen s;
  s.model = body.value("model", "");
  const auto& format = body.at("response_format");
  EXPECT_EQ(format.value("type", ""), "json_schema");
  s.schema_name = format.at("json_schema").value("name", "");
  s.strict = format.at("json_schema").value("strict", false);
  EXPECT_TRUE(format.at("json_schema").at("schema").is_object());
  for (const auto& m : body.at("messages")) {
    if (m.at("role") == "system") s.system = m.at("content");
    if (m.at("role") != "user") continue;
    for (const auto& part : m.at("content")) {
      if (part.at("type") == "text") s.text += part.at("text").get<std::string>();
      if (part.at("type") != "image_url") continue;
      ++s.images;
      const std::string url = part.at("image_url").at("url");
      const auto comma = url.find(',');
      if (url.rfind("data:image/", 0) == 0 && comma != std::string::npos) {
        const auto bytes = Base64Decode(url.substr(comma + 1));
        if (!cv::imdecode(bytes, cv::IMREAD_COLOR).empty()) ++s.decodable_images;
      }
    }
  }
  seen_.push_back(s);
}

}  // namespace himm::testing
