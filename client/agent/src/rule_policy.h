#pragma once

// The rules of semantic memory as the agent applies them (private to himm_agent).

#include <map>
#include <string>
#include <vector>

#include "himm/common/service_types.h"

namespace himm::agent {

// A select_frontier suggestion naming the target ("into the kitchen") and its rule.
struct Landmark {
  std::string rule_id;
  std::string text;
};

struct RulePolicy {
  bool verify_close = false;         // verify_target: look from close before deciding
  bool check_answer = false;         // check_ready_to_answer: several close views agree
  std::vector<Landmark> landmarks;   // select_frontier suggestions naming the target
  std::vector<std::string> applied;  // the rules applied, as text
  // The ids of the verify_target rules applied (they change how every candidate of the task
  // is verified) and of the check_ready_to_answer ones (how a question is answered).
  std::vector<std::string> verify_rule_ids, answer_rule_ids;
};

// The policy the rules at least `min_similarity` similar to the question ask for, for the
// task's `target`. Rules keyed to something this agent does not decide are not applied. A
// rule named in `support` is read with that support instead of its own (0: not at all):
// the rules as a house held out of their training would have them (AgentOptions).
RulePolicy ReadRules(const RuleQueryResult& result, const std::string& target, float min_similarity,
                     const std::map<std::string, uint32_t>& support = {});

}  // namespace himm::agent
