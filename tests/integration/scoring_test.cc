// Real-benchmark scoring: LLM-Match with a judge behind a local OpenAI-protocol server, and
// GOAT-Bench success and SPL, against hand-computed cases; the himm-score program.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "himm/common/child_process.h"
#include "himm/common/clock.h"
#include "scoring.h"
// httplib (in fake_chat.h) comes last: its resolv.h defines a macro that breaks Eigen.
#include "fake_chat.h"

namespace himm::scoring {
namespace scoring_test {
namespace {

namespace fs = std::filesystem;
using testing::FakeChat;
using testing::Reply;

std::string Mark(int m) {
  return R"({"mark": )" + std::to_string(m) + R"(, "reason": "compared"})";
}

std::vector<EqaQuestion> Questions() {
  return {
      {"q1", "What colour is the sofa?", "blue", {}, "attribute recognition"},
      {"q2", "Where is the kettle?", "on the counter", {"in the kitchen"}, "object localization"},
      {"q3", "Is the door open?", "yes", {}, "object state recognition"},
      {"q4", "How many chairs are there?", "four", {}, "attribute recognition"}};
}

// q1 right (5) with l = 4, p = 8; q2 half right (3) with l = p = 5; q3 answered with blanks
// (unanswered); q4 has no prediction. LLM-Match = (100 + 50 + 0 + 0) / 4 = 37.5;
// LLM-Match x SPL = (100 * 0.5 + 50 * 1 + 0 + 0) / 4 = 25.
std::vector<EqaPrediction> Predictions() {
  return {{"q1", "Blue.", 8.0, 4.0}, {"q2", "next to the stove", 5.0, 5.0}, {"q3", "  ", 3.0, 2.0}};
}

server::ChatEndpoint Endpoint(const FakeChat& chat) {
  server::ChatEndpoint e;
  e.base_url = chat.base_url();
  e.model = "judge-model";
  e.api_key_env = "HIMM_TEST_NO_KEY";
  e.timeout_ms = 5000;
  return e;
}

TEST(ScoringTest, LlmMatchAndLlmMatchTimesSplByHand) {
  FakeChat chat;
  chat.Script({{Mark(5)}, {Mark(3)}});
  auto judge = MakeLlmJudge(Endpoint(chat));
  ASSERT_TRUE(judge.ok()) << judge.status().ToString();
  size_t calls = 0;
  auto scores = ScoreEqa(Questions(), Predictions(), **judge, [&](size_t, size_t) { ++calls; });
  ASSERT_TRUE(scores.ok()) << scores.status().ToString();
  EXPECT_EQ(calls, 4u);
  ASSERT_EQ(scores->size(), 4u);
  EXPECT_EQ((*scores)[0].mark, 5);
  EXPECT_DOUBLE_EQ((*scores)[0].spl, 0.5);
  EXPECT_EQ((*scores)[1].mark, 3);
  EXPECT_DOUBLE_EQ((*scores)[1].points, 50.0);
  EXPECT_FALSE((*scores)[2].answered) << "blank is unanswered";
  EXPECT_EQ((*scores)[2].spl, 0.0) << "an unanswered question scores SPL 0";
  EXPECT_FALSE((*scores)[3].answered);
  const EqaSummary m = Summarise(*scores);
  EXPECT_DOUBLE_EQ(m.llm_match, 37.5);
  EXPECT_DOUBLE_EQ(m.llm_match_spl, 25.0);
  EXPECT_EQ(m.answered, 2u);
  EXPECT_DOUBLE_EQ(m.per_category.at("attribute recognition").first, 50.0);  // (100 + 0) / 2

  // Only answered questions went to the judge, with what it needs to mark them.
  const auto seen = chat.seen();
  ASSERT_EQ(seen.size(), 2u);
  EXPECT_EQ(seen[0].model, "judge-model");
  EXPECT_EQ(seen[0].schema_name, "llm_match");
  EXPECT_NE(seen[0].text.find("What colour is the sofa?"), std::string::npos);
  EXPECT_NE(seen[0].text.find("Correct answer: blue"), std::string::npos);
  EXPECT_NE(seen[0].text.find("Response: Blue."), std::string::npos);
  EXPECT_NE(seen[1].text.find("Also correct: in the kitchen"), std::string::npos);
  EXPECT_EQ(LlmMatchPoints(1), 0.0);
  EXPECT_EQ(LlmMatchPoints(4), 75.0);
}

TEST(ScoringTest, AMarkOutOfRangeIsAskedAgainAndAFailingJudgeIsAnError) {
  FakeChat chat;
  chat.Script({{Mark(7)}, {"five"}, {Mark(4)}});
  auto judge = MakeLlmJudge(Endpoint(chat));
  ASSERT_TRUE(judge.ok());
  auto mark = (*judge)->Mark(Questions()[0], "blue");
  ASSERT_TRUE(mark.ok()) << mark.status().ToString();
  EXPECT_EQ(*mark, 4);
  EXPECT_EQ(chat.seen().size(), 3u);

  FakeChat down;
  down.Script({{"", 500}});
  auto failing = MakeLlmJudge(Endpoint(down));
  ASSERT_TRUE(failing.ok());
  auto scores = ScoreEqa(Questions(), Predictions(), **failing);
  ASSERT_FALSE(scores.ok());
  EXPECT_NE(scores.status().message().find("q1"), std::string::npos) << scores.status().ToString();
}

TEST(ScoringTest, ReadsTheRealAeqaQuestionsAndRejectsBadPredictions) {
  auto qs = LoadEqaQuestions(std::string(HIMM_SOURCE_DIR) +
                             "/tests/data/benchmarks/aeqa_questions-184.json");
  ASSERT_TRUE(qs.ok()) << qs.status().ToString();
  EXPECT_EQ(qs->size(), 184u);
  EXPECT_FALSE(qs->front().category.empty());

  class Never final : public Judge {
   public:
    Result<int> Mark(const EqaQuestion&, const std::string&) override { return 5; }
  } never;
  auto unknown = ScoreEqa(*qs, {{"no-such-question", "x", {}, {}}}, never);
  EXPECT_EQ(unknown.status().code(), Code::kInvalidArgument);
  auto twice = ScoreEqa(
      *qs, {{qs->front().question_id, "x", {}, {}}, {qs->front().question_id, "y", {}, {}}}, never);
  EXPECT_EQ(twice.status().code(), Code::kInvalidArgument);
  auto none = ScoreEqa(*qs, {}, never);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ(Summarise(*none).llm_match, 0.0) << "nothing answered scores 0";
}

TEST(ScoringTest, GoatSuccessAndSplByHand) {
  const std::vector<GoatSubtask> runs = {
      {"e1", 0, true, 0.6, 8.0, 4.0},   // success, SPL 0.5
      {"e1", 1, true, 1.2, 3.0, 3.0},   // stopped 1.2 m off: failure
      {"e2", 0, false, 0.2, 5.0, 5.0},  // at the goal but never called stop: failure
      {"e2", 1, true, 0.0, 0.0, 0.0}};  // started at the goal and stopped: SPL 1
  const GoatSummary m = ScoreGoat(runs);
  EXPECT_EQ(m.subtasks, 4u);
  EXPECT_EQ(m.episodes, 2u);
  EXPECT_DOUBLE_EQ(m.success, 0.5);
  EXPECT_DOUBLE_EQ(m.spl, (0.5 + 1.0) / 4);
  EXPECT_DOUBLE_EQ(ScoreGoat(runs, 1.5).success, 0.75) << "a wider success radius";
}

TEST(ScoringTest, TheScoringProgram) {
  const fs::path dir = fs::temp_directory_path() / RandomId("himm-score-test-");
  fs::create_directories(dir);
  {
    std::ofstream goat(dir / "goat.jsonl");
    goat
        << R"({"episode_id": "e1", "subtask": 0, "called_stop": true, "distance_to_goal": 0.5, "path_length": 10, "shortest_path_length": 5})"
           "\n"
        << R"({"episode_id": "e1", "subtask": 1, "called_stop": false, "distance_to_goal": 3, "path_length": 4, "shortest_path_length": 2})"
           "\n";
    std::ofstream q(dir / "questions.json");
    q << R"([{"question_id": "q1", "question": "What colour is the sofa?", "answer": "blue", "category": "attribute recognition"}])";
    std::ofstream p(dir / "predictions.json");
    p << R"([{"question_id": "q1", "answer": "blue", "path_length": 6, "shortest_path_length": 3}])";
    std::ofstream bad(dir / "bad.json");
    bad << "{not json";
  }
  auto r = himm::Run(HIMM_SCORE_BIN, {"--json", "goat", "--runs", (dir / "goat.jsonl").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto g = nlohmann::json::parse(r.out);
  EXPECT_DOUBLE_EQ(g["success"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(g["spl"].get<double>(), 0.25);

  FakeChat chat;
  chat.Script({{Mark(4)}});
  r = himm::Run(HIMM_SCORE_BIN,
                {"--json", "eqa", "--questions", (dir / "questions.json").string(), "--predictions",
                 (dir / "predictions.json").string(), "--judge-url", chat.base_url(),
                 "--api-key-env", "HIMM_TEST_NO_KEY"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto e = nlohmann::json::parse(r.out);
  EXPECT_DOUBLE_EQ(e["llm_match"].get<double>(), 75.0);
  EXPECT_DOUBLE_EQ(e["llm_match_spl"].get<double>(), 37.5);

  r = himm::Run(HIMM_SCORE_BIN, {"goat", "--runs", (dir / "bad.json").string()});
  EXPECT_EQ(r.exit_code, 5) << "input rejected as invalid: " << r.err;
  r = himm::Run(HIMM_SCORE_BIN, {"goat"});
  EXPECT_EQ(r.exit_code, 2) << "usage error";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace scoring_test
}  // namespace himm::scoring
