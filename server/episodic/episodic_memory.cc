// Episodic memory: recall verified by the reasoner, and frontier pruning against it (HIMM,
// "Episodic Memory: Visual Reasoning for Episodic Recall"). docs/episodic.md walks through
// the steps.

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "himm/common/image_codec.h"
#include "himm/common/text.h"
#include "himm/common/validation.h"
#include "himm/server/episodic_memory.h"
#include "himm/server/object_tracker.h"

namespace himm::server {
namespace {

// How many evidence views the explore decision is shown.
constexpr size_t kExploreImages = 3;

bool Finite(const Pose& p) { return p.position.allFinite() && p.orientation.coeffs().allFinite(); }

// Target evidence this close together (horizontally, metres) is taken as one object.
constexpr double kSameObject = 1.0;

// Where the recalled episode saw the target: among the target evidence with 3D boxes, the
// one with the most support — the similarity times detection confidence of all evidence
// within kSameObject of it — so that a single false or mislabelled detection does not send a
// robot across the building when other views agree elsewhere.
std::optional<Eigen::Vector3d> ConsensusTarget(const std::vector<Evidence>& evidence) {
  std::optional<Eigen::Vector3d> best;
  double best_support = -1;
  for (const Evidence& e : evidence) {
    if (e.tier != EvidenceTier::kTarget || !e.region.box_3d) continue;
    const Eigen::Vector3d c = e.region.box_3d->centre();
    double support = 0;
    for (const Evidence& o : evidence) {
      if (o.tier != EvidenceTier::kTarget || !o.region.box_3d) continue;
      if ((o.region.box_3d->centre() - c).head<2>().norm() <= kSameObject) {
        support += o.similarity * std::max(0.05f, o.region.score);
      }
    }
    if (support > best_support) {
      best_support = support;
      best = c;
    }
  }
  return best;
}

// Why memory no longer trusts `e` (its object already assessed), or empty: its instance was
// seen absent since it was last seen, or missed more often since than it was ever seen; or,
// for the target, it is another instance than the one asked for (`asked`: the attributes the
// instruction gives the target).
std::string StaleReason(const Evidence& e, const std::vector<std::string>& asked) {
  if (e.object && e.object->state == ObjectState::kAbsent) {
    const ObjectInstance& o = e.object->instance;
    return "object " + std::to_string(o.id) + " (" + o.label + ") was seen absent " +
           std::to_string(o.absences) + (o.absences == 1 ? " time" : " times") +
           " since it was last seen at " + FormatUtc(o.last_seen_ns) + ", last at " +
           FormatUtc(o.last_absent_ns) + " (confidence " + Fixed(e.object->confidence) + ")";
  }
  if (e.object && MissedMoreThanSeen(e.object->instance)) {
    const ObjectInstance& o = e.object->instance;
    return "object " + std::to_string(o.id) + " (" + o.label + "), seen in " +
           std::to_string(o.sightings) + (o.sightings == 1 ? " view" : " views") +
           ", was not detected in " + std::to_string(o.misses) +
           " views of its place since it was last seen at " + FormatUtc(o.last_seen_ns) +
           ", the last at " + FormatUtc(o.last_missed_ns) +
           ": a false detection, or gone (confidence " + Fixed(e.object->confidence) + ")";
  }
  if (e.tier != EvidenceTier::kTarget || asked.empty()) return {};
  auto [category, attributes] = SplitLabel(e.region.label);
  if (e.object && !e.object->instance.attributes.empty())
    attributes = e.object->instance.attributes;
  if (AttributesAgree(attributes, asked)) return {};
  return "a " + JoinWords(attributes) + " " + category + ", not the " + JoinWords(asked) +
         " one asked for";
}

}  // namespace

EpisodicMemory::EpisodicMemory(const EpisodeStore& episodes, const VectorStore& vectors,
                               EpisodicParts parts, const ValidationLimits& limits,
                               const SemanticOptions& options)
    : episodes_(episodes),
      vectors_(vectors),
      mapper_(parts.mapper),
      index_(parts.index),
      reasoner_(parts.reasoner),
      embedders_(parts.embedders),
      maps_(parts.maps),
      clock_(parts.clock),
      render_(parts.render),
      limits_(limits),
      options_(options) {}

const ObjectOptions* EpisodicMemory::object_options() const {
  if (mapper_ == nullptr || maps_ == nullptr || clock_ == nullptr) return nullptr;
  return mapper_->options().track_objects ? &mapper_->options().objects : nullptr;
}

Result<Decomposition> EpisodicMemory::Decompose(const std::string& text) const {
  return DecomposeWith(reasoner_, text, limits_);
}

Result<RecallResult> EpisodicMemory::Recall(const RecallQuery& in) const {
  if (index_ == nullptr || embedders_ == nullptr || reasoner_ == nullptr) {
    return Status(Code::kUnimplemented, "this server has no episodic memory");
  }
  Seen seen;
  HIMM_ASSIGN_OR_RETURN(RecallQuery q, ResolveRecall(in, &seen));
  RecallResult out;
  if (q.decomposition) {
    out.decomposition = *q.decomposition;
  } else {
    HIMM_ASSIGN_OR_RETURN(out.decomposition, Decompose(q.instruction));
  }
  if (out.decomposition.target_object.empty()) {
    return Status::InvalidArgument("found no target object in '" + q.instruction +
                                   "'; name one, or send a decomposition");
  }
  HIMM_ASSIGN_OR_RETURN(auto verified_per_episode, RecallCandidates(q, seen, out));
  if (!verified_per_episode.empty()) {
    HIMM_RETURN_IF_ERROR(SelectRecalledEpisode(q, verified_per_episode, seen, out));
  }
  HIMM_RETURN_IF_ERROR(DecideExplore(q, out));
  if (q.render_map && !out.selected_episode_id.empty() && mapper_ != nullptr) {
    HIMM_ASSIGN_OR_RETURN(MapSnapshot snap, MapSeen(out.selected_episode_id, seen));
    RenderOptions ro;
    for (const Evidence& e : out.evidence) ro.highlighted.push_back(e.region.pose);
    if (out.target) ro.marks.push_back({*out.target, "target: " + out.decomposition.target_object});
    HIMM_ASSIGN_OR_RETURN(out.map_png, Png(snap.map, ro));
  }
  return out;
}

Result<std::vector<uint8_t>> EpisodicMemory::Png(const OccupancyMap& map,
                                                 const RenderOptions& options) const {
  if (render_ == nullptr) return map.RenderPng(options);
  HIMM_ASSIGN_OR_RETURN(RenderedPng rendered, render_->Render(map, options));
  return std::move(rendered.png);
}

Result<EpisodicMemory::Seen> EpisodicMemory::ReplaySeen(const std::string& episode_id,
                                                        std::optional<uint32_t> step,
                                                        bool sees_later) const {
  Seen seen;
  if (!step) return seen;
  seen.current_step = *step;
  if (sees_later) return seen;
  HIMM_ASSIGN_OR_RETURN(StoredObservation stored,
                        episodes_.GetObservation(episode_id, *step, false, false));
  // 0 would mean "everything": a step stamped at the epoch sees nothing before it.
  seen.before_ns = std::max<int64_t>(stored.observation.stamp_ns, 1);
  return seen;
}

int64_t EpisodicMemory::AssessedAt(const Seen& seen) const {
  return seen.before_ns != 0 ? seen.before_ns : clock_->NowNs();
}

Result<MapSnapshot> EpisodicMemory::MapSeen(const std::string& episode_id, const Seen& seen) const {
  if (seen.before_ns == 0) return mapper_->Get(episode_id);
  return mapper_->GetAt(episode_id, std::nullopt, seen.before_ns);
}

Result<RecallQuery> EpisodicMemory::ResolveRecall(const RecallQuery& in, Seen* seen) const {
  if (in.k == 0 || in.k > 100) return Status::InvalidArgument("k must be within 1..100");
  if (in.evidence_k == 0 || in.evidence_k > 100) {
    return Status::InvalidArgument("evidence_k must be within 1..100");
  }
  RecallQuery q = in;
  if (q.replay_step) {
    // Replay recall for a stored step: its view, pose and episode.
    HIMM_RETURN_IF_ERROR(ValidateId(q.episode_id, "episode_id", limits_));
    HIMM_ASSIGN_OR_RETURN(Episode episode, episodes_.GetEpisode(q.episode_id));
    HIMM_ASSIGN_OR_RETURN(StoredObservation stored,
                          episodes_.GetObservation(q.episode_id, *q.replay_step, true, false));
    q.environment_id = episode.environment_id;
    if (q.instruction.empty()) q.instruction = episode.instruction;
    q.rgb = stored.observation.rgb;
    q.global_embedding = stored.observation.global_embedding;
    q.pose = stored.observation.pose;
    HIMM_ASSIGN_OR_RETURN(*seen, ReplaySeen(q.episode_id, q.replay_step, q.replay_sees_later));
  }
  HIMM_RETURN_IF_ERROR(ValidateId(q.environment_id, "environment_id", limits_));
  if (!q.episode_id.empty()) HIMM_RETURN_IF_ERROR(ValidateId(q.episode_id, "episode_id", limits_));
  if (q.pose && !Finite(*q.pose)) return Status::InvalidArgument("pose has a NaN or infinity");
  return q;
}

// (a) The top-K past views most similar to the current one, from other episodes; (b) each
// verified: taken near the current view? Returns the verified views per episode.
Result<std::map<std::string, int>> EpisodicMemory::RecallCandidates(const RecallQuery& q,
                                                                    const Seen& seen,
                                                                    RecallResult& out) const {
  const std::string& space = options_.image_space;
  std::vector<float> query;
  if (!q.global_embedding.empty() && q.global_embedding.space == space) {
    query = q.global_embedding.values;
  } else if (!q.rgb.empty()) {
    HIMM_ASSIGN_OR_RETURN(cv::Mat bgr,
                          DecodeRgbAtLeast(q.rgb, embedders_->DecodedImageSize(space)));
    HIMM_ASSIGN_OR_RETURN(query, embedders_->EmbedImage(space, q.rgb, bgr));
  } else {
    return Status::InvalidArgument("send the current view (rgb) or its global embedding in '" +
                                   space + "'");
  }
  SearchFilter filter;
  filter.environment_id = q.environment_id;
  if (!q.episode_id.empty()) filter.excluded_episode_id = q.episode_id;
  if (seen.before_ns != 0) filter.to_ns = seen.before_ns - 1;
  HIMM_ASSIGN_OR_RETURN(auto hits, index_->Search(VectorKind::kGlobal, space, query, q.k, filter));
  std::vector<int64_t> ids;
  for (const SearchHit& h : hits) ids.push_back(h.id);
  HIMM_ASSIGN_OR_RETURN(auto recalled,
                        episodes_.GetObservations(ids, reasoner_->SeesImages("verify_place")));

  View current;
  current.rgb = q.rgb;
  current.pose_known = q.pose.has_value();
  if (q.pose) current.pose = *q.pose;
  current.episode_id = q.episode_id;
  current.step = seen.current_step;
  std::map<std::string, int> verified_per_episode;
  for (const StoredObservation& o : recalled) {
    const auto hit = std::find_if(hits.begin(), hits.end(),
                                  [&](const SearchHit& h) { return h.id == o.observation_id; });
    RecallCandidate c;
    c.observation_id = o.observation_id;
    c.episode_id = o.observation.episode_id;
    c.step = o.observation.step;
    c.pose = o.observation.pose;
    c.similarity = hit->score;
    View view{o.observation.rgb, o.observation.pose, true, c.episode_id, c.step};
    HIMM_ASSIGN_OR_RETURN(PlaceVerdict verdict,
                          reasoner_->VerifyPlace(current, view, c.similarity));
    c.verified = verdict.same_place;
    c.reason = std::move(verdict.reason);
    if (c.verified) ++verified_per_episode[c.episode_id];
    out.candidates.push_back(std::move(c));
  }
  return verified_per_episode;
}

// (c) The target queried within the verified episodes; (d) the episode with the most top-K
// target matches is the prior experience (ties: more verified views, then the best match).
Status EpisodicMemory::SelectRecalledEpisode(const RecallQuery& q,
                                             const std::map<std::string, int>& verified,
                                             const Seen& seen, RecallResult& out) const {
  GoalQuery goal;
  goal.decomposition = out.decomposition;
  goal.environment_id = q.environment_id;
  for (const auto& [episode, n] : verified) goal.episode_ids.push_back(episode);
  goal.k = q.evidence_k;
  HIMM_ASSIGN_OR_RETURN(GoalQueryResult found, JudgedRegions(goal, seen));
  struct Tally {
    int target = 0;
    int verified = 0;
    float best = 0;
  };
  std::map<std::string, Tally> tally;
  for (const Evidence& e : found.evidence) {
    if (e.tier != EvidenceTier::kTarget) continue;
    Tally& t = tally[e.region.episode_id];
    ++t.target;
    t.best = std::max(t.best, e.similarity);
  }
  for (auto& [episode, t] : tally) t.verified = verified.at(episode);
  auto better = [](const Tally& a, const Tally& b) {
    if (a.target != b.target) return a.target > b.target;
    if (a.verified != b.verified) return a.verified > b.verified;
    return a.best > b.best;
  };
  const Tally* chosen = nullptr;
  for (const auto& [episode, t] : tally) {
    if (chosen == nullptr || better(t, *chosen)) {
      chosen = &t;
      out.selected_episode_id = episode;
    }
  }
  for (const Evidence& e : found.evidence) {
    if (e.region.episode_id == out.selected_episode_id) out.evidence.push_back(e);
  }
  for (Evidence& e : found.stale) {
    if (e.tier == EvidenceTier::kTarget) out.stale.push_back(std::move(e));
  }
  return FollowMoves(seen, out.evidence, out.stale);
}

// (e) I_explore, and where the recalled episode saw the target.
Status EpisodicMemory::DecideExplore(const RecallQuery& q, RecallResult& out) const {
  ExploreInput explore;
  explore.instruction = q.instruction;
  explore.decomposition = out.decomposition;
  explore.recalled_episode_id = out.selected_episode_id;
  explore.evidence = out.evidence;
  explore.stale = out.stale;
  if (reasoner_->SeesImages("decide_explore")) {
    std::vector<int64_t> evidence_ids;
    for (size_t i = 0; i < out.evidence.size() && evidence_ids.size() < kExploreImages; ++i) {
      evidence_ids.push_back(out.evidence[i].region.observation_id);
    }
    HIMM_ASSIGN_OR_RETURN(auto evidence_views, episodes_.GetObservations(evidence_ids, true));
    for (const auto& v : evidence_views) explore.evidence_images.push_back(v.observation.rgb);
  }
  HIMM_ASSIGN_OR_RETURN(ExploreDecision decision, reasoner_->DecideExplore(explore));
  out.explore = decision.explore;
  out.explore_reason = std::move(decision.reason);
  out.target = ConsensusTarget(out.evidence);
  // The instance taken for the target: the one nearest where the evidence agrees it is; or,
  // with no trusted evidence, the one memory last saw and has seen absent since.
  double nearest = kSameObject;
  for (const Evidence& e : out.evidence) {
    if (!out.target || !e.object || !e.region.box_3d || e.tier != EvidenceTier::kTarget) continue;
    const double d = (e.region.box_3d->centre() - *out.target).head<2>().norm();
    if (d <= nearest) {
      nearest = d;
      out.target_object = e.object;
    }
  }
  if (!out.target) {
    for (const Evidence& e : out.stale) {
      if (e.object) {
        out.target_object = e.object;
        break;
      }
    }
  }
  return Status::Ok();
}

Result<PruneResult> EpisodicMemory::PruneFrontiers(const PruneQuery& q) const {
  if (mapper_ == nullptr || reasoner_ == nullptr) {
    return Status(Code::kUnimplemented, "this server has no maps or no reasoner");
  }
  HIMM_RETURN_IF_ERROR(ValidateId(q.episode_id, "episode_id", limits_));
  for (const Pose& p : q.recalled_poses) {
    if (!Finite(p)) return Status::InvalidArgument("a recalled pose has a NaN or infinity");
  }
  for (const Frontier& f : q.frontiers) {
    if (!f.point.allFinite()) {
      return Status::InvalidArgument("frontier " + std::to_string(f.id) + " is not finite");
    }
  }
  if (q.target && !q.target->allFinite()) return Status::InvalidArgument("target is not finite");
  // A replay prunes on the map the robot had at the step, against what memory held then.
  HIMM_ASSIGN_OR_RETURN(const Seen seen,
                        ReplaySeen(q.episode_id, q.replay_step, q.replay_sees_later));
  HIMM_ASSIGN_OR_RETURN(MapSnapshot current, q.replay_step
                                                 ? mapper_->GetAt(q.episode_id, q.replay_step, 0)
                                                 : mapper_->Get(q.episode_id));
  std::optional<MapSnapshot> recalled;
  if (!q.recalled_episode_id.empty()) {
    HIMM_RETURN_IF_ERROR(ValidateId(q.recalled_episode_id, "recalled_episode_id", limits_));
    HIMM_ASSIGN_OR_RETURN(recalled, MapSeen(q.recalled_episode_id, seen));
  }

  // A target the robot was sent to that has been seen absent since: explore instead.
  std::string seen_absent;
  if (!q.explore && q.target) {
    HIMM_ASSIGN_OR_RETURN(seen_absent, TargetSeenAbsent(q.episode_id, *q.target, seen));
  }

  FrontierInput in;
  in.instruction = q.instruction;
  in.explore = q.explore || !seen_absent.empty();
  in.target_gone = seen_absent;
  in.current = &current.map;
  in.frontiers = q.frontiers.empty() ? current.map.frontiers() : q.frontiers;
  in.recalled = recalled ? &recalled->map : nullptr;
  in.recalled_poses = q.recalled_poses;
  // The maps are rendered for a reasoner that looks at them, or for the caller.
  const bool render = q.render || reasoner_->SeesImages("choose_frontiers");
  if (render) {
    HIMM_ASSIGN_OR_RETURN(in.current_png, Png(current.map, {}));
  }
  if (render && recalled) {
    RenderOptions ro;
    ro.frontiers = false;
    ro.highlighted = q.recalled_poses;
    HIMM_ASSIGN_OR_RETURN(in.recalled_png, Png(recalled->map, ro));
  }
  HIMM_ASSIGN_OR_RETURN(FrontierChoice choice, reasoner_->ChooseFrontiers(in));

  PruneResult out;
  for (const Frontier& f : in.frontiers) {
    const bool keep = std::find(choice.keep.begin(), choice.keep.end(), f.id) != choice.keep.end();
    (keep ? out.kept : out.pruned).push_back(f);
  }
  out.reason = seen_absent.empty() ? std::move(choice.reason)
                                   : seen_absent + "; exploring instead: " + choice.reason;
  if (!in.explore && q.target) out.goal = q.target;
  if (q.render) {
    // For the caller, the current map with the verdict drawn: pruned frontiers apart from
    // kept ones, and the goal.
    RenderOptions verdict;
    for (const Frontier& f : out.pruned) verdict.pruned_frontiers.push_back(f.id);
    if (out.goal) verdict.marks.push_back({*out.goal, "goal"});
    HIMM_ASSIGN_OR_RETURN(out.current_png, Png(current.map, verdict));
    out.recalled_png = std::move(in.recalled_png);
  }
  return out;
}

Result<std::string> EpisodicMemory::TargetSeenAbsent(const std::string& episode_id,
                                                     const Eigen::Vector3d& target,
                                                     const Seen& seen) const {
  const ObjectOptions* options = object_options();
  if (options == nullptr) return std::string();
  HIMM_ASSIGN_OR_RETURN(Episode episode, episodes_.GetEpisode(episode_id));
  HIMM_ASSIGN_OR_RETURN(std::vector<ObjectInstance> objects,
                        maps_->Objects(episode.environment_id, "", seen.before_ns));
  const int64_t now = AssessedAt(seen);
  auto near = [&](const ObjectInstance& o) {
    return (o.box.centre() - target).head<2>().norm() <= options->match_distance_m;
  };
  const ObjectInstance* absent = nullptr;
  double confidence = 0;
  for (const ObjectInstance& o : objects) {
    if (!near(o)) continue;
    const ObjectAssessment a = Assess(o, now, *options);
    if (a.state == ObjectState::kAbsent && (absent == nullptr || a.confidence > confidence)) {
      absent = &o;
      confidence = a.confidence;
    }
  }
  if (absent == nullptr) return std::string();
  for (const ObjectInstance& o : objects) {
    // Another of its kind stands there now: the target is there after all.
    if (near(o) && o.label == absent->label && o.id != absent->id &&
        Assess(o, now, *options).state == ObjectState::kPresent) {
      return std::string();
    }
  }
  return "the " + absent->label + " at (" + Fixed(target.x()) + ", " + Fixed(target.y()) +
         ") was seen absent at " + FormatUtc(absent->last_absent_ns) +
         " after it was last seen at " + FormatUtc(absent->last_seen_ns) + " (object " +
         std::to_string(absent->id) + ", confidence " + Fixed(confidence) + ")";
}

Status EpisodicMemory::JudgeEvidence(const Decomposition& d, uint32_t k, const Seen& seen,
                                     std::vector<Evidence>& evidence,
                                     std::vector<Evidence>& stale) const {
  // The attributes asked of the target (sorted, unique): the decomposition's, and those its
  // name carries.
  const auto asked = SplitLabel(JoinWords(d.attributes) + " " + d.target_object).second;
  std::map<int64_t, ObjectInstance> objects;
  const ObjectOptions* options = object_options();
  if (options != nullptr) {
    std::vector<int64_t> ids;
    for (const Evidence& e : evidence) ids.push_back(e.region.region_id);
    HIMM_ASSIGN_OR_RETURN(objects, maps_->ObjectsOfRegions(ids, seen.before_ns));
  }
  const int64_t now = options != nullptr ? AssessedAt(seen) : 0;
  std::vector<Evidence> trusted;
  std::map<std::pair<EvidenceTier, std::string>, std::pair<uint32_t, uint32_t>> taken;
  for (Evidence& e : evidence) {
    if (auto it = objects.find(e.region.region_id); it != objects.end()) {
      e.object = ReportOn(std::move(it->second), now, *options);
    }
    e.stale_reason = StaleReason(e, asked);
    auto& [n_trusted, n_stale] = taken[{e.tier, e.query}];
    if (e.stale_reason.empty()) {
      if (n_trusted++ < k) trusted.push_back(std::move(e));
    } else if (n_stale++ < k) {
      stale.push_back(std::move(e));
    }
  }
  // Within each component, instances memory is no longer sure of come after the others.
  for (auto first = trusted.begin(); first != trusted.end();) {
    auto last = std::find_if(first, trusted.end(), [&](const Evidence& e) {
      return e.tier != first->tier || e.query != first->query;
    });
    std::stable_partition(first, last, [](const Evidence& e) {
      return !e.object || e.object->state != ObjectState::kUncertain;
    });
    first = last;
  }
  evidence = std::move(trusted);
  return Status::Ok();
}

Result<GoalQueryResult> EpisodicMemory::QueryRegions(const GoalQuery& q) const {
  HIMM_ASSIGN_OR_RETURN(GoalQueryResult out, JudgedRegions(q, Seen{}));
  HIMM_RETURN_IF_ERROR(FollowMoves(Seen{}, out.evidence, out.stale));
  return out;
}

Status EpisodicMemory::FollowMoves(const Seen& seen, std::vector<Evidence>& evidence,
                                   std::vector<Evidence>& stale) const {
  const ObjectOptions* options = object_options();
  if (options == nullptr || options->moved_min_sightings == 0) return Status::Ok();
  const int64_t now = AssessedAt(seen);
  // The instances of each kind the target evidence is of, read once.
  std::map<std::pair<std::string, std::string>, std::vector<ObjectInstance>> kinds;
  auto moved_to = [&](const Evidence& e) -> Result<const ObjectInstance*> {
    if (e.tier != EvidenceTier::kTarget || !e.object) return nullptr;
    const ObjectInstance& o = e.object->instance;
    auto [it, added] = kinds.try_emplace({o.environment_id, o.label});
    if (added) {
      HIMM_ASSIGN_OR_RETURN(it->second, maps_->Objects(o.environment_id, o.label, seen.before_ns));
    }
    return MovedTo(o, it->second, now, *options);
  };
  auto reason = [](const ObjectInstance& from, const ObjectInstance& to) {
    return "object " + std::to_string(from.id) + " (" + from.label + ") was last seen at " +
           FormatUtc(from.last_seen_ns) + "; object " + std::to_string(to.id) + ", a " +
           JoinWords(to.attributes) + (to.attributes.empty() ? "" : " ") + to.label +
           " first seen at " + FormatUtc(to.first_seen_ns) + " and in " +
           std::to_string(to.sightings) + " views since, last at (" + Fixed(to.box.centre().x()) +
           ", " + Fixed(to.box.centre().y()) + "), is taken for it moved";
  };
  struct Followed {
    size_t at;  // where in the trusted evidence the moved instance's evidence goes
    const ObjectInstance* to;
    std::string query;
    float similarity;
  };
  std::vector<Followed> followed;
  std::vector<Evidence> trusted;
  std::set<int64_t> shown;  // instances the trusted evidence already shows
  for (Evidence& e : evidence) {
    HIMM_ASSIGN_OR_RETURN(const ObjectInstance* to, moved_to(e));
    if (to == nullptr) {
      if (e.object) shown.insert(e.object->instance.id);
      trusted.push_back(std::move(e));
      continue;
    }
    e.stale_reason = reason(e.object->instance, *to);
    followed.push_back({trusted.size(), to, e.query, e.similarity});
    stale.push_back(std::move(e));
  }
  for (Evidence& e : stale) {
    if (!e.object || e.object->state != ObjectState::kAbsent) continue;
    HIMM_ASSIGN_OR_RETURN(const ObjectInstance* to, moved_to(e));
    if (to == nullptr) continue;
    e.stale_reason += "; " + reason(e.object->instance, *to);
    followed.push_back({trusted.size(), to, e.query, e.similarity});
  }
  // Each instance moved to, by its last sighting, where the first evidence it replaces was.
  std::erase_if(followed, [&](const Followed& f) { return !shown.insert(f.to->id).second; });
  std::vector<int64_t> ids;
  for (const Followed& f : followed) ids.push_back(f.to->last_region_id);
  HIMM_ASSIGN_OR_RETURN(std::vector<RegionRecord> regions, vectors_.GetRegions(ids));
  std::stable_sort(followed.begin(), followed.end(),
                   [](const Followed& a, const Followed& b) { return a.at > b.at; });
  for (const Followed& f : followed) {
    auto region = std::find_if(regions.begin(), regions.end(), [&](const RegionRecord& r) {
      return r.region_id == f.to->last_region_id;
    });
    if (region == regions.end()) continue;  // deleted meanwhile
    Evidence e;
    e.tier = EvidenceTier::kTarget;
    e.query = f.query;
    e.similarity = f.similarity;
    e.region = *region;
    e.object = ReportOn(*f.to, now, *options);
    trusted.insert(trusted.begin() + static_cast<std::ptrdiff_t>(f.at), std::move(e));
  }
  evidence = std::move(trusted);
  return Status::Ok();
}

Result<GoalQueryResult> EpisodicMemory::JudgedRegions(const GoalQuery& q, const Seen& seen) const {
  if (index_ == nullptr || embedders_ == nullptr) {
    return Status(Code::kUnimplemented, "this server has no semantic index");
  }
  if (q.k == 0 || q.k > 100) return Status::InvalidArgument("k must be within 1..100");
  if (!q.environment_id.empty()) {
    HIMM_RETURN_IF_ERROR(ValidateId(q.environment_id, "environment_id", limits_));
  }
  for (const std::string& e : q.episode_ids) {
    HIMM_RETURN_IF_ERROR(ValidateId(e, "episode_ids", limits_));
  }
  GoalQueryResult out;
  if (q.decomposition) {
    out.decomposition = *q.decomposition;
    if (out.decomposition.target_object.empty()) {
      return Status::InvalidArgument("the decomposition has no target_object");
    }
  } else {
    HIMM_ASSIGN_OR_RETURN(out.decomposition, Decompose(q.text));
    if (out.decomposition.target_object.empty()) {
      return Status::InvalidArgument("found no object to look for in '" + q.text +
                                     "'; name one, or send a decomposition");
    }
  }
  out.space = q.space.empty() ? options_.region_label_space : q.space;
  if (!vectors_.SpaceDimension(out.space)) {
    return Status::InvalidArgument("unknown embedding space '" + out.space + "'");
  }

  // The components in rank order; each is searched on its own.
  const Decomposition& d = out.decomposition;
  std::vector<std::pair<EvidenceTier, std::string>> components = {
      {EvidenceTier::kTarget, d.target_object}};
  for (const auto& o : d.relative_objects)
    components.emplace_back(EvidenceTier::kRelativeObject, o);
  for (const auto& a : d.relative_areas) components.emplace_back(EvidenceTier::kRelativeArea, a);
  std::vector<std::string> texts;
  for (const auto& c : components) texts.push_back(c.second);
  HIMM_ASSIGN_OR_RETURN(auto vectors, embedders_->EmbedTexts(out.space, texts));

  SearchFilter filter;
  if (!q.environment_id.empty()) filter.environment_id = q.environment_id;
  filter.episode_ids = q.episode_ids;
  if (!q.excluded_episode_id.empty()) filter.excluded_episode_id = q.excluded_episode_id;
  if (seen.before_ns != 0) filter.to_ns = seen.before_ns - 1;
  // With object instances kept, twice as many matches are searched for, so that k trusted
  // ones remain when some are stale.
  const uint32_t searched = object_options() != nullptr ? std::min(2 * q.k, 200u) : q.k;
  std::set<int64_t> taken;  // a region answers the highest-ranked component it matches
  for (size_t i = 0; i < components.size(); ++i) {
    HIMM_ASSIGN_OR_RETURN(
        auto hits, index_->Search(VectorKind::kRegion, out.space, vectors[i], searched, filter));
    std::vector<int64_t> ids;
    std::vector<float> scores;
    for (const SearchHit& h : hits) {
      if (h.score < options_.min_region_similarity || !taken.insert(h.id).second) continue;
      ids.push_back(h.id);
      scores.push_back(h.score);
    }
    HIMM_ASSIGN_OR_RETURN(auto regions, vectors_.GetRegions(ids));
    const size_t first = out.evidence.size();
    for (RegionRecord& r : regions) {
      const auto at = std::find(ids.begin(), ids.end(), r.region_id) - ids.begin();
      Evidence& e = out.evidence.emplace_back();
      e.tier = components[i].first;
      e.query = components[i].second;
      e.similarity = scores[static_cast<size_t>(at)];
      e.region = std::move(r);
    }
    // Equally similar labels (every view of the same object): the surest detection first.
    std::stable_sort(out.evidence.begin() + static_cast<std::ptrdiff_t>(first), out.evidence.end(),
                     [](const Evidence& a, const Evidence& b) {
                       if (a.similarity != b.similarity) return a.similarity > b.similarity;
                       return a.region.score > b.region.score;
                     });
  }
  HIMM_RETURN_IF_ERROR(JudgeEvidence(d, q.k, seen, out.evidence, out.stale));
  return out;
}

}  // namespace himm::server
