#include "himm/client/rule_validation.h"

#include <algorithm>
#include <set>

#include "himm/common/text.h"

namespace himm::client {
namespace {

std::string Houses(const std::vector<std::string>& houses) {
  std::string out;
  for (const std::string& h : houses) out += (out.empty() ? "" : ", ") + h;
  return out.empty() ? "no house" : out;
}

}  // namespace

std::vector<RuleVerdict> CrossValidateRules(
    const std::vector<Rule>& rules, const std::map<std::string, std::string>& environment_of,
    const RuleValidationOptions& options) {
  std::vector<RuleVerdict> out;
  std::map<std::pair<std::string, std::string>, std::set<std::string>> looked;
  for (const Rule& r : rules) {
    std::set<std::string> houses;
    for (const RuleSource& s : r.sources) {
      if (auto it = environment_of.find(s.episode_id); it != environment_of.end()) {
        houses.insert(it->second);
      }
    }
    looked[{r.key, r.when}].insert(houses.begin(), houses.end());
    RuleVerdict& v = out.emplace_back();
    v.rule = r;
    v.houses.assign(houses.begin(), houses.end());
  }
  for (RuleVerdict& v : out) {
    const std::set<std::string>& all = looked[{v.rule.key, v.rule.when}];
    v.looked.assign(all.begin(), all.end());
    v.validated =
        std::find(options.keys.begin(), options.keys.end(), v.rule.key) != options.keys.end();
    if (!v.validated) {
      v.reason = "kept untested: " + v.rule.key + " rules say what to do, not where things are";
      continue;
    }
    std::vector<std::string> held, failed;
    for (const std::string& h : v.looked) {
      const bool in_h = std::binary_search(v.houses.begin(), v.houses.end(), h);
      if (v.houses.size() <= (in_h ? 1u : 0u)) continue;  // not learned without h
      ++v.tested;
      (in_h ? held : failed).push_back(h);
    }
    v.confirmed = static_cast<uint32_t>(held.size());
    if (v.tested == 0) {
      v.kept = false;
      v.reason = "dropped: learned in " + Houses(v.houses) +
                 " only, and no other house looked for its target (untested)";
      continue;
    }
    const double precision = static_cast<double>(v.confirmed) / v.tested;
    v.kept = v.confirmed > 0 && precision >= options.min_precision;
    v.reason = std::string(v.kept ? "kept" : "dropped") + ": learned without each, it held in " +
               std::to_string(v.confirmed) + " of " + std::to_string(v.tested) + " houses (" +
               Fixed(precision) + ", at least " + Fixed(options.min_precision) +
               " needed); held in " + Houses(held) + "; not in " + Houses(failed);
  }
  return out;
}

Result<std::map<std::string, std::string>> SourceEnvironments(Client& client,
                                                              const std::vector<Rule>& rules,
                                                              CallOptions call) {
  std::map<std::string, std::string> environment_of;
  std::set<std::string> asked;
  for (const Rule& r : rules) {
    for (const RuleSource& s : r.sources) {
      if (!asked.insert(s.episode_id).second) continue;
      auto episode = client.GetEpisode(s.episode_id, call);
      if (episode.ok()) {
        environment_of[s.episode_id] = episode->environment_id;
      } else if (episode.status().code() != Code::kNotFound) {
        return episode.status();
      }
    }
  }
  return environment_of;
}

Result<std::vector<RuleVerdict>> CrossValidateStoredRules(Client& client,
                                                          const RuleValidationOptions& options,
                                                          CallOptions call) {
  HIMM_ASSIGN_OR_RETURN(std::vector<Rule> rules, client.ListRules("", "", call));
  HIMM_ASSIGN_OR_RETURN(auto environment_of, SourceEnvironments(client, rules, call));
  return CrossValidateRules(rules, environment_of, options);
}

std::map<std::string, uint32_t> SupportWithout(
    const std::vector<Rule>& rules, const std::map<std::string, std::string>& environment_of,
    const std::string& house) {
  std::map<std::string, uint32_t> out;
  for (const Rule& r : rules) {
    uint32_t there = 0;
    for (const RuleSource& s : r.sources) {
      const auto it = environment_of.find(s.episode_id);
      if (it != environment_of.end() && it->second == house) ++there;
    }
    if (there == 0) continue;
    const auto elsewhere = static_cast<uint32_t>(r.sources.size()) - there;
    out[r.rule_id] = elsewhere;
  }
  return out;
}

std::vector<TrialVerdict> JudgeRuleTrials(const std::vector<Rule>& rules,
                                          const std::vector<RuleTrial>& trials,
                                          const RuleTrialOptions& options) {
  std::map<std::string, std::vector<const RuleTrial*>> decided;
  for (const RuleTrial& t : trials) {
    for (const std::string& id : t.rules_decided) decided[id].push_back(&t);
  }
  std::vector<TrialVerdict> out;
  for (const Rule& r : rules) {
    TrialVerdict& v = out.emplace_back();
    v.rule = r;
    v.tried = std::find(options.keys.begin(), options.keys.end(), r.key) != options.keys.end();
    if (!v.tried) {
      v.reason = "kept untried: " + r.key + " rules do not change what the agent does";
      continue;
    }
    const auto it = decided.find(r.rule_id);
    if (it == decided.end()) {
      v.reason = "kept untried: it decided nothing in a house held out of its training";
      continue;
    }
    std::set<std::string> houses;
    double sum = 0;
    for (const RuleTrial* t : it->second) {
      houses.insert(t->house);
      sum += t->gain;
    }
    v.decided = static_cast<uint32_t>(it->second.size());
    v.houses.assign(houses.begin(), houses.end());
    v.gain = sum / v.decided;
    v.kept = v.gain >= options.min_gain;
    v.reason = std::string(v.kept ? "kept" : "dropped") + ": it decided " +
               std::to_string(v.decided) + " subtask(s) in " + Houses(v.houses) +
               ", held out of its training, gaining " + Fixed(100 * v.gain, 1) +
               " points on average (SPL; answer x SPL for a question; at least " +
               Fixed(100 * options.min_gain, 1) + " needed)";
  }
  return out;
}

}  // namespace himm::client
