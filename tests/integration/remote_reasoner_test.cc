// The remote reasoner against a local HTTP server that speaks the OpenAI chat-completions
// protocol, checks every request (model, schema, images present and decodable) and answers
// from a script: good, malformed, slow and failing answers (real HTTP on 127.0.0.1).

#include "himm/server/remote_reasoner.h"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "himm/common/image_codec.h"
#include "synthetic_room.h"
// Last: httplib.h's <resolv.h> defines a macro `_res` that breaks Eigen headers.
#include "fake_chat.h"

namespace himm::server {
namespace remote_reasoner_test {
namespace {

using testing::FakeChat;
using testing::Reply;

ChatEndpoint EndpointOf(const FakeChat& fake) {
  ChatEndpoint e;
  e.base_url = fake.base_url();
  e.model = "qwen2.5vl:7b";
  e.timeout_ms = 2000;
  e.api_key_env = "HIMM_TEST_CHAT_KEY";
  return e;
}

View RoomView(double x, double y, double yaw, uint32_t step) {
  const Intrinsics k = testing::PinholeIntrinsics(96, 72, 90);
  View v;
  v.pose = testing::LevelCamera({x, y, 1.2}, yaw);
  v.rgb = *EncodeRgb(testing::RenderRoom(v.pose, k).bgr, ImageEncoding::kJpeg);
  v.episode_id = "ep-" + std::to_string(step);
  v.step = step;
  return v;
}

TEST(RemoteReasonerTest, SendsBothImagesAndTheSchemaAndReadsTheVerdict) {
  FakeChat fake;
  fake.Script({{R"({"same_place": true, "reason": "same red fridge and checker wall"})"}});
  auto r = MakeRemoteReasoner(EndpointOf(fake));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  auto v = (*r)->VerifyPlace(RoomView(3, 2, 0, 0), RoomView(3.2, 2, 0.2, 7), 0.91f);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_TRUE(v->same_place);
  EXPECT_EQ(v->reason, "same red fridge and checker wall");
  const auto seen = fake.seen();
  ASSERT_EQ(seen.size(), 1u);
  EXPECT_EQ(seen[0].model, "qwen2.5vl:7b");
  EXPECT_EQ(seen[0].schema_name, "verify_place");
  EXPECT_TRUE(seen[0].strict);
  EXPECT_EQ(seen[0].images, 2);
  EXPECT_EQ(seen[0].decodable_images, 2);
  EXPECT_NE(seen[0].text.find("ep-7, step 7"), std::string::npos) << seen[0].text;
  EXPECT_NE(seen[0].text.find("0.91"), std::string::npos) << seen[0].text;
  EXPECT_FALSE(seen[0].system.empty()) << "the template's system prompt is sent";
}

TEST(RemoteReasonerTest, AsksAgainWhenTheAnswerIsMalformedAndGivesUpWithAClearError) {
  FakeChat fake;
  fake.Script({{"I think it is the same place."},
               {R"({"same_place": "yes", "reason": "x"})"},
               {R"({"same_place": false, "reason": "different wall colour"})"}});
  auto endpoint = EndpointOf(fake);
  endpoint.max_attempts = 3;
  auto r = MakeRemoteReasoner(endpoint);
  ASSERT_TRUE(r.ok());
  auto v = (*r)->VerifyPlace(RoomView(3, 2, 0, 0), RoomView(3, 2, 3.1, 1), 0.5f);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_FALSE(v->same_place);
  EXPECT_EQ(fake.seen().size(), 3u);

  fake.Script({{R"({"same_place": true})"}});  // always missing "reason"
  auto bad = (*r)->VerifyPlace(RoomView(3, 2, 0, 0), RoomView(3, 2, 3.1, 1), 0.5f);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("lacks 'reason'"), std::string::npos)
      << bad.status().ToString();
  EXPECT_NE(bad.status().message().find("qwen2.5vl:7b"), std::string::npos);

