#include "himm/server/semantic_memory.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "himm/common/digest.h"
#include "himm/server/decomposition.h"

namespace himm::server {
namespace {

// How far along the ground truth past the deviation the landmarks are looked for, and how
// near to that point a camera must have been for its objects to count. Metres.
constexpr double kLookAhead = 1.5;
constexpr double kLandmarkRadius = 1.5;
// At most this many landmarks per rule: the most often seen.
constexpr size_t kLandmarks = 3;
// A target sighting counts as the ground truth's target this near where the ground truth
// ended; objects and views this near the target are its company. Metres.
constexpr double kTargetRadius = 2.0;
constexpr double kCompanyRadius = 2.0;

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Answers compared loosely: case, punctuation and surrounding space do not count.
std::string Normalised(const std::string& s) {
  std::string out;
  for (char c : Lower(s)) {
    if (std::isalnum(static_cast<unsigned char>(c)) || c == ' ') out.push_back(c);
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  while (!out.empty() && out.front() == ' ') out.erase(out.begin());
  return out;
}

// The point `ahead` metres along the polyline past its point nearest to `p`.
Eigen::Vector2d PointAhead(const std::vector<Eigen::Vector3d>& line, const Eigen::Vector3d& p,
                           double ahead) {
  size_t seg = 0;
  double best = 1e300, best_t = 0;
  for (size_t i = 0; i + 1 < line.size(); ++i) {
    const Eigen::Vector2d a = line[i].head<2>(), b = line[i + 1].head<2>();
    const Eigen::Vector2d ab = b - a;
    const double len2 = ab.squaredNorm();
    const double t = len2 > 0 ? std::clamp((p.head<2>() - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
    const double d = (a + t * ab - p.head<2>()).norm();
    if (d < best) {
      best = d;
      seg = i;
      best_t = t;
    }
  }
  if (line.size() < 2) return line.empty() ? p.head<2>() : line[0].head<2>();
  Eigen::Vector2d at = line[seg].head<2>() + best_t * (line[seg + 1] - line[seg]).head<2>();
  double left = ahead;
  for (size_t i = seg; i + 1 < line.size() && left > 0; ++i) {
    const Eigen::Vector2d next = line[i + 1].head<2>();
    const double d = (next - at).norm();
    if (d >= left) return at + (next - at) * (left / d);
    left -= d;
    at = next;
  }
  return at;
}

// The (at most `k`) labels counted at least `min_count` times, most counted first, ties in
// name order.
std::vector<std::string> MostCounted(const std::map<std::string, int>& counts, int min_count,
                                     size_t k) {
  std::vector<std::pair<int, std::string>> ranked;
  for (const auto& [label, n] : counts) {
    if (n >= min_count) ranked.emplace_back(-n, label);
  }
  std::sort(ranked.begin(), ranked.end());
  std::vector<std::string> out;
  for (size_t i = 0; i < ranked.size() && i < k; ++i) out.push_back(ranked[i].second);
  return out;
}

// The room type most views taken within `radius` of `xy` said (a place classifier's area
// label); empty when none did.
std::string RoomAt(const ExtractionInput& in, const Eigen::Vector2d& xy, double radius) {
  std::map<std::string, int> votes;
  for (const auto& s : in.steps) {
    if ((s.observation.pose.position.head<2>() - xy).norm() > radius) continue;
    for (const Region& r : s.observation.regions) {
      const std::string label = SplitLabel(r.label).first;
      if (IsArea(label)) ++votes[label];
    }
  }
  const std::vector<std::string> best = MostCounted(votes, 1, 1);
  return best.empty() ? "" : best.front();
}

struct Company {
  std::string room;                  // the room type the target stood in
  std::vector<std::string> objects;  // categories seen beside it, most often seen first
  std::vector<uint32_t> steps;       // the steps that saw the target there
};

// What stood with the target the episode saw within kTargetRadius of where its ground truth
// ended: the room type of the views that saw it from within kCompanyRadius, and the
// categories (not areas, not the target's) whose boxes those views placed within
// kCompanyRadius of it, seen in at least two views; at most kLandmarks.
Company CompanyOf(const ExtractionInput& in, const std::string& target,
                  const Eigen::Vector2d& end) {
  Company c;
  std::vector<Eigen::Vector2d> at;  // the target's box centres
  for (const auto& s : in.steps) {
    for (const Region& r : s.observation.regions) {
      if (!r.box_3d || SplitLabel(r.label).first != target) continue;
      const Eigen::Vector2d p = r.box_3d->centre().head<2>();
      if ((p - end).norm() > kTargetRadius) continue;
      at.push_back(p);
      if (c.steps.empty() || c.steps.back() != s.observation.step)
        c.steps.push_back(s.observation.step);
    }
  }
  if (at.empty()) return c;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : at) centre += p;
  centre /= static_cast<double>(at.size());
  c.room = RoomAt(in, centre, kCompanyRadius);
  std::map<std::string, int> views;
  for (const auto& s : in.steps) {
    std::set<std::string> here;
    for (const Region& r : s.observation.regions) {
      const std::string label = SplitLabel(r.label).first;
      if (!r.box_3d || label.empty() || label == target || IsArea(label)) continue;
      if ((r.box_3d->centre().head<2>() - centre).norm() <= kCompanyRadius) here.insert(label);
    }
    for (const std::string& l : here) ++views[l];
  }
  c.objects = MostCounted(views, 2, kLandmarks);
  return c;
}

}  // namespace

const std::vector<WorkflowSymbol>& AgentWorkflowSymbols() {
  static const std::vector<WorkflowSymbol> kSymbols = {
      {"instruction", false, "the task: a question to answer or objects to find"},
      {"target_object", false, "what the agent must find, from the instruction's decomposition"},
      {"current_state", false,
       "the cognitive state: exploration, target_verification, target_approaching, "
       "check_ready_to_answer"},
      {"candidate_frontiers", false, "frontiers of the current map, after memory pruning"},
      {"recalled_episode", false, "the prior experience recall selected, if any"},
      {"rules", false, "semantic-memory rules loaded for the instruction"},
      {"recall_memory", true, "episodic recall at the start and on re-entering known space"},
      {"select_frontier", true, "choose the frontier to explore next"},
      {"verify_target", true, "decide whether a detection is the target, from close"},
      {"approach_target", true, "move to the verified target"},
      {"check_ready_to_answer", true, "decide whether the evidence answers the question"},
      {"answer", true, "give the answer or declare the target reached"},
  };
  return kSymbols;
}

bool Workflow::Has(const std::string& name) const {
  return std::find(variables.begin(), variables.end(), name) != variables.end() ||
         std::find(functions.begin(), functions.end(), name) != functions.end();
}

Workflow AgentWorkflow() {
  Workflow w;
  w.pseudocode = AgentWorkflowPseudocode();
  for (const auto& s : AgentWorkflowSymbols()) {
    (s.function ? w.functions : w.variables).push_back(s.name);
  }
  return w;
}

bool IsSymbolName(const std::string& name) {
  if (name.empty() || name.size() > 64 || !std::isalpha(static_cast<unsigned char>(name[0]))) {
    return false;
  }
  return std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_';
  });
}

const std::string& AgentWorkflowPseudocode() {
  static const std::string kP = [] {
    std::ostringstream p;
    p << "# The agent's decision workflow (P). Variables:\n";
    for (const auto& s : AgentWorkflowSymbols()) {
      if (!s.function) p << "#   " << s.name << ": " << s.description << "\n";
    }
    p << "# Functions:\n";
    for (const auto& s : AgentWorkflowSymbols()) {
      if (s.function) p << "#   " << s.name << "(): " << s.description << "\n";
    }
    p << "target_object = decompose(instruction).target\n"
         "rules = query_rules(instruction)\n"
         "recalled_episode = recall_memory(observation)\n"
         "current_state = exploration\n"
         "loop each step:\n"
         "  observation = sense()\n"
         "  if current_state == exploration:\n"
         "    if target_object detected: current_state = target_verification\n"
         "    else if entered known space: recalled_episode = recall_memory(observation)\n"
         "    candidate_frontiers = prune(frontiers, recalled_episode)\n"
         "    move_toward(select_frontier(candidate_frontiers, rules))\n"
         "  elif current_state == target_verification:\n"
         "    if verify_target(observation, rules): current_state = target_approaching\n"
         "    else: current_state = exploration\n"
         "  elif current_state == target_approaching:\n"
         "    approach_target()\n"
         "    if close enough: current_state = check_ready_to_answer\n"
         "  elif current_state == check_ready_to_answer:\n"
         "    if check_ready_to_answer(evidence, rules): return answer()\n"
         "    else: current_state = exploration\n";
    return p.str();
  }();
  return kP;
}

std::vector<RuleDraft> BuiltinExtractRules(const ExtractionInput& in) {
  std::vector<RuleDraft> out;
  const Episode& e = in.episode;
  const std::string target =
      in.decomposition.target_object.empty() ? "target" : in.decomposition.target_object;
  const std::string about = e.category.empty() ? "" : " (" + e.category + ")";

  const std::string target_category = SplitLabel(target).first;
  const std::string looking =
      "looking for the " + target_category + ", with frontiers leading different ways";
  // 1. The room type the ground truth went on into at each deviation. Object landmarks seen
  // there are one house's furniture; the kind of room is what another house shares. Drafts
  // of one room are one rule explaining all their steps (RulesOfDrafts).
  for (uint32_t t : in.deviations.deviations) {
    if (t == 0 || t >= in.steps.size() || e.ground_truth_trajectory.size() < 2) continue;
    const Eigen::Vector3d on_track = in.steps[t - 1].observation.pose.position;
    const Eigen::Vector2d ahead = PointAhead(e.ground_truth_trajectory, on_track, kLookAhead);
    const std::string room = RoomAt(in, ahead, kLandmarkRadius);
    if (room.empty()) continue;
    out.push_back({"select_frontier",
                   RuleForm::kSituationSuggestion,
                   looking,
                   "prefer the frontier into the " + room +
                       ": a successful path went into one next, and turning away cost the search",
                   {in.steps[t].observation.step},
                   true});
  }
  // 4. The company the target keeps, where the ground truth ended: the room type it stood in
  // and the objects seen beside it. One rule each, so episodes of other houses that agree
  // merge into it.
  if (!e.ground_truth_trajectory.empty()) {
    const Eigen::Vector2d end = e.ground_truth_trajectory.back().head<2>();
    const Company c = CompanyOf(in, target_category, end);
    if (!c.room.empty()) {
      out.push_back(
          {"select_frontier", RuleForm::kSituationSuggestion, looking,
           "prefer the frontier into the " + c.room + ": the " + target_category + " stood in one",
           c.steps, true});
    }
    for (const std::string& o : c.objects) {
      out.push_back(
          {"select_frontier", RuleForm::kSituationSuggestion, looking,
           "prefer the frontier toward the " + o + ": the " + target_category + " stood beside one",
           c.steps, true});
    }
  }

  // 2 and 3. A wrong answer, with or without verification.
  const bool answered = !e.outcome.answer.empty() && !e.ground_truth_answer.empty();
  if (answered && Normalised(e.outcome.answer) != Normalised(e.ground_truth_answer)) {
    std::vector<uint32_t> verification;
    for (const auto& s : in.steps) {
      if (s.observation.cognitive_state == CognitiveState::kTargetVerification) {
        verification.push_back(s.observation.step);
      }
    }
    RuleDraft d;
    if (verification.empty()) {
      d.key = "verify_target";
      d.form = RuleForm::kProblemSolution;
      d.when = "answering a question about the " + target + about +
               " without having verified the " + target;
      d.then = "enter target_verification first: approach the " + target +
               " and look at it from close before answering";
    } else {
      d.key = "check_ready_to_answer";
      d.form = RuleForm::kSituationSuggestion;
      d.when = "ready to answer a question about the " + target + about + " after verifying it";
      d.then = "check that the evidence answers exactly what is asked; an answer like '" +
               e.outcome.answer + "' was wrong where '" + e.ground_truth_answer + "' was right";
      d.steps = verification;
    }
    d.templated = true;
    out.push_back(std::move(d));
  }
  return out;
}

std::string RuleId(const std::string& key, RuleForm form, const std::string& when,
                   const std::string& then) {
  uint64_t h = kFnvOffsetBasis;
  for (std::string_view part :
       {std::string_view(key), ToString(form), std::string_view(when), std::string_view(then)}) {
    const uint64_t n = part.size();
    h = Fnv1a64(&n, sizeof n, h);
    h = Fnv1a64(part.data(), part.size(), h);
  }
  char buf[24];
  std::snprintf(buf, sizeof buf, "rule-%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string RulesPromptBlock(const std::vector<Rule>& rules) {
  std::ostringstream b;
  b << "## Rules from past experience (semantic memory)\n"
       "Each rule is keyed to a variable or function of your decision workflow; apply it when "
       "its condition holds.\n";
  for (size_t i = 0; i < rules.size(); ++i) {
    b << i + 1 << ". [" << rules[i].key << "] " << RuleText(rules[i]) << "\n";
  }
  if (rules.empty()) b << "(no rules for this kind of question yet)\n";
  return b.str();
}

}  // namespace himm::server
