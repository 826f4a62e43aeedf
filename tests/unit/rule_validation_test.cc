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

// The verdict (RuleVerdict or TrialVerdict) on rule `id`.
template <typename Verdict>
const Verdict& Of(const std::vector<Verdict>& verdicts, const std::string& id) {
  for (const Verdict& v : verdicts) {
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

TEST(RuleValidationTest, ATrialInAHouseSeesTheRulesAsTheyWouldBeWithoutIt) {
  const std::map<std::string, std::string> environment_of = {
      {"a-1", "house-a"}, {"a-2", "house-a"}, {"b-1", "house-b"}};
  const std::vector<Rule> rules = {
      StoveRule("both", "prefer the frontier into the kitchen", {"a-1", "a-2", "b-1"}),
      StoveRule("a-only", "prefer the frontier toward the sink", {"a-1", "a-2"}),
      StoveRule("b-only", "prefer the frontier into the corridor", {"b-1"}),
      StoveRule("gone", "prefer the frontier into the hall", {"deleted-episode"})};
  // In house-a: "both" has one source elsewhere, "a-only" none; the others are as stored.
  EXPECT_EQ(SupportWithout(rules, environment_of, "house-a"),
            (std::map<std::string, uint32_t>{{"both", 1}, {"a-only", 0}}));
  EXPECT_EQ(SupportWithout(rules, environment_of, "house-b"),
            (std::map<std::string, uint32_t>{{"both", 2}, {"b-only", 0}}));
  EXPECT_TRUE(SupportWithout(rules, environment_of, "house-c").empty());
}

TEST(RuleValidationTest, ARuleIsDroppedWhenItsDecisionsInHeldOutHousesCost) {
  Rule verify;
  verify.rule_id = "verify";
  verify.key = "verify_target";
  Rule other;
  other.rule_id = "other";
  other.key = "decompose_task";
  const std::vector<Rule> rules = {StoveRule("pays", "into the kitchen", {"a-1"}),
                                   StoveRule("costs", "toward the sink", {"a-1"}),
                                   StoveRule("idle", "into the hall", {"a-1"}), verify, other};
  // "pays" decided two subtasks (+0.30 and -0.10: +0.10 on average), "costs" one (-0.10, with
  // "pays") and another alone (-0.15), "verify" three questions; "idle" nothing.
  const std::vector<RuleTrial> trials = {{"house-a", {"pays", "verify"}, 0.30},
                                         {"house-b", {"costs", "pays", "verify"}, -0.10},
                                         {"house-b", {"costs"}, -0.15},
                                         {"house-b", {"verify"}, 0.05},
                                         {"house-b", {}, 0.0}};
  RuleTrialOptions own;
  own.min_decisions = 1;  // every rule that decided something is judged on its own
  const auto verdicts = JudgeRuleTrials(rules, trials, own);
  const TrialVerdict& pays = Of(verdicts, "pays");
  EXPECT_EQ(pays.decided, 2u);
  EXPECT_EQ(pays.houses, (std::vector<std::string>{"house-a", "house-b"}));
  EXPECT_NEAR(pays.gain, 0.10, 1e-12);
  EXPECT_FALSE(pays.pooled);
  EXPECT_TRUE(pays.kept) << pays.reason;
  EXPECT_NE(pays.reason.find("decided 2 subtask(s) in house-a, house-b"), std::string::npos)
      << pays.reason;
  EXPECT_NE(pays.reason.find("judged on its own: +10.0 points"), std::string::npos) << pays.reason;

  const TrialVerdict& costs = Of(verdicts, "costs");
  EXPECT_EQ(costs.decided, 2u);
  EXPECT_NEAR(costs.gain, -0.125, 1e-12);
  EXPECT_FALSE(costs.kept) << costs.reason;
  EXPECT_NE(costs.reason.find("dropped"), std::string::npos) << costs.reason;

  const TrialVerdict& verify_v = Of(verdicts, "verify");
  EXPECT_EQ(verify_v.decided, 3u);
  EXPECT_NEAR(verify_v.gain, 0.25 / 3, 1e-12);
  EXPECT_TRUE(verify_v.kept);

  // "idle" decided nothing: it is judged with the three subtasks frontier rules decided, each
  // counted once (+0.30, -0.10, -0.15).
  const TrialVerdict& idle = Of(verdicts, "idle");
  EXPECT_EQ(idle.decided, 0u);
  EXPECT_TRUE(idle.pooled);
  EXPECT_EQ(idle.judged_on, 3u);
  EXPECT_NEAR(idle.judged_gain, 0.05 / 3, 1e-12);
  EXPECT_TRUE(idle.kept) << idle.reason;
  EXPECT_FALSE(Of(verdicts, "other").tried);
  EXPECT_TRUE(Of(verdicts, "other").kept);

  // A higher bar drops what the default keeps.
  RuleTrialOptions strict = own;
  strict.min_gain = 0.2;
  EXPECT_FALSE(Of(JudgeRuleTrials(rules, trials, strict), "pays").kept);
}

TEST(RuleValidationTest, ARuleWithFewDecisionsIsJudgedWithItsKind) {
  Rule verify;
  verify.rule_id = "verify";
  verify.key = "verify_target";
  const std::vector<Rule> rules = {StoveRule("lucky", "into the kitchen", {"a-1"}),
                                   StoveRule("steady", "into the corridor", {"a-1"}), verify};
  // "lucky" gained once by much; "steady" lost a little four times: frontier rules cost.
  const std::vector<RuleTrial> trials = {{"house-a", {"lucky"}, 0.40},
                                         {"house-a", {"steady"}, -0.20},
                                         {"house-b", {"steady"}, -0.10},
                                         {"house-b", {"steady"}, -0.10},
                                         {"house-c", {"steady"}, -0.10}};
  const auto verdicts = JudgeRuleTrials(rules, trials);  // at least 3 decisions of its own
  const TrialVerdict& lucky = Of(verdicts, "lucky");
  EXPECT_NEAR(lucky.gain, 0.40, 1e-12);
  EXPECT_TRUE(lucky.pooled);
  EXPECT_EQ(lucky.judged_on, 5u);
  EXPECT_NEAR(lucky.judged_gain, -0.02, 1e-12);
  EXPECT_FALSE(lucky.kept) << "one lucky subtask does not outweigh its kind: " << lucky.reason;
  EXPECT_NE(lucky.reason.find("judged with the 5 subtasks select_frontier rules decided"),
            std::string::npos)
      << lucky.reason;
  const TrialVerdict& steady = Of(verdicts, "steady");
  EXPECT_FALSE(steady.pooled);
  EXPECT_NEAR(steady.judged_gain, -0.125, 1e-12);
  EXPECT_FALSE(steady.kept);
  // No verify_target rule decided anything: nothing says what it costs.
  const TrialVerdict& v = Of(verdicts, "verify");
  EXPECT_TRUE(v.kept);
  EXPECT_EQ(v.judged_on, 0u);
  EXPECT_NE(v.reason.find("kept untried"), std::string::npos) << v.reason;
}

}  // namespace
}  // namespace rule_validation_test
}  // namespace himm::client
