#include "scoring.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "himm/common/metrics.h"

namespace himm::scoring {
namespace {

using nlohmann::json;

Result<json> ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open " + path);
  std::stringstream text;
  text << in.rdbuf();
  const std::string s = text.str();
  try {
    return json::parse(s);
  } catch (const json::exception&) {
    // JSON lines.
    json lines = json::array();
    std::istringstream ls(s);
    std::string line;
    int n = 0;
    while (std::getline(ls, line)) {
      ++n;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      try {
        lines.push_back(json::parse(line));
      } catch (const json::exception& e) {
        return Status::InvalidArgument(path + ": line " + std::to_string(n) + ": " + e.what());
      }
    }
    return lines;
  }
}

std::optional<double> Metres(const json& j, const char* key) {
  if (!j.contains(key) || j[key].is_null()) return std::nullopt;
  return j[key].get<double>();
}

class LlmJudge final : public Judge {
 public:
  explicit LlmJudge(std::unique_ptr<server::ChatClient> chat) : chat_(std::move(chat)) {}

  Result<int> Mark(const EqaQuestion& q, const std::string& response) override {
    static const json schema =
        server::ObjectSchema({{"mark", {{"type", "integer"}, {"minimum", 1}, {"maximum", 5}}},
                              {"reason", {{"type", "string"}}}});
    std::string extra;
    for (const std::string& a : q.extra_answers) extra += "\nAlso correct: " + a;
    HIMM_ASSIGN_OR_RETURN(json a, chat_->Ask("llm_match",
                                             {{"question", q.question},
                                              {"answer", q.answer},
                                              {"extra_answers", extra},
                                              {"response", response}},
                                             {}, schema));
    return a["mark"].get<int>();
  }

 private:
  std::unique_ptr<server::ChatClient> chat_;
};

}  // namespace

Result<std::vector<EqaQuestion>> LoadEqaQuestions(const std::string& path) {
  HIMM_ASSIGN_OR_RETURN(json j, ReadJson(path));
  if (!j.is_array()) return Status::InvalidArgument(path + ": not a JSON array of questions");
  std::vector<EqaQuestion> out;
  std::set<std::string> ids;
  for (size_t i = 0; i < j.size(); ++i) {
    try {
      EqaQuestion q;
      q.question_id = j[i].at("question_id").get<std::string>();
      q.question = j[i].at("question").get<std::string>();
      q.answer = j[i].at("answer").get<std::string>();
      q.category = j[i].value("category", "");
      if (j[i].contains("extra_answers") && j[i]["extra_answers"].is_array()) {
        q.extra_answers = j[i]["extra_answers"].get<std::vector<std::string>>();
      }
      if (!ids.insert(q.question_id).second) {
        return Status::InvalidArgument(path + ": question " + q.question_id + " appears twice");
      }
      out.push_back(std::move(q));
    } catch (const json::exception& e) {
      return Status::InvalidArgument(path + ": question " + std::to_string(i) + ": " + e.what());
    }
  }
  return out;
}

Result<std::vector<EqaPrediction>> LoadEqaPredictions(const std::string& path) {
  HIMM_ASSIGN_OR_RETURN(json j, ReadJson(path));
  if (!j.is_array()) return Status::InvalidArgument(path + ": not a JSON array of predictions");
  std::vector<EqaPrediction> out;
  for (size_t i = 0; i < j.size(); ++i) {
    try {
      EqaPrediction p;
      p.question_id = j[i].at("question_id").get<std::string>();
      if (j[i].contains("answer") && !j[i]["answer"].is_null())
        p.answer = j[i]["answer"].get<std::string>();
      p.path_length = Metres(j[i], "path_length");
      p.shortest_path_length = Metres(j[i], "shortest_path_length");
      out.push_back(std::move(p));
    } catch (const json::exception& e) {
      return Status::InvalidArgument(path + ": prediction " + std::to_string(i) + ": " + e.what());
    }
  }
  return out;
}

Result<std::unique_ptr<Judge>> MakeLlmJudge(server::ChatEndpoint endpoint) {
  HIMM_ASSIGN_OR_RETURN(auto chat, server::ChatClient::Make(std::move(endpoint), {"llm_match"}));
  return std::unique_ptr<Judge>(new LlmJudge(std::move(chat)));
}

