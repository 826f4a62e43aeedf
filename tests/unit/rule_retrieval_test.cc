// Rule retrieval on the real A-EQA questions: rules extracted from questions of a category
// are retrieved for held-out questions of the same category more often than chance.

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "himm/server/core.h"
#include "test_util.h"

namespace himm::server {
namespace rule_retrieval_test {
namespace {

namespace fs = std::filesystem;

TEST(RuleRetrievalTest, HeldOutAeqaQuestionsRetrieveRulesOfTheirOwnCategory) {
  const fs::path file = fs::path(HIMM_SOURCE_DIR) / "tests/data/benchmarks/aeqa_questions-184.json";
  ASSERT_TRUE(fs::exists(file)) << file;
  std::ifstream in(file);
  const auto questions = nlohmann::json::parse(in);
  ASSERT_EQ(questions.size(), 184u);

  testing::TempDir tmp;
  ServerConfig config;
  config.store.path = tmp.file("himm.db");
  config.store.synchronous = "normal";
  config.semantic.rule_merge_similarity = 1.01;  // one rule per question: measure retrieval only
  auto core = Core::Start(config);
  ASSERT_TRUE(core.ok()) << core.status().ToString();
  MemoryService& service = (*core)->service();

  // Every fourth question is held out; the others each leave one rule, as extraction from a
  // training episode of that question would.
  std::vector<Rule> rules;
  std::vector<std::pair<std::string, std::string>> held_out;  // question, category
  std::map<std::string, int> train_per_category;
  for (size_t i = 0; i < questions.size(); ++i) {
    const std::string q = questions[i]["question"], category = questions[i]["category"];
    if (i % 4 == 3) {
      held_out.emplace_back(q, category);
      continue;
    }
    Rule r;
    r.key = "check_ready_to_answer";
    r.form = RuleForm::kSituationSuggestion;
    r.when = "ready to answer '" + q + "'";
    r.then = "check the evidence answers exactly this";
    r.category = category;
    r.question = q;
    rules.push_back(std::move(r));
    ++train_per_category[category];
  }
  auto added = service.ImportRules(rules);
  ASSERT_TRUE(added.ok()) << added.status().ToString();
  // The same question asked twice (A-EQA has such pairs) makes the same rule: it merges.
  ASSERT_GE(*added, rules.size() - 3);

  constexpr uint32_t kK = 5;
  std::map<std::string, std::pair<double, int>> precision;  // sum, count per category
  double total = 0, chance = 0;
  for (const auto& [question, category] : held_out) {
    RuleQuery q;
    q.question = question;
    q.k = kK;
    auto found = service.QueryRules(q);
    ASSERT_TRUE(found.ok()) << found.status().ToString();
    ASSERT_EQ(found->rules.size(), kK);
    int same = 0;
    for (const auto& s : found->rules) same += s.rule.category == category ? 1 : 0;
    const double p = static_cast<double>(same) / kK;
    precision[category].first += p;
    ++precision[category].second;
    total += p;
    chance += static_cast<double>(train_per_category[category]) / static_cast<double>(rules.size());
  }
  total /= static_cast<double>(held_out.size());
  chance /= static_cast<double>(held_out.size());
  std::printf(
      "A-EQA rule retrieval: %zu training rules, %zu held-out questions, precision@%u "
      "of the category %.3f, chance %.3f (%.1fx)\n",
      rules.size(), held_out.size(), kK, total, chance, total / chance);
  for (const auto& [category, pc] : precision) {
    std::printf(
        "  %-26s held out %2d  precision@%u %.3f  chance %.3f\n", category.c_str(), pc.second, kK,
        pc.first / pc.second,
        static_cast<double>(train_per_category[category]) / static_cast<double>(rules.size()));
  }
  EXPECT_GT(total, chance * 1.5)
      << "retrieval should find the question's category well above chance";
  ASSERT_TRUE((*core)->Stop().ok());
}

}  // namespace
}  // namespace rule_retrieval_test
}  // namespace himm::server
