#pragma once

// The rules of semantic memory as the agent applies them (private to himm_agent).

#include <string>
#include <vector>

#include "himm/common/service_types.h"

namespace himm::agent {

struct RulePolicy {
  bool verify_close = false;           // verify_target: look from close before deciding
  bool check_answer = false;           // check_ready_to_answer: several close views agree
  std::vector<std::string> landmarks;  // select_frontier suggestions naming the target
  std::vector<std::string> applied;    // the rules applied, as text
};

// The policy the rules at least `min_similarity` similar to the question ask for, for the
// task's `target`. Rules keyed to something this agent does not decide are not applied.
RulePolicy ReadRules(const RuleQueryResult& result, const std::string& target,
                     float min_similarity);

}  // namespace himm::agent
