#include "rule_policy.h"

#include "text.h"

namespace himm::agent {

RulePolicy ReadRules(const RuleQueryResult& result, const std::string& target, float min_similarity,
                     const std::map<std::string, uint32_t>& support) {
  RulePolicy p;
  for (const ScoredRule& s : result.rules) {
    if (s.similarity < min_similarity) continue;
    const Rule& r = s.rule;
    const auto seen = support.find(r.rule_id);
    const uint32_t episodes = seen == support.end() ? r.support : seen->second;
    if (episodes == 0) continue;
    const std::string text = "[" + r.key + "] " + RuleText(r);
    if (r.key == "verify_target") {
      p.verify_close = true;
      p.verify_rule_ids.push_back(r.rule_id);
    } else if (r.key == "check_ready_to_answer") {
      p.check_answer = true;
      p.answer_rule_ids.push_back(r.rule_id);
    } else if (r.key == "select_frontier" && Mentions(r.when, target) && episodes >= 2) {
      // Landmarks one episode saw are often that house's furniture; those seen on the way
      // to this kind of target in several episodes are what generalises.
      p.landmarks.push_back({r.rule_id, r.then});
    } else {
      continue;
    }
    p.applied.push_back(text);
  }
  return p;
}

}  // namespace himm::agent
