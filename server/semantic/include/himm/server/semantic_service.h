#pragma once

// Semantic memory as a service (HIMM, "Semantic Memory: Program-Style Enhanced Rule
// Extraction"): rules extracted once from each ended training episode, merged with their
// near-duplicates, retrieved for similar questions, listed, deleted and imported.
// semantic_memory.h holds P and the built-in extractor it drives through the reasoner.

#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/validation.h"
#include "himm/server/reasoner.h"
#include "himm/server/semantic_memory.h"
#include "himm/server/semantic_options.h"
#include "himm/server/space_embedders.h"
#include "himm/server/store.h"

namespace himm::server {

// Thread-safe: every operation may run on any worker thread; extractions and imports run one
// at a time (merging reads, then writes).
class SemanticMemory {
 public:
  // `reasoner` and `embedders` may be null; the calls that need them then fail with
  // UNIMPLEMENTED.
  SemanticMemory(RuleStore& rules, const EpisodeStore& episodes, Reasoner* reasoner,
                 const SpaceEmbedders* embedders, const ValidationLimits& limits,
                 const SemanticOptions& options);

  // Extracts the rules of one ended episode with ground truth, once: a second call returns
  // the first extraction's record and changes nothing.
  Result<ExtractionResult> ExtractRules(const std::string& episode_id);
  // The top-k rules for a question (cosine of question embeddings), counted as retrieved
  // unless the query only inspects.
  Result<RuleQueryResult> QueryRules(const RuleQuery& query);
  Result<std::vector<Rule>> ListRules(const std::string& category, const std::string& key) const;
  Result<Rule> GetRule(const std::string& rule_id) const;
  Result<bool> DeleteRule(const std::string& rule_id);
  // Stores rules from elsewhere (an export); near-duplicates merge as in extraction. Returns
  // how many were added (the rest merged).
  Result<uint32_t> ImportRules(const std::vector<Rule>& rules);
  // What ImportRules refuses in a rule's own fields (a key that names nothing of P, an empty
  // condition or consequence, text over limits.max_text_bytes or not UTF-8), checked for all
  // of them before any is stored; the first error names the rule's index.
  static Status CheckRules(const std::vector<Rule>& rules, const ValidationLimits& limits);

 private:
  Result<ExtractionInput> ExtractionInputOf(const Episode& episode) const;
  // The writes storing `rules` (new rules, or sources merged into near-duplicates). Rules
  // whose ids are in `templated` merge only into the same text: a template's texts differ in
  // the few words that make them other rules ("toward the sink", "toward the refrigerator").
  Result<std::vector<RuleWrite>> RuleWrites(std::vector<Rule> rules, uint32_t* added,
                                            uint32_t* merged,
                                            const std::set<std::string>& templated = {});

  RuleStore& rules_;
  const EpisodeStore& episodes_;
  Reasoner* const reasoner_;
  const SpaceEmbedders* const embedders_;
  const ValidationLimits limits_;
  const SemanticOptions options_;
  std::mutex write_mu_;  // one extraction or import at a time
};

}  // namespace himm::server
