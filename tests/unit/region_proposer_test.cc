// RegionProposer's reading of a model's answer: what it takes and what it refuses, by name.

#include "himm/server/region_proposer.h"

#include <gtest/gtest.h>

namespace himm::server {
namespace {

using nlohmann::json;

class RegionProposerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ChatEndpoint chat;
    chat.base_url = "http://127.0.0.1:9/v1";  // never called: Read only
    chat.model = "qwen-vl";
    chat.max_concurrency = 1;
    RegionProposalOptions o;
    o.propose = "remote";
    o.max_regions = 2;
    auto p = RegionProposer::Make(chat, o, ValidationLimits{});
    ASSERT_TRUE(p.ok()) << p.status().ToString();
    proposer_ = std::move(*p);
  }

  static json Region(const std::string& label, int x, int y, int w, int h) {
    return {{"label", label},
            {"confidence", 75},
            {"box", {{"x", x}, {"y", y}, {"width", w}, {"height", h}}}};
  }

  const Intrinsics k_{160, 120, 100, 100, 80, 60};
  std::unique_ptr<RegionProposer> proposer_;
};

TEST_F(RegionProposerTest, ABoxedAnswerBecomesRegionsOfHimmd) {
  auto r = proposer_->Read({{"regions", {Region("red sofa", 10, 20, 30, 40)}}}, k_);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->size(), 1u);
  EXPECT_EQ((*r)[0].label, "red sofa");
  EXPECT_FLOAT_EQ((*r)[0].score, 0.75f);
  EXPECT_EQ((*r)[0].box, (Box2D{10, 20, 30, 40}));
  EXPECT_EQ((*r)[0].source, "himmd:qwen-vl");
  EXPECT_EQ(proposer_->source(), "himmd:qwen-vl");
  auto none = proposer_->Read({{"regions", json::array()}}, k_);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->empty());
}

TEST_F(RegionProposerTest, WhatIsWrongWithAnAnswerIsNamed) {
  const struct {
    json answer;
    const char* says;
  } cases[] = {
      {{{"regions", {Region("sofa", 150, 0, 20, 10)}}}, "is not inside the 160x120 image"},
      {{{"regions", {Region("sofa", 0, 100, 10, 30)}}}, "is not inside the 160x120 image"},
      {{{"regions", {Region("", 0, 0, 10, 10)}}}, "regions[0].label is empty"},
      {{{"regions",
         {Region("so\xff"
                 "fa",
                 0, 0, 10, 10)}}},
       "regions[0].label"},
      {{{"regions", {Region("a", 0, 0, 1, 1), Region("b", 0, 0, 1, 1), Region("c", 0, 0, 1, 1)}}},
       "has 3 regions; at most 2"},
      {{{"regions", {Region("sofa", 0, 0, 0, 10)}}}, "width"},
      {{{"regions", {Region("sofa", -1, 0, 5, 10)}}}, "x"},
      {{{"boxes", json::array()}}, "regions"},
  };
  for (const auto& c : cases) {
    auto r = proposer_->Read(c.answer, k_);
    ASSERT_FALSE(r.ok()) << c.answer.dump();
    EXPECT_EQ(r.status().code(), Code::kInvalidArgument) << c.answer.dump();
    EXPECT_NE(r.status().message().find(c.says), std::string::npos)
        << c.answer.dump() << " -> " << r.status().message();
  }
}

TEST_F(RegionProposerTest, OptionsOutOfRangeAreRefused) {
  ChatEndpoint chat;
  RegionProposalOptions o;
  EXPECT_FALSE(RegionProposer::Make(chat, o, {}).ok()) << "propose none makes no proposer";
  o.propose = "remote";
  o.max_regions = 0;
  EXPECT_EQ(RegionProposer::Make(chat, o, {}).status().code(), Code::kInvalidArgument);
  o.max_regions = 4;
  o.queue = 0;
  EXPECT_EQ(RegionProposer::Make(chat, o, {}).status().code(), Code::kInvalidArgument);
}

}  // namespace
}  // namespace himm::server
