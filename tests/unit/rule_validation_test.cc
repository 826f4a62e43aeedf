#include "himm/client/rule_validation.h"

#include <gtest/gtest.h>

namespace himm::client {
namespace rule_validation_test {
namespace {

constexpr char kStove[] = "looking for the stove, with frontiers leading different ways";

// A select_frontier rule for the stove learned from the episodes `sources`.
Rule StoveRule(const std::string& id, const std::string& then,
               const std::vector<std::string>& sources) {
  Rule r;
  r.rule_id = id;
  r.key = "select_frontier";
  r.form = RuleForm::kSituationSuggestion;
  r.when = kStove;
  r.then = then;
  for (const std::string& s : sources) r.sources.push_back({s, {}});
  r.support = static_cast<uint32_t>(sources.size());
  return r;
}

const RuleVerdict& Of(const std::vector<RuleVerdict>& verdicts, const std::string& id) {
  for (const RuleVerdict& v : verdicts) {
    if (v.rule.rule_id == id) return v;
  }
  ADD_FAILURE() << "no verdict on " << id;
  return verdicts.front();
}

TEST(RuleValidationTest, APlaceRuleIsKeptWhenLearnedWithoutAHouseItHeldThere) {
  // Four houses looked for the stove: in three it stood in a kitchen, in one in a corridor;
  // a sink stood beside it in one house only.
  const std::map<std::string, std::string> environment_of = {{"a-1", "house-a"},
                                                             {"a-2", "house-a"},
                                                             {"b-1", "house-b"},
                                                             {"c-1", "house-c"},
                                                             {"d-1", "house-d"}};
  const std::vector<Rule> rules = {
      StoveRule("kitchen", "prefer the frontier into the kitchen", {"a-1", "a-2", "b-1", "c-1"}),
      StoveRule("corridor", "prefer the frontier into the corridor", {"d-1"}),
      StoveRule("sink", "prefer the frontier toward the sink", {"a-1", "a-2"}),
  };
  const auto verdicts = CrossValidateRules(rules, environment_of);
  ASSERT_EQ(verdicts.size(), 3u);

  // Learned without each of the four houses, "kitchen" held in three of them.
  const RuleVerdict& kitchen = Of(verdicts, "kitchen");
  EXPECT_TRUE(kitchen.validated);
  EXPECT_EQ(kitchen.houses, (std::vector<std::string>{"house-a", "house-b", "house-c"}));
  EXPECT_EQ(kitchen.looked, (std::vector<std::string>{"house-a", "house-b", "house-c", "house-d"}));
  EXPECT_EQ(kitchen.tested, 4u);
  EXPECT_EQ(kitchen.confirmed, 3u);
  EXPECT_TRUE(kitchen.kept) << kitchen.reason;
  EXPECT_NE(kitchen.reason.find("held in 3 of 4 houses"), std::string::npos) << kitchen.reason;
  EXPECT_NE(kitchen.reason.find("not in house-d"), std::string::npos) << kitchen.reason;

  // One house taught "corridor" and "sink", two episodes of one house are still one house:
  // learned from it alone, neither held in any other house that looked.
  for (const char* id : {"corridor", "sink"}) {
    const RuleVerdict& v = Of(verdicts, id);
    EXPECT_EQ(v.tested, 3u) << id;
    EXPECT_EQ(v.confirmed, 0u) << id;
    EXPECT_FALSE(v.kept) << id << ": " << v.reason;
  }
}

TEST(RuleValidationTest, UntestedPlaceRulesAreDroppedOtherRulesAreKeptUntested) {
  Rule verify;
  verify.rule_id = "verify";
  verify.key = "verify_target";
  verify.when = "answering about the sofa without having verified it";
  verify.sources = {{"a-1", {}}};
  const std::vector<Rule> rules = {
      StoveRule("only", "prefer the frontier into the kitchen", {"a-1"}),
      StoveRule("gone", "prefer the frontier into the hall", {"deleted-episode"}), verify};
  const auto verdicts = CrossValidateRules(rules, {{"a-1", "house-a"}});
  const RuleVerdict& only = Of(verdicts, "only");
  EXPECT_EQ(only.tested, 0u);
  EXPECT_FALSE(only.kept);
  EXPECT_NE(only.reason.find("untested"), std::string::npos) << only.reason;
  EXPECT_TRUE(Of(verdicts, "gone").houses.empty()) << "a deleted episode counts for no house";
  EXPECT_FALSE(Of(verdicts, "gone").kept);
  const RuleVerdict& v = Of(verdicts, "verify");
  EXPECT_FALSE(v.validated);
  EXPECT_TRUE(v.kept);

  // A stricter share drops what a looser one keeps.
  const std::map<std::string, std::string> env = {
      {"a", "house-a"}, {"b", "house-b"}, {"c", "house-c"}, {"d", "house-d"}};
  const std::vector<Rule> half = {StoveRule("half", "into the kitchen", {"a", "b"}),
                                  StoveRule("rest", "into the corridor", {"c", "d"})};
  EXPECT_TRUE(Of(CrossValidateRules(half, env), "half").kept) << "2 of 4 at 0.5";
  RuleValidationOptions strict;
  strict.min_precision = 0.75;
  EXPECT_FALSE(Of(CrossValidateRules(half, env, strict), "half").kept);
}

}  // namespace
}  // namespace rule_validation_test
}  // namespace himm::client
