// himm-score: scores real-benchmark runs.
//
//   himm-score eqa --questions open-eqa.json --predictions answers.json
//                  --judge-url http://127.0.0.1:8000/v1 --judge-model gpt-4o [--json]
//   himm-score goat --runs goat-subtasks.jsonl [--success-distance 1.0] [--json]
//
// Exit codes: 0 scored, 1 the judge failed, 2 usage error, 5 input rejected as invalid.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "himm/common/logging.h"
#include "scoring.h"

namespace {

using namespace himm;
using nlohmann::json;

int Fail(const Status& st) {
  std::fprintf(stderr, "himm-score: %s\n", st.ToString().c_str());
  return st.code() == Code::kInvalidArgument || st.code() == Code::kNotFound ? 5 : 1;
}

int RunGoat(const std::string& runs, double success_distance, bool json_out) {
  auto subtasks = scoring::LoadGoatSubtasks(runs);
  if (!subtasks.ok()) return Fail(subtasks.status());
  const scoring::GoatSummary m = scoring::ScoreGoat(*subtasks, success_distance);
  if (json_out) {
    std::printf("%s\n", json({{"subtasks", m.subtasks},
                              {"episodes", m.episodes},
                              {"success", m.success},
                              {"spl", m.spl}})
                            .dump(2)
                            .c_str());
  } else {
    std::printf("GOAT-Bench: %zu subtasks in %zu episodes\n  success %.1f%%\n  SPL     %.1f%%\n",
                m.subtasks, m.episodes, 100 * m.success, 100 * m.spl);
  }
  return 0;
}

void WriteEqaScores(const std::string& path, const std::vector<scoring::EqaScore>& scores) {
  std::ofstream out(path);
  for (const auto& s : scores) {
    out << json({{"question_id", s.question_id},
                 {"category", s.category},
                 {"answered", s.answered},
                 {"mark", s.mark},
                 {"points", s.points},
                 {"spl", s.spl},
                 {"points_spl", s.points_spl}})
               .dump()
        << "\n";
  }
}

void PrintEqaSummary(const scoring::EqaSummary& m, bool json_out) {
  if (json_out) {
    json cats = json::object();
    for (const auto& [c, v] : m.per_category) {
      cats[c] = {{"llm_match", v.first}, {"questions", v.second}};
    }
    std::printf("%s\n", json({{"questions", m.questions},
                              {"answered", m.answered},
                              {"with_paths", m.with_paths},
                              {"llm_match", m.llm_match},
                              {"llm_match_spl", m.llm_match_spl},
                              {"per_category", cats}})
                            .dump(2)
                            .c_str());
    return;
  }
  std::printf(
      "OpenEQA: %zu questions, %zu answered, %zu with paths\n  LLM-Match        %.1f\n"
      "  LLM-Match x SPL  %.1f\n",
      m.questions, m.answered, m.with_paths, m.llm_match, m.llm_match_spl);
  for (const auto& [c, v] : m.per_category) {
    std::printf("  %-28s %5.1f  (%zu)\n", c.empty() ? "(no category)" : c.c_str(), v.first,
                v.second);
  }
}

int RunEqa(const std::string& questions, const std::string& predictions,
           const server::ChatEndpoint& judge, const std::string& scores_out, bool json_out) {
  auto qs = scoring::LoadEqaQuestions(questions);
  if (!qs.ok()) return Fail(qs.status());
  auto ps = scoring::LoadEqaPredictions(predictions);
  if (!ps.ok()) return Fail(ps.status());
  auto j = scoring::MakeLlmJudge(judge);
  if (!j.ok()) return Fail(j.status());
  auto scores = scoring::ScoreEqa(*qs, *ps, **j, [](size_t done, size_t total) {
    std::fprintf(stderr, "\rjudging %zu/%zu", done, total);
    if (done == total) std::fprintf(stderr, "\n");
  });
  if (!scores.ok()) return Fail(scores.status());
  if (!scores_out.empty()) WriteEqaScores(scores_out, *scores);
  PrintEqaSummary(scoring::Summarise(*scores), json_out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  himm::LogToStderr("himm-score", "warn");
  CLI::App app{"himm-score: LLM-Match (OpenEQA), LLM-Match x SPL and GOAT-Bench success/SPL"};
  app.require_subcommand(1);
  bool json_out = false;
  app.add_flag("--json", json_out, "Print machine-readable JSON");

  std::string questions, predictions, scores_out;
  server::ChatEndpoint judge;
  judge.model = "gpt-4o";
  CLI::App* eqa = app.add_subcommand("eqa", "LLM-Match and LLM-Match x SPL of OpenEQA answers");
  eqa->add_option("--questions", questions, "OpenEQA dataset JSON (question_id, question, answer)")
      ->required();
  eqa->add_option("--predictions", predictions,
                  "JSON array of {question_id, answer, path_length, shortest_path_length}")
      ->required();
  eqa->add_option("--judge-url", judge.base_url, "OpenAI-compatible base URL up to /v1")
      ->capture_default_str();
  eqa->add_option("--judge-model", judge.model, "Judge model")->capture_default_str();
  eqa->add_option("--api-key-env", judge.api_key_env, "Environment variable with the API key")
      ->capture_default_str();
  eqa->add_option("--timeout-ms", judge.timeout_ms, "Deadline per judge call")
      ->capture_default_str();
  eqa->add_option("--scores", scores_out, "Write one JSON line per question here");

  std::string runs;
  double success_distance = 1.0;
  CLI::App* goat = app.add_subcommand("goat", "GOAT-Bench success and SPL over subtasks");
  goat->add_option("--runs", runs,
                   "JSON lines of {episode_id, subtask, called_stop, distance_to_goal, "
                   "path_length, shortest_path_length}")
      ->required();
  goat->add_option("--success-distance", success_distance, "Metres (default 1.0)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }

  if (goat->parsed()) return RunGoat(runs, success_distance, json_out);
  return RunEqa(questions, predictions, judge, scores_out, json_out);
}