  // Frontier ids that are not on the map are malformed too.
  FrontierInput in;
  Frontier f;
  f.id = 4;
  f.point = {1, 1};
  in.frontiers = {f};
  fake.Script({{R"({"keep": [9], "reason": "x"})"}, {R"({"keep": [4], "reason": "leads on"})"}});
  auto chosen = (*r)->ChooseFrontiers(in);
  ASSERT_TRUE(chosen.ok()) << chosen.status().ToString();
  EXPECT_EQ(chosen->keep, std::vector<uint32_t>{4});
}

TEST(RemoteReasonerTest, RetriesServerErrorsAndTimeOutsWithinTheDeadline) {
  FakeChat fake;
  fake.Script({{"", 503},
               {R"({"explore": false, "reason": "late"})", 200, 800},
               {R"({"explore": false, "reason": "the fridge is in view 1"})"}});
  auto endpoint = EndpointOf(fake);
  endpoint.timeout_ms = 300;
  auto r = MakeRemoteReasoner(endpoint);
  ASSERT_TRUE(r.ok());
  ExploreInput in;
  in.instruction = "where is the fridge?";
  in.decomposition.target_object = "fridge";
  in.recalled_episode_id = "ep-1";
  in.evidence_images = {RoomView(4, 2, 0.5, 1).rgb};
  auto d = (*r)->DecideExplore(in);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_FALSE(d->explore);
  EXPECT_EQ(fake.seen().back().images, 1);

  fake.Script({{"", 400}});  // a client error is not asked again
  const size_t before = fake.seen().size();
  auto refused = (*r)->DecideExplore(in);
  EXPECT_EQ(refused.status().code(), Code::kInvalidArgument);
  EXPECT_EQ(fake.seen().size(), before + 1);
}

TEST(RemoteReasonerTest, BoundsTheCallsInFlight) {
  FakeChat fake;
  fake.Script({{R"({"target_object": "mug", "relative_objects": [], "relative_areas": [],
                   "attributes": ["red"]})",
                200, 100}});
  auto endpoint = EndpointOf(fake);
  endpoint.max_concurrency = 2;
  auto r = MakeRemoteReasoner(endpoint);
  ASSERT_TRUE(r.ok());
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int i = 0; i < 6; ++i) {
    threads.emplace_back([&] { ok += (*r)->Decompose("find the red mug").ok() ? 1 : 0; });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok.load(), 6);
  EXPECT_LE(fake.max_in_flight(), 2);
  EXPECT_EQ(fake.seen().back().schema_name, "decompose");
}

TEST(RemoteReasonerTest, RoutesFallBackToTheBuiltInRulesOrFailAsConfigured) {
  FakeChat fake;
  fake.Script({{"", 500}});
  auto endpoint = EndpointOf(fake);
  endpoint.max_attempts = 1;
  ReasonerRoutes routes;
  routes.verify_place = "remote";
  auto fallback = MakeRoutedReasoner(MakeBuiltinReasoner({}),
                                     std::move(MakeRemoteReasoner(endpoint)).value(), routes);
  // The built-in rule decides: similar and close.
  auto v = fallback->VerifyPlace(RoomView(3, 2, 0, 0), RoomView(3.5, 2, 0, 1), 0.9f);
  ASSERT_TRUE(v.ok());
  EXPECT_TRUE(v->same_place);
  EXPECT_NE(v->reason.find("similarity 0.90"), std::string::npos) << v->reason;
  // Decisions routed to the built-in reasoner never reach the endpoint.
  const size_t before = fake.seen().size();
  ASSERT_TRUE(fallback->Decompose("where is the sofa").ok());
  EXPECT_EQ(fake.seen().size(), before);

  routes.on_remote_failure = "fail";
  auto strict = MakeRoutedReasoner(MakeBuiltinReasoner({}),
                                   std::move(MakeRemoteReasoner(endpoint)).value(), routes);
  auto failed = strict->VerifyPlace(RoomView(3, 2, 0, 0), RoomView(3.5, 2, 0, 1), 0.9f);
  ASSERT_FALSE(failed.ok());
  EXPECT_EQ(failed.status().code(), Code::kUnavailable);
  EXPECT_NE(failed.status().message().find("scripted failure"), std::string::npos);
}

TEST(RemoteReasonerTest, PromptTemplatesComeFromFilesAndAreChecked) {
  FakeChat fake;
  auto endpoint = EndpointOf(fake);
  endpoint.prompt_dir = "/nonexistent-himm-prompts";
  auto missing = MakeRemoteReasoner(endpoint);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("decompose.v1.txt"), std::string::npos);
  endpoint.prompt_dir = std::string(HIMM_SOURCE_DIR) + "/server/prompts";
  EXPECT_TRUE(MakeRemoteReasoner(endpoint).ok());
  endpoint.prompt_dir.clear();
  endpoint.base_url = "ftp://example";
  EXPECT_EQ(MakeRemoteReasoner(endpoint).status().code(), Code::kInvalidArgument);
}

}  // namespace
}  // namespace remote_reasoner_test
}  // namespace himm::server
