// The embeddings client against a local HTTP server that speaks the OpenAI protocol and
// checks what it is sent (real HTTP on 127.0.0.1).

#include "himm/server/remote_embedder.h"

// Before httplib.h: its <resolv.h> defines a macro `_res` that breaks Eigen headers.
#include "../unit/test_util.h"
#include "himm/common/image_codec.h"
#include "himm/server/config.h"
#include "himm/server/core.h"

#include <gtest/gtest.h>
#include <httplib.h>
#include <stdlib.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <thread>

namespace himm::server {
namespace remote_embedder_test {
namespace {

using nlohmann::json;

class FakeEmbeddings {
 public:
  // What the next replies do, in order; the last one repeats.
  enum class Mode {
    kGood,
    kWrongCount,
    kWrongDimension,
    kServerError,
    kSlow,
    kUnauthorized,
    kGarbage
  };

  FakeEmbeddings() {
    server_.Post("/v1/embeddings", [this](const httplib::Request& req, httplib::Response& res) {
      ++calls_;
      json body;
      try {
        body = json::parse(req.body);
      } catch (const json::exception&) {
        res.status = 400;
        return;
      }
      last_model_ = body.value("model", "");
      last_modality_ = body.value("modality", "");
      last_auth_ = req.get_header_value("Authorization");
      const auto inputs = body.at("input").get<std::vector<std::string>>();
      last_inputs_ = inputs;
      const Mode mode = modes_.empty() ? Mode::kGood : modes_.front();
      if (modes_.size() > 1) modes_.erase(modes_.begin());
      switch (mode) {
        case Mode::kServerError:
          res.status = 503;
          res.set_content(R"({"error": {"message": "model is loading"}})", "application/json");
          return;
        case Mode::kUnauthorized:
          res.status = 401;
          res.set_content(R"({"error": {"message": "bad key"}})", "application/json");
          return;
        case Mode::kSlow:
          std::this_thread::sleep_for(std::chrono::milliseconds(600));
          break;
        case Mode::kGarbage:
          res.set_content("not json", "application/json");
          return;
        default:
          break;
      }
      json data = json::array();
      const size_t n = mode == Mode::kWrongCount ? inputs.size() + 1 : inputs.size();
      for (size_t i = 0; i < n; ++i) {
        std::vector<float> v(mode == Mode::kWrongDimension ? 3 : 4, 0.0f);
        // Encodes the input's length so that the test can check the order of the results.
        v[0] = static_cast<float>(i < inputs.size() ? inputs[i].size() : 0);
        v[1] = 1;
        data.push_back({{"object", "embedding"}, {"index", i}, {"embedding", v}});
      }
      res.set_content(json{{"object", "list"}, {"data", data}, {"model", last_model_}}.dump(),
                      "application/json");
    });
    port_ = server_.bind_to_any_port("127.0.0.1");
    thread_ = std::thread([this] { server_.listen_after_bind(); });
    while (!server_.is_running()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ~FakeEmbeddings() {
    server_.stop();
    thread_.join();
  }

  EmbeddingEndpoint Endpoint() const {
    EmbeddingEndpoint e;
    e.base_url = "http://127.0.0.1:" + std::to_string(port_) + "/v1/";
    e.model = "all-MiniLM-L6-v2";
    e.dimension = 4;
    e.timeout_ms = 2000;
    e.api_key_env = "HIMM_TEST_EMBEDDINGS_KEY";
    return e;
  }

  std::vector<Mode> modes_;
  std::atomic<int> calls_{0};
  std::string last_model_, last_auth_, last_modality_;
  std::vector<std::string> last_inputs_;

 private:
  httplib::Server server_;
  int port_ = 0;
  std::thread thread_;
};

TEST(RemoteEmbedderTest, SendsTheModelTheKeyAndTheInputsAndReturnsVectorsInOrder) {
  FakeEmbeddings fake;
  setenv("HIMM_TEST_EMBEDDINGS_KEY", "sk-test", 1);
  auto client = RemoteEmbedder::Create(fake.Endpoint());
  ASSERT_TRUE(client.ok());
  auto v = (*client)->EmbedTexts({"where is the fridge?", "sofa"});
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  ASSERT_EQ(v->size(), 2u);
  EXPECT_EQ((*v)[0][0], 20.0f);
  EXPECT_EQ((*v)[1][0], 4.0f);
  EXPECT_EQ(fake.last_model_, "all-MiniLM-L6-v2");
  EXPECT_EQ(fake.last_auth_, "Bearer sk-test");
  EXPECT_EQ(fake.last_inputs_, (std::vector<std::string>{"where is the fridge?", "sofa"}));
  unsetenv("HIMM_TEST_EMBEDDINGS_KEY");
  ASSERT_TRUE((*client)->EmbedTexts({"x"}).ok());
  EXPECT_EQ(fake.last_auth_, "") << "no key in the environment: no Authorization header";
}

TEST(RemoteEmbedderTest, RetriesServerErrorsAndTimeouts) {
  FakeEmbeddings fake;
  fake.modes_ = {FakeEmbeddings::Mode::kServerError, FakeEmbeddings::Mode::kGood};
  auto client = RemoteEmbedder::Create(fake.Endpoint());
  auto v = (*client)->EmbedTexts({"a"});
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(fake.calls_.load(), 2);

  FakeEmbeddings slow;
  slow.modes_ = {FakeEmbeddings::Mode::kSlow};
  auto endpoint = slow.Endpoint();
  endpoint.timeout_ms = 200;
  endpoint.max_attempts = 2;
  auto impatient = RemoteEmbedder::Create(endpoint);
  auto late = (*impatient)->EmbedTexts({"a"});
  EXPECT_EQ(late.status().code(), Code::kDeadlineExceeded) << late.status().ToString();
  EXPECT_EQ(slow.calls_.load(), 2);
}

TEST(RemoteEmbedderTest, RejectsMalformedRepliesWithClearErrors) {
  for (auto [mode, code, fragment] :
       {std::tuple{FakeEmbeddings::Mode::kWrongCount, Code::kInternal, "3 vectors for 2 inputs"},
        std::tuple{FakeEmbeddings::Mode::kWrongDimension, Code::kInternal, "expected 4"},
        std::tuple{FakeEmbeddings::Mode::kGarbage, Code::kInternal, "malformed"},
        std::tuple{FakeEmbeddings::Mode::kUnauthorized, Code::kFailedPrecondition, "bad key"}}) {
    FakeEmbeddings fake;
    fake.modes_ = {mode};
    auto client = RemoteEmbedder::Create(fake.Endpoint());
    auto v = (*client)->EmbedTexts({"a", "b"});
    ASSERT_FALSE(v.ok());
    EXPECT_EQ(v.status().code(), code) << v.status().ToString();
    EXPECT_NE(v.status().message().find(fragment), std::string::npos) << v.status().message();
    EXPECT_EQ(fake.calls_.load(), 1) << "a malformed reply is not retried";
  }
}

// Found by fuzz_model_replies: an index of 5e50 or a value beyond float's range used to be
// converted (undefined behaviour) instead of refused.
TEST(RemoteEmbedderTest, ParsesRepliesWithoutTrustingTheirNumbers) {
  auto reply = [](const std::string& index, const std::string& value) {
    return R"({"data":[{"index":)" + index + R"(,"embedding":[)" + value + R"(,0,0,0]}]})";
  };
  EXPECT_TRUE(ParseEmbeddingsReply(reply("0", "0.5"), 1, 4, "m").ok());
  for (const auto& [index, value, fragment] : {std::tuple{"5e50", "0.5", "bad index 5e+50"},
                                               {"-1", "0.5", "bad index -1"},
                                               {"1", "0.5", "bad index 1"},
                                               {"0.0", "0.5", "bad index"},
                                               {"77777777777777777777777777", "0.5", "bad index"},
                                               {"0", "1e39", "non-finite"}}) {
    auto v = ParseEmbeddingsReply(reply(index, value), 1, 4, "m");
    ASSERT_FALSE(v.ok()) << index << " " << value;
    EXPECT_NE(v.status().message().find(fragment), std::string::npos) << v.status().message();
  }
}

TEST(RemoteEmbedderTest, ReportsAnUnreachableEndpoint) {
  EmbeddingEndpoint e;
  e.base_url = "http://127.0.0.1:1/v1";  // nothing listens on port 1
  e.max_attempts = 1;
  auto client = RemoteEmbedder::Create(e);
  EXPECT_EQ((*client)->EmbedTexts({"a"}).status().code(), Code::kUnavailable);
  EXPECT_FALSE(RemoteEmbedder::Create({.base_url = "ftp://x"}).ok());
}

TEST(RemoteEmbedderTest, TheServerEmbedsLabelsAndQueriesThroughAConfiguredEndpoint) {
  FakeEmbeddings fake;
  testing::TempDir tmp;
  const std::string yaml = "store: {path: " + tmp.file("himm.db") +
                           ", synchronous: normal}\n"
                           "semantic: {region_label_space: minilm-test}\n"
                           "embedding_spaces:\n"
                           "  - {name: himm-image-v1, dimension: 256, provider: builtin}\n"
                           "  - {name: minilm-test, dimension: 4, provider: local-vllm}\n"
                           "embedding_endpoints:\n"
                           "  - {name: local-vllm, base_url: '" +
                           fake.Endpoint().base_url + "', model: all-MiniLM-L6-v2}\n";
  auto config = ParseConfig(yaml);
  ASSERT_TRUE(config.ok()) << config.status().ToString();
  ASSERT_EQ(config->embedding_endpoints.size(), 1u);
  EXPECT_NE(ToYaml(*config).find("local-vllm"), std::string::npos);
  auto core = Core::Start(*config);
  ASSERT_TRUE(core.ok()) << core.status().ToString();
  MemoryService& service = (*core)->service();
  ASSERT_TRUE(service.BeginEpisode(testing::SampleEpisode("ep-remote", "house-r")).ok());
  ASSERT_TRUE(service.IngestObservation(testing::SampleObservation("ep-remote", 0)).ok());
  EXPECT_EQ(fake.last_inputs_, std::vector<std::string>{"chair"}) << "the label went over HTTP";
  auto stored = service.GetObservation("ep-remote", 0, false);
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(stored->observation.regions[0].embedding.space, "minilm-test");
  EXPECT_EQ(stored->observation.regions[0].embedding.values.size(), 4u);

  GoalQuery q;
  q.text = "where is the chair?";
  auto found = service.QueryRegions(q);
  ASSERT_TRUE(found.ok()) << found.status().ToString();
  EXPECT_EQ(fake.last_inputs_, std::vector<std::string>{"chair"}) << "the query went over HTTP";
  EXPECT_EQ(found->space, "minilm-test");
  ASSERT_EQ(found->evidence.size(), 1u);
  EXPECT_EQ(found->evidence[0].region.episode_id, "ep-remote");
  EXPECT_NEAR(found->evidence[0].similarity, 1.0f, 1e-5);

  // The endpoint down: ingest still stores the observation (without label embeddings), and a
  // query says what failed.
  fake.modes_ = {FakeEmbeddings::Mode::kUnauthorized};
  ASSERT_TRUE(service.IngestObservation(testing::SampleObservation("ep-remote", 1)).ok());
  auto second = service.GetObservation("ep-remote", 1, false);
  ASSERT_TRUE(second.ok());
  EXPECT_TRUE(second->observation.regions[0].embedding.empty());
  auto failed = service.QueryRegions(q);
  EXPECT_FALSE(failed.ok());
  EXPECT_NE(failed.status().message().find("bad key"), std::string::npos)
      << failed.status().ToString();
  ASSERT_TRUE((*core)->Stop().ok());
}

TEST(RemoteEmbedderTest, ImagesGoToAnEndpointThatTakesThemAsDataUrls) {
  FakeEmbeddings fake;
  testing::TempDir tmp;
  ServerConfig config;
  config.store.path = tmp.file("himm.db");
  config.store.synchronous = "normal";
  config.semantic.image_space = "clip-test";
  config.embedding_spaces = {{"clip-test", 4, "clip"}, {"himm-text-v1", 256, "builtin"}};
  NamedEndpoint clip{"clip", fake.Endpoint()};
  clip.endpoint.images = true;
  config.embedding_endpoints = {clip};
  auto core = Core::Start(config);
  ASSERT_TRUE(core.ok()) << core.status().ToString();
  MemoryService& service = (*core)->service();
  ASSERT_TRUE(service.BeginEpisode(testing::SampleEpisode("ep-clip", "house-c")).ok());
  const Observation obs = testing::SampleObservation("ep-clip", 0);
  ASSERT_TRUE(service.IngestObservation(obs).ok());
  EXPECT_EQ(fake.last_modality_, "image");
  ASSERT_EQ(fake.last_inputs_.size(), 1u);
  const std::string expected = *ImageDataUrl(obs.rgb);
  EXPECT_EQ(fake.last_inputs_[0], expected);
  EXPECT_EQ(expected.rfind("data:image/jpeg;base64,", 0), 0u);
  auto stored = service.GetObservation("ep-clip", 0, false);
  ASSERT_TRUE(stored.ok());
  EXPECT_EQ(stored->observation.global_embedding.space, "clip-test");
  EXPECT_EQ(stored->observation.global_embedding.values.size(), 4u);

  // An endpoint not configured for images is never sent any.
  auto text_only = RemoteEmbedder::Create(fake.Endpoint());
  ASSERT_TRUE(text_only.ok());
  EXPECT_EQ((*text_only)->EmbedImages({obs.rgb}).status().code(), Code::kFailedPrecondition);
  ASSERT_TRUE((*core)->Stop().ok());
}

TEST(RemoteEmbedderTest, ASpaceNamingAnUnknownEndpointIsAStartError) {
  testing::TempDir tmp;
  ServerConfig config;
  config.store.path = tmp.file("himm.db");
  config.embedding_spaces = {{"minilm-test", 4, "nowhere"}};
  auto core = Core::Start(config);
  ASSERT_FALSE(core.ok());
  EXPECT_EQ(core.status().code(), Code::kInvalidArgument);
  EXPECT_NE(core.status().message().find("nowhere"), std::string::npos);
}

}  // namespace
}  // namespace remote_embedder_test
}  // namespace himm::server
