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

}  // namespace himm::client
