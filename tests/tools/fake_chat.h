#pragma once

// A local HTTP server speaking the OpenAI chat-completions protocol (POST /v1/chat/completions
// on 127.0.0.1), for testing the remote reasoner: it checks every request (model, schema,
// images present and decodable) and answers from a script: good, malformed, slow or failing.

#include <httplib.h>

#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

namespace himm::testing {

// A scripted answer: the message content (JSON text or anything), or an HTTP failure.
struct Reply {
  std::string content;
  int status = 200;
  int delay_ms = 0;
};

class FakeChat {
 public:
  FakeChat();
  ~FakeChat();

  // Base URL up to /v1.
  std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  // Answers in order; the last one repeats. Empty: a 500.
  void Script(std::vector<Reply> replies);
  // The answer to every request whose json_schema is named `schema_name` ("verify_place"),
  // ahead of the script.
  void Answer(const std::string& schema_name, Reply reply);

  // What a request held.
  struct Seen {
    std::string model, schema_name, system, text;
    int images = 0;
    int decodable_images = 0;
    bool strict = false;
  };
  std::vector<Seen> seen();
  int max_in_flight() const { return max_in_flight_.load(); }

 private:
  void Check(const nlohmann::json& body);

  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
  std::mutex mu_;
  std::deque<Reply> script_;
  std::map<std::string, Reply> answers_;
  std::vector<Seen> seen_;
  std::atomic<int> in_flight_{0}, max_in_flight_{0};
};

}  // namespace himm::testing
