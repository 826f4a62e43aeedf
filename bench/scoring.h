#pragma once

// Scoring of real-benchmark runs, for people who run a himm-backed agent in Habitat:
//
//  - OpenEQA / A-EQA: LLM-Match — an OpenAI-compatible judge marks each answer 1 to 5 against
//    the ground truth (and the extra answers, when the dataset has them); the score is the
//    mean of 100 (s - 1) / 4. LLM-Match x SPL weights each question's score by
//    l_gt / max(l_gt, p); an unanswered question scores 1 (0 points) and SPL 0.
//  - GOAT-Bench: per subtask, success when the agent called stop within the success distance
//    of a goal; SPL = success * l_gt / max(l_gt, p); averaged over subtasks.
//
// Formats are in docs/benchmarks.md ("Scoring real-benchmark runs").

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "himm/common/status.h"
#include "himm/server/chat_client.h"

namespace himm::scoring {

// One OpenEQA question: the dataset's fields the score uses.
struct EqaQuestion {
  std::string question_id;
  std::string question;
  std::string answer;
  std::vector<std::string> extra_answers;
  std::string category;
};

// One prediction: the agent's answer (absent or empty: unanswered) and, for SPL, the path
// driven and the shortest path to what the question is about, in metres.
struct EqaPrediction {
  std::string question_id;
  std::string answer;
  std::optional<double> path_length;
  std::optional<double> shortest_path_length;
};

// OpenEQA's dataset file: a JSON array of questions.
Result<std::vector<EqaQuestion>> LoadEqaQuestions(const std::string& path);
// A JSON array of {"question_id", "answer", "path_length"?, "shortest_path_length"?}.
Result<std::vector<EqaPrediction>> LoadEqaPredictions(const std::string& path);

// Marks an answer 1 (wrong) to 5 (matches).
class Judge {
 public:
  virtual ~Judge() = default;
  virtual Result<int> Mark(const EqaQuestion& q, const std::string& response) = 0;
};
// The judge as an OpenAI-compatible chat model (the llm_match prompt template).
Result<std::unique_ptr<Judge>> MakeLlmJudge(server::ChatEndpoint endpoint);

// LLM-Match points of a mark: 100 (s - 1) / 4.
double LlmMatchPoints(int mark);

struct EqaScore {
  std::string question_id, category;
  bool answered = false;
  bool has_paths = false;  // the prediction gave both path lengths
  int mark = 1;
  double points = 0;      // 100 (mark - 1) / 4
  double spl = 0;         // l_gt / max(l_gt, p); 0 unanswered or without paths
  double points_spl = 0;  // points * spl
};

struct EqaSummary {
  size_t questions = 0, answered = 0, with_paths = 0;
  double llm_match = 0;      // mean points
  double llm_match_spl = 0;  // mean points * spl (questions with paths; 0 without)
  std::map<std::string, std::pair<double, size_t>> per_category;  // mean points, count
};

// Scores every question of `questions` (predictions matched by question_id; a question
// without a prediction is unanswered). `progress` is called after each question.
Result<std::vector<EqaScore>> ScoreEqa(const std::vector<EqaQuestion>& questions,
                                       const std::vector<EqaPrediction>& predictions, Judge& judge,
                                       const std::function<void(size_t, size_t)>& progress = {});
EqaSummary Summarise(const std::vector<EqaScore>& scores);

// One GOAT-Bench subtask as an agent's run recorded it.
struct GoatSubtask {
  std::string episode_id;
  int subtask = 0;
  bool called_stop = false;
  double distance_to_goal = 0;  // metres, at the stop
  double path_length = 0;
  double shortest_path_length = 0;  // geodesic from the subtask's start to the goal
};
// JSON lines or a JSON array of {"episode_id", "subtask", "called_stop", "distance_to_goal",
// "path_length", "shortest_path_length"}.
Result<std::vector<GoatSubtask>> LoadGoatSubtasks(const std::string& path);

struct GoatSummary {
  size_t subtasks = 0, episodes = 0;
  double success = 0, spl = 0;  // means over subtasks, 0..1
};
GoatSummary ScoreGoat(const std::vector<GoatSubtask>& subtasks, double success_distance = 1.0);

}  // namespace himm::scoring