double LlmMatchPoints(int mark) { return 100.0 * (mark - 1) / 4.0; }

Result<std::vector<EqaScore>> ScoreEqa(const std::vector<EqaQuestion>& questions,
                                       const std::vector<EqaPrediction>& predictions, Judge& judge,
                                       const std::function<void(size_t, size_t)>& progress) {
  std::map<std::string, const EqaPrediction*> by_id;
  for (const EqaPrediction& p : predictions) {
    if (!by_id.emplace(p.question_id, &p).second) {
      return Status::InvalidArgument("question " + p.question_id + " is predicted twice");
    }
  }
  std::set<std::string> known;
  for (const EqaQuestion& q : questions) known.insert(q.question_id);
  for (const EqaPrediction& p : predictions) {
    if (!known.contains(p.question_id)) {
      return Status::InvalidArgument("prediction for unknown question " + p.question_id);
    }
  }
  std::vector<EqaScore> out;
  for (size_t i = 0; i < questions.size(); ++i) {
    const EqaQuestion& q = questions[i];
    EqaScore s;
    s.question_id = q.question_id;
    s.category = q.category;
    const auto it = by_id.find(q.question_id);
    const EqaPrediction* p = it == by_id.end() ? nullptr : it->second;
    s.answered = p != nullptr && p->answer.find_first_not_of(" \t\n") != std::string::npos;
    if (s.answered) {
      auto mark = judge.Mark(q, p->answer);
      if (!mark.ok()) return mark.status().WithContext("judging question " + q.question_id);
      s.mark = *mark;
      if (p->path_length && p->shortest_path_length) {
        s.has_paths = true;
        s.spl = PathEfficiency(*p->shortest_path_length, *p->path_length);
      }
    }
    s.points = LlmMatchPoints(s.mark);
    s.points_spl = s.points * s.spl;
    out.push_back(s);
    if (progress) progress(i + 1, questions.size());
  }
  return out;
}

EqaSummary Summarise(const std::vector<EqaScore>& scores) {
  EqaSummary m;
  m.questions = scores.size();
  for (const EqaScore& s : scores) {
    m.answered += s.answered;
    m.with_paths += s.has_paths;
    m.llm_match += s.points;
    m.llm_match_spl += s.points_spl;
    auto& [sum, n] = m.per_category[s.category];
    sum += s.points;
    ++n;
  }
  if (m.questions > 0) {
    m.llm_match /= static_cast<double>(m.questions);
    m.llm_match_spl /= static_cast<double>(m.questions);
  }
  for (auto& [category, v] : m.per_category) v.first /= static_cast<double>(v.second);
  return m;
}

Result<std::vector<GoatSubtask>> LoadGoatSubtasks(const std::string& path) {
  HIMM_ASSIGN_OR_RETURN(json j, ReadJson(path));
  if (!j.is_array()) j = json::array({j});
  std::vector<GoatSubtask> out;
  for (size_t i = 0; i < j.size(); ++i) {
    try {
      GoatSubtask t;
      t.episode_id = j[i].at("episode_id").get<std::string>();
      t.subtask = j[i].at("subtask").get<int>();
      t.called_stop = j[i].at("called_stop").get<bool>();
      t.distance_to_goal = j[i].at("distance_to_goal").get<double>();
      t.path_length = j[i].at("path_length").get<double>();
      t.shortest_path_length = j[i].at("shortest_path_length").get<double>();
      out.push_back(t);
    } catch (const json::exception& e) {
      return Status::InvalidArgument(path + ": subtask " + std::to_string(i) + ": " + e.what());
    }
  }
  return out;
}

GoatSummary ScoreGoat(const std::vector<GoatSubtask>& subtasks, double success_distance) {
  GoatSummary m;
  std::set<std::string> episodes;
  for (const GoatSubtask& t : subtasks) {
    const bool success = t.called_stop && t.distance_to_goal <= success_distance;
    m.success += success;
    m.spl += success ? PathEfficiency(t.shortest_path_length, t.path_length) : 0.0;
    episodes.insert(t.episode_id);
  }
  m.subtasks = subtasks.size();
  m.episodes = episodes.size();
  if (m.subtasks > 0) {
    m.success /= static_cast<double>(m.subtasks);
    m.spl /= static_cast<double>(m.subtasks);
  }
  return m;
}

}  // namespace himm::scoring
