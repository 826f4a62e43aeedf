// Semantic memory: rule extraction from training episodes and rule retrieval (HIMM,
// "Semantic Memory: Program-Style Enhanced Rule Extraction").

#include <algorithm>
#include <set>

#include "himm/common/digest.h"
#include "himm/common/text.h"
#include "himm/server/embedders.h"
#include "himm/server/semantic_memory.h"
#include "himm/server/semantic_service.h"

namespace himm::server {
namespace {

float CosineOf(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() ? Cosine(a, b) : 0.0f;
}

std::vector<float> RuleTextVector(const Rule& r) { return EmbedText(r.when + " " + r.then).values; }

// The extractor's drafts as rules of `episode`: the same rule drawn from several deviations
// is one rule explaining all their steps. The ids of templated drafts go to `templated`.
std::vector<Rule> RulesOfDrafts(std::vector<RuleDraft> drafts, const Episode& episode,
                                std::set<std::string>* templated) {
  std::vector<Rule> rules;
  for (RuleDraft& d : drafts) {
    const std::string id = RuleId(d.key, d.form, d.when, d.then);
    if (d.templated) templated->insert(id);
    auto same =
        std::find_if(rules.begin(), rules.end(), [&](const Rule& r) { return r.rule_id == id; });
    if (same != rules.end()) {
      auto& steps = same->sources[0].steps;
      steps.insert(steps.end(), d.steps.begin(), d.steps.end());
      continue;
    }
    Rule r;
    r.rule_id = id;
    r.key = std::move(d.key);
    r.form = d.form;
    r.when = std::move(d.when);
    r.then = std::move(d.then);
    r.category = episode.category;
    r.question = episode.instruction;
    r.sources = {{episode.episode_id, d.steps}};
    rules.push_back(std::move(r));
  }
  return rules;
}

}  // namespace

SemanticMemory::SemanticMemory(RuleStore& rules, const EpisodeStore& episodes, Reasoner* reasoner,
                               const SpaceEmbedders* embedders, const ValidationLimits& limits,
                               const SemanticOptions& options)
    : rules_(rules),
      episodes_(episodes),
      reasoner_(reasoner),
      embedders_(embedders),
      limits_(limits),
      options_(options) {}

namespace {

Status CheckRule(const Rule& r, const ValidationLimits& limits) {
  if (!IsSymbolName(r.key)) {
    return Status::InvalidArgument("rule key " + Printable(r.key) +
                                   " is not the name of a variable or function of P");
  }
  if (r.when.empty() || r.then.empty()) {
    return Status::InvalidArgument("a rule needs both its condition and its consequence");
  }
  for (const auto& [text, field] : {std::pair{&r.when, "when"},
                                    {&r.then, "then"},
                                    {&r.question, "question"},
                                    {&r.category, "category"}}) {
    HIMM_RETURN_IF_ERROR(ValidateText(*text, field, limits));
  }
  return Status::Ok();
}

}  // namespace

Status SemanticMemory::CheckRules(const std::vector<Rule>& rules, const ValidationLimits& limits) {
  for (size_t i = 0; i < rules.size(); ++i) {
    HIMM_RETURN_IF_ERROR(
        CheckRule(rules[i], limits).WithContext("rules[" + std::to_string(i) + "]"));
  }
  return Status::Ok();
}

Result<std::vector<RuleWrite>> SemanticMemory::RuleWrites(std::vector<Rule> rules, uint32_t* added,
                                                          uint32_t* merged,
                                                          const std::set<std::string>& templated) {
  std::vector<RuleWrite> writes;
  std::vector<Rule> known;  // stored rules and those of this batch
  HIMM_ASSIGN_OR_RETURN(known, rules_.ListRules("", ""));
  std::vector<std::vector<float>> known_text;  // RuleTextVector of each, computed once
  for (const Rule& k : known) known_text.push_back(RuleTextVector(k));
  for (Rule& r : rules) {
    HIMM_RETURN_IF_ERROR(CheckRule(r, limits_));
    r.rule_id = RuleId(r.key, r.form, r.when, r.then);
    if (r.question_embedding.empty()) {
      HIMM_ASSIGN_OR_RETURN(auto v, embedders_->EmbedTexts(options_.rule_space, {r.question}));
      r.question_embedding = {options_.rule_space, std::move(v[0])};
    }
    // Near-duplicates (same key and form, nearly the same text) merge instead of piling up.
    const auto text = RuleTextVector(r);
    const bool exact = templated.contains(r.rule_id);
    const Rule* twin = nullptr;
    for (size_t i = 0; i < known.size() && twin == nullptr; ++i) {
      const Rule& k = known[i];
      if (k.rule_id == r.rule_id ||
          (!exact && k.key == r.key && k.form == r.form &&
           CosineOf(known_text[i], text) >= options_.rule_merge_similarity)) {
        twin = &k;
      }
    }
    if (twin != nullptr) {
      RuleWrite w;
      w.merge = true;
      w.rule.rule_id = twin->rule_id;
      w.rule.sources = r.sources;
      writes.push_back(std::move(w));
      ++*merged;
    } else {
      writes.push_back({r, false});
      known.push_back(std::move(r));
      known_text.push_back(text);
      ++*added;
    }
  }
  return writes;
}

// What the extractor reads of an episode: its decomposition, every step in order (images
// only of the deviation steps, and only for a model that looks), the deviations, and P.
Result<ExtractionInput> SemanticMemory::ExtractionInputOf(const Episode& episode) const {
  const std::string& episode_id = episode.episode_id;
  ExtractionInput in;
  in.episode = episode;
  if (!episode.instruction.empty()) {
    HIMM_ASSIGN_OR_RETURN(in.decomposition, DecomposeWith(reasoner_, episode.instruction, limits_));
  }
  uint32_t next = 0;
  while (true) {
    auto s = episodes_.GetObservation(episode_id, next, false, true);
    if (!s.ok()) {
      if (s.status().code() == Code::kNotFound) break;
      return s.status();
    }
    next = s->observation.step + 1;
    in.steps.push_back(std::move(s).value());
  }
  std::vector<Eigen::Vector3d> positions;
  for (const auto& s : in.steps) positions.push_back(s.observation.pose.position);
  if (!episode.ground_truth_trajectory.empty()) {
    in.h = DeviationDistances(positions, episode.ground_truth_trajectory);
    in.deviations = ChooseThreshold(in.h, Fnv1a64(episode_id.data(), episode_id.size()));
  }
  if (reasoner_->SeesImages("extract_rules")) {
    std::vector<int64_t> ids;
    for (uint32_t t : in.deviations.deviations) ids.push_back(in.steps[t].observation_id);
    HIMM_ASSIGN_OR_RETURN(auto with_images, episodes_.GetObservations(ids, true));
    for (size_t i = 0; i < with_images.size(); ++i) {
      in.steps[in.deviations.deviations[i]].observation.rgb = with_images[i].observation.rgb;
    }
  }
  HIMM_ASSIGN_OR_RETURN(in.workflow, reasoner_->WritePseudocode(in));
  return in;
}

Result<ExtractionResult> SemanticMemory::ExtractRules(const std::string& episode_id) {
  if (reasoner_ == nullptr || embedders_ == nullptr) {
    return Status(Code::kUnimplemented, "this server has no semantic memory");
  }
  HIMM_RETURN_IF_ERROR(ValidateId(episode_id, "episode_id", limits_));
  std::lock_guard lock(write_mu_);
  ExtractionResult out;
  HIMM_ASSIGN_OR_RETURN(auto done, rules_.GetExtraction(episode_id));
  HIMM_ASSIGN_OR_RETURN(Episode episode, episodes_.GetEpisode(episode_id));
  if (done) {
    out.record = *done;
    out.already_extracted = true;
    return out;
  }
  if (!episode.ended()) {
    return Status::FailedPrecondition("episode '" + episode_id +
                                      "' is still open; rules come from ended episodes");
  }
  if (episode.ground_truth_trajectory.empty() && episode.ground_truth_answer.empty()) {
    return Status::FailedPrecondition("episode '" + episode_id +
                                      "' has no ground truth (trajectory or answer) to learn from");
  }

  HIMM_ASSIGN_OR_RETURN(ExtractionInput in, ExtractionInputOf(episode));
  HIMM_ASSIGN_OR_RETURN(auto drafts, reasoner_->ExtractRules(in));
  for (const RuleDraft& d : drafts) {
    if (!in.workflow.Has(d.key)) {
      return Status::Internal("the extractor keyed a rule to '" + d.key + "', which P lacks");
    }
  }

  std::set<std::string> templated;
  const std::vector<Rule> rules = RulesOfDrafts(std::move(drafts), episode, &templated);
  ExtractionRecord& rec = out.record;
  rec.episode_id = episode_id;
  rec.extractor = reasoner_->name() == "router" ? "reasoner" : std::string(reasoner_->name());
  rec.threshold = in.deviations.threshold;
  rec.outcome = std::string(ToString(in.deviations.outcome));
  rec.pseudocode = in.workflow.pseudocode;
  for (uint32_t t : in.deviations.deviations)
    rec.deviations.push_back(in.steps[t].observation.step);
  HIMM_ASSIGN_OR_RETURN(auto writes,
                        RuleWrites(rules, &rec.rules_added, &rec.rules_merged, templated));
  HIMM_RETURN_IF_ERROR(rules_.ApplyRules(writes, rec));
  for (const RuleWrite& w : writes) {
    HIMM_ASSIGN_OR_RETURN(Rule stored, rules_.GetRule(w.rule.rule_id));
    (w.merge ? out.merged : out.added).push_back(std::move(stored));
  }
  return out;
}

Result<RuleQueryResult> SemanticMemory::QueryRules(const RuleQuery& q) {
  if (embedders_ == nullptr) return Status(Code::kUnimplemented, "this server has no embedders");
  if (q.k == 0 || q.k > 100) return Status::InvalidArgument("k must be within 1..100");
  std::vector<float> query;
  if (!q.question_embedding.empty()) {
    if (q.question_embedding.space != options_.rule_space) {
      return Status::InvalidArgument("the question embedding is in '" + q.question_embedding.space +
                                     "'; rules are searched in '" + options_.rule_space + "'");
    }
    query = q.question_embedding.values;
  } else {
    HIMM_RETURN_IF_ERROR(ValidateQueryText(q.question, limits_));
    HIMM_ASSIGN_OR_RETURN(auto v, embedders_->EmbedTexts(options_.rule_space, {q.question}));
    query = std::move(v[0]);
  }
  HIMM_ASSIGN_OR_RETURN(auto rules, rules_.ListRules(q.category, ""));
  RuleQueryResult out;
  for (Rule& r : rules) {
    if (r.question_embedding.space != options_.rule_space) continue;
    const float s = CosineOf(query, r.question_embedding.values);
    out.rules.push_back({std::move(r), s});
  }
  std::stable_sort(out.rules.begin(), out.rules.end(),
                   [](const ScoredRule& a, const ScoredRule& b) {
                     if (a.similarity != b.similarity) return a.similarity > b.similarity;
                     return a.rule.support > b.rule.support;
                   });
  if (out.rules.size() > q.k) out.rules.resize(q.k);
  std::vector<std::string> ids;
  std::vector<Rule> chosen;
  for (auto& s : out.rules) {
    ids.push_back(s.rule.rule_id);
    if (!q.inspect_only) ++s.rule.retrieved;
    chosen.push_back(s.rule);
  }
  if (!q.inspect_only) HIMM_RETURN_IF_ERROR(rules_.CountRetrievals(ids));
  out.prompt = RulesPromptBlock(chosen);
  return out;
}

Result<std::vector<Rule>> SemanticMemory::ListRules(const std::string& category,
                                                    const std::string& key) const {
  return rules_.ListRules(category, key);
}

Result<Rule> SemanticMemory::GetRule(const std::string& rule_id) const {
  HIMM_RETURN_IF_ERROR(ValidateId(rule_id, "rule_id", limits_));
  return rules_.GetRule(rule_id);
}

Result<bool> SemanticMemory::DeleteRule(const std::string& rule_id) {
  HIMM_RETURN_IF_ERROR(ValidateId(rule_id, "rule_id", limits_));
  return rules_.DeleteRule(rule_id);
}

Result<uint32_t> SemanticMemory::ImportRules(const std::vector<Rule>& rules) {
  if (embedders_ == nullptr) return Status(Code::kUnimplemented, "this server has no embedders");
  std::lock_guard lock(write_mu_);
  uint32_t added = 0, merged = 0;
  std::vector<Rule> fresh = rules;
  for (Rule& r : fresh) {
    // Embeddings from another server's space are recomputed in this one's.
    if (r.question_embedding.space != options_.rule_space) r.question_embedding = {};
  }
  HIMM_ASSIGN_OR_RETURN(auto writes, RuleWrites(std::move(fresh), &added, &merged));
  HIMM_RETURN_IF_ERROR(rules_.ApplyRules(writes, std::nullopt));
  return added;
}

}  // namespace himm::server
