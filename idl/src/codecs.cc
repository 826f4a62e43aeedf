// The codec of every service (himm/wire/services.h): domain Query <-> wire request and domain
// Reply <-> wire response. A request field the wire leaves 0 or empty takes the domain
// struct's default; values beyond a documented limit are clamped here, where both ends see
// the same rule. Requests are validated further by the service (himm/common/validation.h).

#include <algorithm>
#include <utility>

#include "himm/wire/convert.h"
#include "himm/wire/services.h"

namespace himm::wire {

namespace {

// The domain default for a field the wire leaves 0 ("unset").
template <typename T>
T OrDefault(T wire, T fallback) {
  return wire == T{} ? fallback : wire;
}

}  // namespace

// --- Episodes ---------------------------------------------------------------------------

void BeginEpisodeService::Encode(const Query& in, Request* out) { ToWire(in, &out->episode()); }
Result<Episode> BeginEpisodeService::Decode(const Request& in) { return FromWire(in.episode()); }
void BeginEpisodeService::Encode(Reply in, Response* out) {
  out->episode_id(std::move(in.episode_id));
  out->duplicate(in.duplicate);
}
Result<BeginResult> BeginEpisodeService::Decode(Response in) {
  return BeginResult{std::move(in.episode_id()), in.duplicate()};
}

void EndEpisodeService::Encode(const Query& in, Request* out) {
  out->episode_id(in.episode_id);
  out->end_ns(in.end_ns);
  ToWire(in.outcome, &out->outcome());
}
Result<EndEpisodeQuery> EndEpisodeService::Decode(const Request& in) {
  HIMM_ASSIGN_OR_RETURN(Outcome outcome, FromWire(in.outcome()));
  return EndEpisodeQuery{in.episode_id(), std::move(outcome), in.end_ns()};
}
void EndEpisodeService::Encode(Reply in, Response* out) { out->duplicate(in); }
Result<Duplicate> EndEpisodeService::Decode(Response in) { return in.duplicate(); }

void GetEpisodeService::Encode(const Query& in, Request* out) { out->episode_id(in); }
Result<EpisodeId> GetEpisodeService::Decode(const Request& in) { return in.episode_id(); }
void GetEpisodeService::Encode(Reply in, Response* out) { ToWire(in, &out->episode()); }
Result<Episode> GetEpisodeService::Decode(Response in) { return FromWire(in.episode()); }

void ListEpisodesService::Encode(const Query& in, Request* out) {
  out->environment_id(in.environment_id);
  out->robot_id(in.robot_id);
  out->split(in.split ? std::string(ToString(*in.split)) : std::string());
  out->started_after_ns(in.started_after_ns);
  out->started_before_ns(in.started_before_ns);
  out->page_size(in.page_size);
  out->page_token(in.page_token);
}
Result<EpisodeFilter> ListEpisodesService::Decode(const Request& in) {
  EpisodeFilter f;
  f.environment_id = in.environment_id();
  f.robot_id = in.robot_id();
  if (!in.split().empty()) {
    HIMM_ASSIGN_OR_RETURN(f.split, ParseSplit(in.split()));
  }
  f.started_after_ns = in.started_after_ns();
  f.started_before_ns = in.started_before_ns();
  f.page_size = OrDefault(in.page_size(), EpisodeFilter{}.page_size);
  f.page_token = in.page_token();
  return f;
}
void ListEpisodesService::Encode(Reply in, Response* out) {
  ToWireAll(in.episodes, &out->episodes());
  out->next_page_token(std::move(in.next_page_token));
}
Result<EpisodePage> ListEpisodesService::Decode(Response in) {
  EpisodePage page;
  HIMM_ASSIGN_OR_RETURN(page.episodes, FromWireAll(in.episodes()));
  page.next_page_token = std::move(in.next_page_token());
  return page;
}

void DeleteEpisodeService::Encode(const Query& in, Request* out) { out->episode_id(in); }
Result<EpisodeId> DeleteEpisodeService::Decode(const Request& in) { return in.episode_id(); }
void DeleteEpisodeService::Encode(Reply in, Response* out) { out->observations_deleted(in); }
Result<Count> DeleteEpisodeService::Decode(Response in) { return in.observations_deleted(); }

// --- Observations -----------------------------------------------------------------------

void IngestObservationService::Encode(const Query& in, Request* out) {
  ToWire(in, &out->observation());
}
Result<Observation> IngestObservationService::Decode(const Request& in) {
  return FromWire(in.observation());
}
void IngestObservationService::Encode(Reply in, Response* out) {
  out->observation_id(static_cast<uint64_t>(in.observation_id));
  out->duplicate(in.duplicate);
}
Result<IngestResult> IngestObservationService::Decode(Response in) {
  return IngestResult{static_cast<int64_t>(in.observation_id()), in.duplicate()};
}

void GetObservationService::Encode(const Query& in, Request* out) {
  out->episode_id(in.episode_id);
  out->step(in.step);
  out->include_images(in.include_images);
  out->at_or_after(in.at_or_after);
}
Result<ObservationQuery> GetObservationService::Decode(const Request& in) {
  return ObservationQuery{in.episode_id(), in.step(), in.include_images(), in.at_or_after()};
}
void GetObservationService::Encode(Reply in, Response* out) {
  out->observation_id(static_cast<uint64_t>(in.observation_id));
  ToWire(in.observation, &out->observation());
}
Result<StoredObservation> GetObservationService::Decode(Response in) {
  HIMM_ASSIGN_OR_RETURN(Observation o, FromWire(in.observation()));
  return StoredObservation{static_cast<int64_t>(in.observation_id()), std::move(o)};
}

// --- Server -----------------------------------------------------------------------------

void ServerStatusService::Encode(const Query& in, Request* out) { out->check_integrity(in); }
Result<CheckIntegrity> ServerStatusService::Decode(const Request& in) {
  return in.check_integrity();
}
void ServerStatusService::Encode(Reply in, Response* out) {
  out->version(std::move(in.version));
  out->uptime_s(in.uptime_s);
  out->episodes(in.episodes);
  out->open_episodes(in.open_episodes);
  out->observations(in.observations);
  out->database_bytes(in.database_bytes);
  out->schema_version(in.schema_version);
  out->queues().resize(in.queues.size());
  for (size_t i = 0; i < in.queues.size(); ++i) {
    out->queues()[i].name(std::move(in.queues[i].name));
    out->queues()[i].depth(in.queues[i].depth);
    out->queues()[i].capacity(in.queues[i].capacity);
  }
  out->integrity(std::move(in.integrity));
}
Result<ServerInfo> ServerStatusService::Decode(Response in) {
  ServerInfo info;
  info.version = std::move(in.version());
  info.uptime_s = in.uptime_s();
  info.episodes = in.episodes();
  info.open_episodes = in.open_episodes();
  info.observations = in.observations();
  info.database_bytes = in.database_bytes();
  info.schema_version = in.schema_version();
  for (auto& q : in.queues()) info.queues.push_back({std::move(q.name()), q.depth(), q.capacity()});
  info.integrity = std::move(in.integrity());
  return info;
}

void BackupDatabaseService::Encode(const Query& in, Request* out) { out->path(in); }
Result<BackupPath> BackupDatabaseService::Decode(const Request& in) { return in.path(); }
void BackupDatabaseService::Encode(Reply in, Response* out) {
  out->path(std::move(in.path));
  out->bytes(in.bytes);
  out->episodes(in.episodes);
  out->observations(in.observations);
  out->seconds(in.seconds);
  out->integrity(std::move(in.integrity));
}
Result<BackupResult> BackupDatabaseService::Decode(Response in) {
  BackupResult r;
  r.path = std::move(in.path());
  r.bytes = in.bytes();
  r.episodes = in.episodes();
  r.observations = in.observations();
  r.seconds = in.seconds();
  r.integrity = std::move(in.integrity());
  return r;
}

// --- Maps -------------------------------------------------------------------------------

void GetMapService::Encode(const Query& in, Request* out) {
  out->episode_id(in.episode_id);
  out->include_grid(in.options.include_grid);
  out->include_png(in.options.include_png);
  out->pixels_per_cell(static_cast<uint32_t>(std::max(0, in.options.pixels_per_cell)));
  out->draw_frontiers(in.options.draw_frontiers);
  ToWireAll(in.options.highlight, &out->highlight());
  ToWireAll(in.options.marks, &out->marks());
}
Result<MapQuery> GetMapService::Decode(const Request& in) {
  MapQuery q;
  q.episode_id = in.episode_id();
  q.options.include_grid = in.include_grid();
  q.options.include_png = in.include_png();
  const uint32_t pixels = std::min<uint32_t>(in.pixels_per_cell(), kMaxPixelsPerCell);
  q.options.pixels_per_cell = OrDefault(static_cast<int>(pixels), MapRequest{}.pixels_per_cell);
  q.options.draw_frontiers = in.draw_frontiers();
  HIMM_ASSIGN_OR_RETURN(q.options.highlight, FromWireAll(in.highlight()));
  HIMM_ASSIGN_OR_RETURN(q.options.marks, FromWireAll(in.marks()));
  return q;
}
void GetMapService::Encode(Reply in, Response* out) {
  out->cell_size(in.cell_size);
  out->origin_x(in.origin.x());
  out->origin_y(in.origin.y());
  out->width(in.width);
  out->height(in.height);
  out->cells(std::move(in.cells));
  out->explored(std::move(in.explored));
  ToWireAll(in.frontiers, &out->frontiers());
  out->observations(in.observations);
  out->png(std::move(in.png));
  out->png_pixels_per_cell(in.png_pixels_per_cell);
}
Result<MapView> GetMapService::Decode(Response in) {
  MapView v;
  v.cell_size = in.cell_size();
  v.origin = {in.origin_x(), in.origin_y()};
  v.width = in.width();
  v.height = in.height();
  v.cells = std::move(in.cells());
  v.explored = std::move(in.explored());
  HIMM_ASSIGN_OR_RETURN(v.frontiers, FromWireAll(in.frontiers()));
  v.observations = in.observations();
  v.png = std::move(in.png());
  v.png_pixels_per_cell = in.png_pixels_per_cell();
  return v;
}

// --- Object instances -------------------------------------------------------------------

void ListObjectsService::Encode(const Query& in, Request* out) {
  out->environment_id(in.environment_id);
  out->label(in.label);
  if (in.state) out->state(std::string(ToString(*in.state)));
}
Result<ObjectFilter> ListObjectsService::Decode(const Request& in) {
  ObjectFilter f{in.environment_id(), in.label(), std::nullopt};
  if (!in.state().empty()) {
    HIMM_ASSIGN_OR_RETURN(f.state, ParseObjectState(in.state()));
  }
  return f;
}
void ListObjectsService::Encode(Reply in, Response* out) {
  out->assessed_ns(in.assessed_ns);
  ToWireAll(in.objects, &out->objects());
}
Result<ObjectList> ListObjectsService::Decode(Response in) {
  ObjectList l;
  l.assessed_ns = in.assessed_ns();
  HIMM_ASSIGN_OR_RETURN(l.objects, FromWireAll(in.objects()));
  return l;
}

void GetObjectService::Encode(const Query& in, Request* out) {
  out->object_id(in.object_id);
  out->include_png(in.include_png);
}
Result<ObjectQuery> GetObjectService::Decode(const Request& in) {
  return ObjectQuery{in.object_id(), in.include_png()};
}
void GetObjectService::Encode(Reply in, Response* out) {
  out->assessed_ns(in.assessed_ns);
  ToWire(in.object, &out->object());
  ToWireAll(in.events, &out->events());
  out->map_episode_id(std::move(in.map_episode_id));
  out->png(std::move(in.png));
}
Result<ObjectHistory> GetObjectService::Decode(Response in) {
  ObjectHistory h;
  h.assessed_ns = in.assessed_ns();
  HIMM_ASSIGN_OR_RETURN(h.object, FromWire(in.object()));
  HIMM_ASSIGN_OR_RETURN(h.events, FromWireAll(in.events()));
  h.map_episode_id = std::move(in.map_episode_id());
  h.png = std::move(in.png());
  return h;
}

// --- Goal queries -----------------------------------------------------------------------

void DecomposeService::Encode(const Query& in, Request* out) { out->text(in); }
Result<Text> DecomposeService::Decode(const Request& in) { return in.text(); }
void DecomposeService::Encode(Reply in, Response* out) { ToWire(in, &out->decomposition()); }
Result<Decomposition> DecomposeService::Decode(Response in) { return FromWire(in.decomposition()); }

void QueryRegionsService::Encode(const Query& in, Request* out) {
  out->text(in.text);
  ToWireOptional(in.decomposition, &out->decomposition());
  out->environment_id(in.environment_id);
  out->episode_ids(in.episode_ids);
  out->excluded_episode_id(in.excluded_episode_id);
  out->k(in.k);
  out->space(in.space);
}
Result<GoalQuery> QueryRegionsService::Decode(const Request& in) {
  GoalQuery q;
  q.text = in.text();
  q.decomposition = FromWireOptional(in.decomposition());
  q.environment_id = in.environment_id();
  q.episode_ids = in.episode_ids();
  q.excluded_episode_id = in.excluded_episode_id();
  q.k = OrDefault(in.k(), GoalQuery{}.k);
  q.space = in.space();
  return q;
}
void QueryRegionsService::Encode(Reply in, Response* out) {
  ToWire(in.decomposition, &out->decomposition());
  out->space(std::move(in.space));
  ToWireAll(in.evidence, &out->evidence());
  ToWireAll(in.stale, &out->stale());
}
Result<GoalQueryResult> QueryRegionsService::Decode(Response in) {
  GoalQueryResult r;
  r.decomposition = FromWire(in.decomposition());
  r.space = std::move(in.space());
  HIMM_ASSIGN_OR_RETURN(r.evidence, FromWireAll(in.evidence()));
  HIMM_ASSIGN_OR_RETURN(r.stale, FromWireAll(in.stale()));
  return r;
}

// --- Episodic memory --------------------------------------------------------------------

void RecallService::Encode(const Query& in, Request* out) {
  out->environment_id(in.environment_id);
  out->episode_id(in.episode_id);
  ToWire(in.rgb, &out->rgb());
  ToWire(in.global_embedding, &out->global_embedding());
  ToWireOptional(in.pose, &out->pose());
  out->instruction(in.instruction);
  ToWireOptional(in.decomposition, &out->decomposition());
  out->k(in.k);
  out->evidence_k(in.evidence_k);
  out->render_map(in.render_map);
  out->replay_step().clear();
  if (in.replay_step) out->replay_step().push_back(*in.replay_step);
  out->replay_sees_later(in.replay_sees_later);
}
Result<RecallQuery> RecallService::Decode(const Request& in) {
  RecallQuery q;
  q.environment_id = in.environment_id();
  q.episode_id = in.episode_id();
  HIMM_ASSIGN_OR_RETURN(q.rgb, FromWire(in.rgb()));
  q.global_embedding = FromWire(in.global_embedding());
  q.pose = FromWireOptional(in.pose());
  q.instruction = in.instruction();
  q.decomposition = FromWireOptional(in.decomposition());
  q.k = OrDefault(in.k(), RecallQuery{}.k);
  q.evidence_k = OrDefault(in.evidence_k(), RecallQuery{}.evidence_k);
  q.render_map = in.render_map();
  if (!in.replay_step().empty()) q.replay_step = in.replay_step().front();
  q.replay_sees_later = in.replay_sees_later();
  return q;
}
void RecallService::Encode(Reply in, Response* out) {
  ToWire(in.decomposition, &out->decomposition());
  ToWireAll(in.candidates, &out->candidates());
  out->selected_episode_id(std::move(in.selected_episode_id));
  ToWireAll(in.evidence, &out->evidence());
  out->explore(in.explore);
  out->explore_reason(std::move(in.explore_reason));
  ToWire(in.target, &out->target());
  ToWireOptional(in.target_object, &out->target_object());
  ToWireAll(in.stale, &out->stale());
  out->map_png(std::move(in.map_png));
}
Result<RecallResult> RecallService::Decode(Response in) {
  RecallResult r;
  r.decomposition = FromWire(in.decomposition());
  HIMM_ASSIGN_OR_RETURN(r.candidates, FromWireAll(in.candidates()));
  r.selected_episode_id = std::move(in.selected_episode_id());
  HIMM_ASSIGN_OR_RETURN(r.evidence, FromWireAll(in.evidence()));
  r.explore = in.explore();
  r.explore_reason = std::move(in.explore_reason());
  r.target = FromWire(in.target());
  HIMM_ASSIGN_OR_RETURN(r.target_object, FromWireOptional(in.target_object()));
  HIMM_ASSIGN_OR_RETURN(r.stale, FromWireAll(in.stale()));
  r.map_png = std::move(in.map_png());
  return r;
}

void PruneFrontiersService::Encode(const Query& in, Request* out) {
  out->episode_id(in.episode_id);
  ToWireAll(in.frontiers, &out->frontiers());
  out->instruction(in.instruction);
  out->explore(in.explore);
  out->recalled_episode_id(in.recalled_episode_id);
  ToWireAll(in.recalled_poses, &out->recalled_poses());
  ToWire(in.target, &out->target());
  out->render(in.render);
  out->replay_step().clear();
  if (in.replay_step) out->replay_step().push_back(*in.replay_step);
  out->replay_sees_later(in.replay_sees_later);
}
Result<PruneQuery> PruneFrontiersService::Decode(const Request& in) {
  PruneQuery q;
  q.episode_id = in.episode_id();
  HIMM_ASSIGN_OR_RETURN(q.frontiers, FromWireAll(in.frontiers()));
  q.instruction = in.instruction();
  q.explore = in.explore();
  q.recalled_episode_id = in.recalled_episode_id();
  HIMM_ASSIGN_OR_RETURN(q.recalled_poses, FromWireAll(in.recalled_poses()));
  q.target = FromWire(in.target());
  q.render = in.render();
  if (!in.replay_step().empty()) q.replay_step = in.replay_step().front();
  q.replay_sees_later = in.replay_sees_later();
  return q;
}
void PruneFrontiersService::Encode(Reply in, Response* out) {
  ToWireAll(in.kept, &out->kept());
  ToWireAll(in.pruned, &out->pruned());
  out->reason(std::move(in.reason));
  ToWire(in.goal, &out->goal());
  out->current_png(std::move(in.current_png));
  out->recalled_png(std::move(in.recalled_png));
}
Result<PruneResult> PruneFrontiersService::Decode(Response in) {
  PruneResult r;
  HIMM_ASSIGN_OR_RETURN(r.kept, FromWireAll(in.kept()));
  HIMM_ASSIGN_OR_RETURN(r.pruned, FromWireAll(in.pruned()));
  r.reason = std::move(in.reason());
  r.goal = FromWire(in.goal());
  r.current_png = std::move(in.current_png());
  r.recalled_png = std::move(in.recalled_png());
  return r;
}

// --- Semantic memory --------------------------------------------------------------------

void ExtractRulesService::Encode(const Query& in, Request* out) { out->episode_id(in); }
Result<EpisodeId> ExtractRulesService::Decode(const Request& in) { return in.episode_id(); }
void ExtractRulesService::Encode(Reply in, Response* out) {
  ToWire(in.record, &out->record());
  out->already_extracted(in.already_extracted);
  ToWireAll(in.added, &out->added());
  ToWireAll(in.merged, &out->merged());
}
Result<ExtractionResult> ExtractRulesService::Decode(Response in) {
  ExtractionResult r;
  r.record = FromWire(in.record());
  r.already_extracted = in.already_extracted();
  HIMM_ASSIGN_OR_RETURN(r.added, FromWireAll(in.added()));
  HIMM_ASSIGN_OR_RETURN(r.merged, FromWireAll(in.merged()));
  return r;
}

void QueryRulesService::Encode(const Query& in, Request* out) {
  out->question(in.question);
  ToWire(in.question_embedding, &out->question_embedding());
  out->k(in.k);
  out->category(in.category);
  out->inspect_only(in.inspect_only);
}
Result<RuleQuery> QueryRulesService::Decode(const Request& in) {
  RuleQuery q;
  q.question = in.question();
  q.question_embedding = FromWire(in.question_embedding());
  q.k = OrDefault(in.k(), RuleQuery{}.k);
  q.category = in.category();
  q.inspect_only = in.inspect_only();
  return q;
}
void QueryRulesService::Encode(Reply in, Response* out) {
  out->rules().resize(in.rules.size());
  out->similarities().resize(in.rules.size());
  for (size_t i = 0; i < in.rules.size(); ++i) {
    ToWire(in.rules[i].rule, &out->rules()[i]);
    out->similarities()[i] = in.rules[i].similarity;
  }
  out->prompt(std::move(in.prompt));
}
Result<RuleQueryResult> QueryRulesService::Decode(Response in) {
  if (in.similarities().size() != in.rules().size()) {
    return Status::DataLoss("query_rules reply has " + std::to_string(in.rules().size()) +
                            " rules but " + std::to_string(in.similarities().size()) +
                            " similarities");
  }
  HIMM_ASSIGN_OR_RETURN(Rules rules, FromWireAll(in.rules()));
  RuleQueryResult r;
  for (size_t i = 0; i < rules.size(); ++i) {
    r.rules.push_back({std::move(rules[i]), in.similarities()[i]});
  }
  r.prompt = std::move(in.prompt());
  return r;
}

void ListRulesService::Encode(const Query& in, Request* out) {
  out->category(in.category);
  out->key(in.key);
}
Result<RuleFilter> ListRulesService::Decode(const Request& in) {
  return RuleFilter{in.category(), in.key()};
}
void ListRulesService::Encode(Reply in, Response* out) { ToWireAll(in, &out->rules()); }
Result<Rules> ListRulesService::Decode(Response in) { return FromWireAll(in.rules()); }

void GetRuleService::Encode(const Query& in, Request* out) { out->rule_id(in); }
Result<RuleId> GetRuleService::Decode(const Request& in) { return in.rule_id(); }
void GetRuleService::Encode(Reply in, Response* out) { ToWire(in, &out->rule()); }
Result<Rule> GetRuleService::Decode(Response in) { return FromWire(in.rule()); }

void DeleteRuleService::Encode(const Query& in, Request* out) { out->rule_id(in); }
Result<RuleId> DeleteRuleService::Decode(const Request& in) { return in.rule_id(); }
void DeleteRuleService::Encode(Reply in, Response* out) { out->deleted(in); }
Result<Deleted> DeleteRuleService::Decode(Response in) { return in.deleted(); }

void ImportRulesService::Encode(const Query& in, Request* out) { ToWireAll(in, &out->rules()); }
Result<Rules> ImportRulesService::Decode(const Request& in) { return FromWireAll(in.rules()); }
void ImportRulesService::Encode(Reply in, Response* out) {
  out->added(in.added);
  out->merged(in.merged);
}
Result<ImportResult> ImportRulesService::Decode(Response in) {
  return ImportResult{in.added(), in.merged()};
}

}  // namespace himm::wire
