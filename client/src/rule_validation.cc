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

Result<std::vector<RuleVerdict>> CrossValidateStoredRules(Client& client,
                                                          const RuleValidationOptions& options,
                                                          CallOptions call) {
  HIMM_ASSIGN_OR_RETURN(std::vector<Rule> rules, client.ListRules("", "", call));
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
    if (there > 0) out[r.rule_id] = static_cast<uint32_t>(r.sources.size()) - there;
  }
  return out;
}

namespace {

struct Gains {
  uint32_t n = 0;
  double sum = 0;
  std::set<std::string> houses;
  void Add(const RuleTrial& t) {
    ++n;
    sum += t.gain;
    houses.insert(t.house);
  }
  double Mean() const { return n == 0 ? 0 : sum / n; }
};

std::string Points(double gain) { return (gain >= 0 ? "+" : "") + Fixed(100 * gain, 1); }

}  // namespace

std::vector<TrialVerdict> JudgeRuleTrials(const std::vector<Rule>& rules,
                                          const std::vector<RuleTrial>& trials,
                                          const RuleTrialOptions& options) {
  std::map<std::string, std::string> key_of;
  for (const Rule& r : rules) key_of[r.rule_id] = r.key;
  // Each subtask counts once for every rule and once for every key that decided in it.
  std::map<std::string, Gains> by_rule, by_key;
  for (const RuleTrial& t : trials) {
    std::set<std::string> keys;
    for (const std::string& id : t.rules_decided) {
      by_rule[id].Add(t);
      if (const auto k = key_of.find(id); k != key_of.end()) keys.insert(k->second);
    }
    for (const std::string& k : keys) by_key[k].Add(t);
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
    const Gains own = by_rule[r.rule_id];
    const Gains kind = by_key[r.key];
    v.decided = own.n;
    v.houses.assign(own.houses.begin(), own.houses.end());
    v.gain = own.Mean();
    v.pooled = own.n < options.min_decisions;
    const Gains& judged = v.pooled ? kind : own;
    v.judged_on = judged.n;
    v.judged_gain = judged.Mean();
    const std::string where = own.n == 0
                                  ? "it decided nothing in a house held out of its training"
                                  : "it decided " + std::to_string(own.n) + " subtask(s) in " +
                                        Houses(v.houses) + ", held out of its training";
    if (judged.n == 0) {
      v.reason = "kept untried: " + where + ", and no " + r.key + " rule decided any";
      continue;
    }
    v.kept = v.judged_gain >= options.min_gain;
    v.reason = std::string(v.kept ? "kept" : "dropped") + ": " + where +
               (own.n > 0 ? " (" + Points(v.gain) + " points on average)" : "") +
               (v.pooled ? "; judged with the " + std::to_string(kind.n) + " subtasks " + r.key +
                               " rules decided, fewer than " +
                               std::to_string(options.min_decisions) + " of its own"
                         : "; judged on its own") +
               ": " + Points(v.judged_gain) +
               " points on average (SPL; answer x SPL for a question; at least " +
               Points(options.min_gain) + " needed)";
  }
  return out;
}

}  // namespace himm::client
