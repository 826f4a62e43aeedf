#pragma once

// Semantic memory (HIMM, "Semantic Memory: Program-Style Enhanced Rule Extraction"): rules
// distilled from training episodes, each keyed to a variable or function of P, the
// pseudocode of the agent's decision workflow, and retrieved for similar questions.
//
// P here is the agent library's decision loop over HIMM's cognitive states (exploration,
// target verification, target approaching, check ready to answer). Its variables and
// functions are the keys a rule may name; AgentWorkflowPseudocode() renders it for an LLM.

#include <string>
#include <vector>

#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/server/deviation.h"

namespace himm::server {

struct WorkflowSymbol {
  std::string name;
  bool function = false;
  std::string description;
};

// The variables and functions of P.
const std::vector<WorkflowSymbol>& AgentWorkflowSymbols();
// P as pseudocode text.
const std::string& AgentWorkflowPseudocode();

// P as written for one episode: the pseudocode and the names rules may be keyed to.
struct Workflow {
  std::string pseudocode;
  std::vector<std::string> variables;
  std::vector<std::string> functions;
  bool Has(const std::string& name) const;
};
// The agent library's own P (the built-in backend's).
Workflow AgentWorkflow();
// A name a rule may be keyed to: letters, digits and underscores, starting with a letter.
bool IsSymbolName(const std::string& name);

// What an extractor gets for one training episode.
struct ExtractionInput {
  Episode episode;                       // with ground truth and outcome
  Decomposition decomposition;           // of its instruction
  std::vector<StoredObservation> steps;  // in step order (images included)
  std::vector<double> h;                 // distance to the ground truth per step
  ThresholdChoice deviations;            // indices into `steps`
  Workflow workflow;                     // P: filled in by WritePseudocode
};

// A rule as an extractor proposes it.
struct RuleDraft {
  std::string key;  // a variable or function of P
  RuleForm form = RuleForm::kIfThen;
  std::string when, then;
  std::vector<uint32_t> steps;  // the episode steps it explains
  // From a template (the built-in extractor): only the same text is the same rule, however
  // near another text of the template is.
  bool templated = false;
};

// The built-in extractor's rules, from the deviations and the ground truth. Frontier rules
// name what another house shares, kinds of room and the company a target keeps, not one
// house's furniture along one path; their `when` names only the target's category, so
// episodes of other houses (and other colours) that agree merge into one rule:
//  1. Each deviation step t whose ground truth went on into a place the views near it
//     classified (an area label, "kitchen"): situation-suggestion on select_frontier —
//     looking for the target, prefer the frontier into that kind of room.
//  2. A wrong answer given without any target-verification step: problem-solution on
//     verify_target — verify the target from close before answering.
//  3. A wrong answer given after verifying: situation-suggestion on check_ready_to_answer —
//     check the answer against what the question asks.
//  4. The target seen within 2 m of where the ground truth ended: select_frontier rules to
//     prefer the frontier into the room type the views near it said, and toward each object
//     (at most three, each seen in two views or more) whose box stood within 2 m of it.
std::vector<RuleDraft> BuiltinExtractRules(const ExtractionInput& in);

// The rule id for a rule's content: "rule-" and 16 hex digits.
std::string RuleId(const std::string& key, RuleForm form, const std::string& when,
                   const std::string& then);
// The rules as a system-prompt block ready for an agent.
std::string RulesPromptBlock(const std::vector<Rule>& rules);

}  // namespace himm::server
