// The codec of every action (himm/wire/actions.h) and the names of its ROS 2 parts.

#include <cstdio>
#include <utility>

#include "himm/wire/actions.h"
#include "himm/wire/convert.h"

namespace himm::wire {

std::string_view ToString(GoalState s) {
  switch (s) {
    case GoalState::kAccepted:
      return "accepted";
    case GoalState::kExecuting:
      return "executing";
    case GoalState::kCanceling:
      return "canceling";
    case GoalState::kSucceeded:
      return "succeeded";
    case GoalState::kCanceled:
      return "canceled";
    case GoalState::kAborted:
      return "aborted";
    case GoalState::kUnknown:
      break;
  }
  return "unknown";
}

std::string ToHex(const GoalId& id) {
  std::string hex(2 * id.size(), '0');
  for (size_t i = 0; i < id.size(); ++i) {
    std::snprintf(&hex[2 * i], 3, "%02x", id[i]);
  }
  return hex;
}

std::string ActionService(std::string_view action, std::string_view part) {
  return std::string(action) + "/_action/" + std::string(part);
}

std::string ActionTopic(std::string_view action, std::string_view part) {
  return "rt/himm/" + ActionService(action, part);
}

namespace {

void ExtractionToWire(const EpisodeExtraction& in, himm_msgs::msg::EpisodeExtraction* out) {
  out->episode_id(in.episode_id);
  wire::ToWire(in.status, &out->status());
  out->already_extracted(in.already_extracted);
  wire::ToWire(in.record, &out->record());
  out->added(in.added);
  out->merged(in.merged);
}

EpisodeExtraction ExtractionFromWire(const himm_msgs::msg::EpisodeExtraction& in) {
  return {.episode_id = in.episode_id(),
          .status = wire::FromWire(in.status()),
          .already_extracted = in.already_extracted(),
          .record = wire::FromWire(in.record()),
          .added = in.added(),
          .merged = in.merged()};
}

template <typename Wire>
void TallyToWire(const ExtractionTally& in, Wire* out) {
  out->extracted(in.extracted);
  out->skipped(in.skipped);
  out->failed(in.failed);
  out->added(in.added);
  out->merged(in.merged);
}

template <typename Wire>
ExtractionTally TallyFromWire(const Wire& in) {
  return {.extracted = in.extracted(),
          .skipped = in.skipped(),
          .failed = in.failed(),
          .added = in.added(),
          .merged = in.merged()};
}

}  // namespace

// --- DistillRules -----------------------------------------------------------------------

void DistillRulesAction::Encode(const Goal& in, WireGoal* out) {
  out->split(std::string(himm::ToString(in.split)));
  out->environment_id(in.environment_id);
  out->episode_ids(in.episode_ids);
}
Result<DistillGoal> DistillRulesAction::Decode(const WireGoal& in) {
  DistillGoal g;
  if (!in.split().empty()) {
    auto split = ParseSplit(in.split());
    if (!split.ok()) return split.status().WithContext("goal.split");
    g.split = *split;
  }
  g.environment_id = in.environment_id();
  g.episode_ids = in.episode_ids();
  return g;
}
void DistillRulesAction::Encode(const Progress& in, WireFeedback* out) {
  out->done(in.done);
  out->total(in.total);
  ExtractionToWire(in.last, &out->last());
  TallyToWire(in.tally, out);
}
Result<DistillProgress> DistillRulesAction::Decode(const WireFeedback& in) {
  return DistillProgress{.done = in.done(),
                         .total = in.total(),
                         .last = ExtractionFromWire(in.last()),
                         .tally = TallyFromWire(in)};
}
void DistillRulesAction::Encode(const Final& in, WireResult* out) {
  for (const EpisodeExtraction& e : in.episodes)
    ExtractionToWire(e, &out->episodes().emplace_back());
  TallyToWire(in.tally, out);
}
Result<DistillResult> DistillRulesAction::Decode(const WireResult& in) {
  DistillResult r;
  for (const auto& e : in.episodes()) r.episodes.push_back(ExtractionFromWire(e));
  r.tally = TallyFromWire(in);
  return r;
}

// --- ImportRuleSet ----------------------------------------------------------------------

void ImportRuleSetAction::Encode(const Goal& in, WireGoal* out) { ToWireAll(in, &out->rules()); }
Result<Rules> ImportRuleSetAction::Decode(const WireGoal& in) { return FromWireAll(in.rules()); }
void ImportRuleSetAction::Encode(const Progress& in, WireFeedback* out) {
  out->done(in.done);
  out->total(in.total);
  out->added(in.added);
  out->merged(in.merged);
}
Result<ImportProgress> ImportRuleSetAction::Decode(const WireFeedback& in) {
  return ImportProgress{
      .done = in.done(), .total = in.total(), .added = in.added(), .merged = in.merged()};
}
void ImportRuleSetAction::Encode(const Final& in, WireResult* out) {
  out->done(in.done);
  out->added(in.added);
  out->merged(in.merged);
}
Result<ImportProgress> ImportRuleSetAction::Decode(const WireResult& in) {
  return ImportProgress{.done = in.done(), .added = in.added(), .merged = in.merged()};
}

}  // namespace himm::wire
