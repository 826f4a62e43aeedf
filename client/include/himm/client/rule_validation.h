#pragma once

// Rules cross-validated across the houses they were learned in, leaving one house out at a
// time: a rule that says where a target is found (select_frontier: "prefer the frontier into
// the kitchen: the stove stood in one") is kept only when, learned from the other houses, it
// held in a house it was not learned from. A rule one house taught and no other confirmed
// names that house's layout, not what transfers to the next one. docs/semantic.md
// ("Cross-validation across houses").

#include <map>
#include <string>
#include <vector>

#include "himm/client/client.h"
#include "himm/common/service_types.h"

namespace himm::client {

struct RuleVerdict {
  Rule rule;
  // The environments (houses) its sources' episodes ran in, and those that looked for its
  // target: the houses any rule of the same key and situation ("looking for the stove, ...")
  // was learned in. Sorted.
  std::vector<std::string> houses, looked;
  // Of `looked`, the houses the rule is learned without (it has a source in another house),
  // and of those the ones it was learned in too: where what it says held.
  uint32_t tested = 0, confirmed = 0;
  bool validated = false;  // its key is one that is validated; the others are kept untested
  bool kept = true;
  std::string reason;  // for a person: what was tested and what held
};

struct RuleValidationOptions {
  // The keys whose rules say where things are, which are validated.
  std::vector<std::string> keys = {"select_frontier"};
  // Least share of the tested houses in which the rule held (and at least one).
  double min_precision = 0.5;
};

// The verdicts on `rules` (all rules of a training split: the houses that looked for a target
// come from them), given each source episode's environment. A source whose episode is not in
// `environment_of` (deleted since) counts for no house.
std::vector<RuleVerdict> CrossValidateRules(
    const std::vector<Rule>& rules, const std::map<std::string, std::string>& environment_of,
    const RuleValidationOptions& options = {});

// The same over the rules and episodes himmd stores: every rule (ListRules), and the
// environment of each source episode (GetEpisode; NOT_FOUND: deleted).
Result<std::vector<RuleVerdict>> CrossValidateStoredRules(Client& client,
                                                          const RuleValidationOptions& options = {},
                                                          CallOptions call = {});

// --- Trials in held-out houses ---------------------------------------------------------
// Whether a rule says something true of a house is not whether applying it pays: a frontier
// rule that holds may still send the robot the long way round, and a rule that has the
// target looked at from close costs steps on every question. So each training house's tasks
// are run again with the rules as they would be had that house not been trained on, each
// subtask paired with its run without rules, and a rule is judged by the gains of the
// subtasks it decided (docs/semantic.md, "Trials in held-out houses").

// The rules as a trial in `house` sees them: each rule with a source episode in `house`,
// with the number of its source episodes elsewhere (0: learned there only). Sources whose
// episode is not in `environment_of` count as elsewhere. Rules without a source there are
// left out: they are read as stored.
std::map<std::string, uint32_t> SupportWithout(
    const std::vector<Rule>& rules, const std::map<std::string, std::string>& environment_of,
    const std::string& house);

// One subtask of a trial: the house, the rules that decided something in it
// (agent::TaskResult::rules_decided), and its score with those rules less its score without
// any (SPL for a find task, answer × SPL for a question: success weighed by the path).
struct RuleTrial {
  std::string house;
  std::vector<std::string> rules_decided;
  double gain = 0;
};

struct TrialVerdict {
  Rule rule;
  uint32_t decided = 0;             // subtasks of held-out houses it decided something in
  std::vector<std::string> houses;  // ... their houses, sorted
  double gain = 0;                  // the mean gain of those subtasks
  // What it was judged on: its own subtasks, or, with fewer than min_decisions of them, the
  // subtasks any rule of its key decided; and their mean gain.
  bool pooled = false;
  uint32_t judged_on = 0;
  double judged_gain = 0;
  bool tried = false;  // its key is one that is tried
  bool kept = true;
  std::string reason;  // for a person: where it decided, what it gained
};

struct RuleTrialOptions {
  // The keys of the rules that change what the agent does, which are tried.
  std::vector<std::string> keys = {"select_frontier", "verify_target", "check_ready_to_answer"};
  // Least mean gain the subtasks a rule is judged on must show (SPL, 0..1).
  double min_gain = 0;
  // A rule is judged on its own decisions when it decided at least this many subtasks; with
  // fewer, one subtask's luck would decide, and it is judged with its kind instead.
  uint32_t min_decisions = 3;
};

// The verdicts on `rules` from the `trials`: a rule is kept when the subtasks it is judged
// on gained at least min_gain on average. A rule of a kind that decided nothing in any
// held-out house is kept untried: nothing says what it costs.
std::vector<TrialVerdict> JudgeRuleTrials(const std::vector<Rule>& rules,
                                          const std::vector<RuleTrial>& trials,
                                          const RuleTrialOptions& options = {});

}  // namespace himm::client
