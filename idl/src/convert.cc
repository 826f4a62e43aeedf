#include "himm/wire/convert.h"

#include <algorithm>

#include "field_codec.h"
#include "himm/common/text.h"

namespace himm::wire {

namespace msg = himm_msgs::msg;

namespace {

void BoxToWire(const Box2D& b, msg::Box2D* out) {
  out->x(b.x);
  out->y(b.y);
  out->width(b.width);
  out->height(b.height);
}

Box2D BoxFromWire(const msg::Box2D& b) { return {b.x(), b.y(), b.width(), b.height()}; }

// An optional 3D box is a sequence bounded to one element.
void Box3DToWire(const std::optional<Box3D>& b, std::vector<msg::Box3D>* out) {
  out->clear();
  if (!b) return;
  msg::Box3D w;
  ToWire(b->min, &w.min());
  ToWire(b->max, &w.max());
  out->push_back(w);
}

std::optional<Box3D> Box3DFromWire(const std::vector<msg::Box3D>& in) {
  if (in.empty()) return std::nullopt;
  return Box3D{FromWire(in[0].min()), FromWire(in[0].max())};
}

void EmbeddingToWire(const Embedding& e, msg::Embedding* out) {
  out->space(e.space);
  out->values(e.values);
}

Embedding EmbeddingFromWire(const msg::Embedding& e) { return {e.space(), e.values()}; }

Result<Image> ImageFromWire(const msg::Image& in, std::string_view what) {
  Image out;
  auto enc = ParseImageEncoding(in.encoding());
  if (!enc.ok()) return enc.status().WithContext(what);
  out.encoding = *enc;
  out.data = in.data();
  return out;
}

void ImageToWire(const Image& in, msg::Image* out) {
  out->encoding(std::string(ToString(in.encoding)));
  out->data(in.data);
}

}  // namespace

void ToWire(const Eigen::Vector3d& p, msg::Point* out) {
  out->x(p.x());
  out->y(p.y());
  out->z(p.z());
}

Eigen::Vector3d FromWire(const msg::Point& p) { return {p.x(), p.y(), p.z()}; }

void ToWire(const Status& in, msg::ReplyStatus* out) {
  out->code(static_cast<int32_t>(in.code()));
  // A message may quote what a request or a file held; the reply carries UTF-8 only.
  out->message(TextProblem(in.message()) ? RepairUtf8(in.message(), true) : in.message());
}

Status FromWire(const msg::ReplyStatus& in) {
  if (in.code() == 0) return Status::Ok();
  return {static_cast<Code>(in.code()), in.message()};
}

void ToWire(const Pose& in, msg::Pose* out) {
  ToWire(in.position, &out->position());
  auto& q = out->orientation();
  q.x(in.orientation.x());
  q.y(in.orientation.y());
  q.z(in.orientation.z());
  q.w(in.orientation.w());
}

Pose FromWire(const msg::Pose& in) {
  Pose p;
  p.position = FromWire(in.position());
  const auto& q = in.orientation();
  p.orientation = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
  return p;
}

// A struct's conversions over its field list: each kWire field to the message member of
// its name and back.
#define HIMM_FIELD_TO_WIRE(member, json, forms) \
  if constexpr (((forms)&field::kWire) != 0) fields::ToMember(in.member, out->member());
#define HIMM_FIELD_FROM_WIRE(member, json, forms)                                             \
  if constexpr (((forms)&field::kWire) != 0) {                                                \
    HIMM_RETURN_IF_ERROR(fields::FromMember(in.member(), value.member).WithContext(#member)); \
  }

void ToWire(const Outcome& in, msg::Outcome* out){HIMM_OUTCOME_FIELDS(HIMM_FIELD_TO_WIRE)}

Result<Outcome> FromWire(const msg::Outcome& in) {
  Outcome value;
  HIMM_OUTCOME_FIELDS(HIMM_FIELD_FROM_WIRE)
  return value;
}

void ToWire(const Episode& in, msg::Episode* out){HIMM_EPISODE_FIELDS(HIMM_FIELD_TO_WIRE)}

Result<Episode> FromWire(const msg::Episode& in) {
  Episode value;
  HIMM_EPISODE_FIELDS(HIMM_FIELD_FROM_WIRE)
  return value;
}

#undef HIMM_FIELD_TO_WIRE
#undef HIMM_FIELD_FROM_WIRE

void ToWire(const Observation& in, msg::Observation* out) {
  out->episode_id(in.episode_id);
  out->step(in.step);
  out->stamp_ns(in.stamp_ns);
  ToWire(in.pose, &out->pose());
  auto& k = out->intrinsics();
  k.width(in.intrinsics.width);
  k.height(in.intrinsics.height);
  k.fx(in.intrinsics.fx);
  k.fy(in.intrinsics.fy);
  k.cx(in.intrinsics.cx);
  k.cy(in.intrinsics.cy);
  ImageToWire(in.rgb, &out->rgb());
  ImageToWire(in.depth, &out->depth());
  EmbeddingToWire(in.global_embedding, &out->global_embedding());
  out->regions().resize(in.regions.size());
  for (size_t i = 0; i < in.regions.size(); ++i) {
    const Region& r = in.regions[i];
    msg::Region& w = out->regions()[i];
    w.label(r.label);
    w.score(r.score);
    BoxToWire(r.box, &w.box());
    w.mask_png(r.mask_png);
    Box3DToWire(r.box_3d, &w.box_3d());
    EmbeddingToWire(r.embedding, &w.embedding());
    w.source(r.source);
  }
  out->cognitive_state(std::string(ToString(in.cognitive_state)));
  out->decision_log(in.decision_log);
}

Result<Observation> FromWire(const msg::Observation& in) {
  Observation o;
  o.episode_id = in.episode_id();
  o.step = in.step();
  o.stamp_ns = in.stamp_ns();
  o.pose = FromWire(in.pose());
  const auto& k = in.intrinsics();
  o.intrinsics = {k.width(), k.height(), k.fx(), k.fy(), k.cx(), k.cy()};
  HIMM_ASSIGN_OR_RETURN(o.rgb, ImageFromWire(in.rgb(), "rgb"));
  HIMM_ASSIGN_OR_RETURN(o.depth, ImageFromWire(in.depth(), "depth"));
  o.global_embedding = EmbeddingFromWire(in.global_embedding());
  o.regions.reserve(in.regions().size());
  for (const msg::Region& w : in.regions()) {
    Region r;
    r.label = w.label();
    r.score = w.score();
    r.box = BoxFromWire(w.box());
    r.mask_png = w.mask_png();
    r.box_3d = Box3DFromWire(w.box_3d());
    r.embedding = EmbeddingFromWire(w.embedding());
    r.source = w.source();
    o.regions.push_back(std::move(r));
  }
  HIMM_ASSIGN_OR_RETURN(o.cognitive_state, ParseCognitiveState(in.cognitive_state()));
  o.decision_log = in.decision_log();
  return o;
}

void ToWire(const Decomposition& in, msg::Decomposition* out) {
  out->target_object(in.target_object);
  out->relative_objects(in.relative_objects);
  out->relative_areas(in.relative_areas);
  out->attributes(in.attributes);
}

Decomposition FromWire(const msg::Decomposition& in) {
  return {in.target_object(), in.relative_objects(), in.relative_areas(), in.attributes()};
}

void ToWire(const MemoryEvent& in, msg::MemoryEvent* out) {
  out->seq(in.sequence);
  out->server_start_ns(in.server_start_ns);
  out->stamp_ns(in.stamp_ns);
  out->kind(std::string(ToString(in.kind)));
  out->episode_id(in.episode_id);
  out->environment_id(in.environment_id);
  out->robot_id(in.robot_id);
  const size_t named = std::min(in.rule_ids.size(), MemoryEvent::kMaxRuleIds);
  out->rule_ids().assign(in.rule_ids.begin(), in.rule_ids.begin() + static_cast<long>(named));
  out->count(in.count);
}

Result<MemoryEvent> FromWire(const msg::MemoryEvent& in) {
  MemoryEvent e;
  e.sequence = in.seq();
  e.server_start_ns = in.server_start_ns();
  e.stamp_ns = in.stamp_ns();
  HIMM_ASSIGN_OR_RETURN(e.kind, ParseEventKind(in.kind()));
  e.episode_id = in.episode_id();
  e.environment_id = in.environment_id();
  e.robot_id = in.robot_id();
  e.rule_ids = in.rule_ids();
  e.count = in.count();
  return e;
}

void ToWire(const Evidence& in, msg::Evidence* out) {
  const RegionRecord& r = in.region;
  out->tier(std::string(ToString(in.tier)));
  out->query(in.query);
  out->similarity(in.similarity);
  out->region_id(r.region_id);
  out->observation_id(r.observation_id);
  out->episode_id(r.episode_id);
  out->environment_id(r.environment_id);
  out->step(r.step);
  out->stamp_ns(r.stamp_ns);
  ToWire(r.pose, &out->pose());
  out->label(r.label);
  out->score(r.score);
  BoxToWire(r.box, &out->box());
  Box3DToWire(r.box_3d, &out->box_3d());
  ToWireOptional(in.object, &out->object());
  out->stale_reason(in.stale_reason);
}

Result<Evidence> FromWire(const msg::Evidence& in) {
  Evidence e;
  bool known = false;
  for (EvidenceTier t :
       {EvidenceTier::kTarget, EvidenceTier::kRelativeObject, EvidenceTier::kRelativeArea}) {
    if (in.tier() == ToString(t)) {
      e.tier = t;
      known = true;
    }
  }
  if (!known) {
    return Status::InvalidArgument("evidence tier '" + in.tier() +
                                   "' is not target, relative_object or relative_area");
  }
  e.query = in.query();
  e.similarity = in.similarity();
  RegionRecord& r = e.region;
  r.region_id = in.region_id();
  r.observation_id = in.observation_id();
  r.episode_id = in.episode_id();
  r.environment_id = in.environment_id();
  r.step = in.step();
  r.stamp_ns = in.stamp_ns();
  r.pose = FromWire(in.pose());
  r.label = in.label();
  r.score = in.score();
  r.box = BoxFromWire(in.box());
  r.box_3d = Box3DFromWire(in.box_3d());
  HIMM_ASSIGN_OR_RETURN(e.object, FromWireOptional(in.object()));
  e.stale_reason = in.stale_reason();
  return e;
}

void ToWire(const Image& in, msg::Image* out) { ImageToWire(in, out); }
Result<Image> FromWire(const msg::Image& in) { return ImageFromWire(in, "image"); }
void ToWire(const Embedding& in, msg::Embedding* out) { EmbeddingToWire(in, out); }
Embedding FromWire(const msg::Embedding& in) { return EmbeddingFromWire(in); }

void ToWire(const ObjectReport& in, msg::ObjectInstance* out) {
  const ObjectInstance& o = in.instance;
  out->id(o.id);
  out->environment_id(o.environment_id);
  out->label(o.label);
  out->attributes(o.attributes);
  ToWire(o.box.min, &out->box().min());
  ToWire(o.box.max, &out->box().max());
  out->state(std::string(ToString(in.state)));
  out->confidence(in.confidence);
  out->state_since_ns(in.state_since_ns);
  out->first_seen_ns(o.first_seen_ns);
  out->last_seen_ns(o.last_seen_ns);
  out->last_absent_ns(o.last_absent_ns);
  out->sightings(o.sightings);
  out->absences(o.absences);
}

Result<ObjectReport> FromWire(const msg::ObjectInstance& in) {
  ObjectReport r;
  HIMM_ASSIGN_OR_RETURN(r.state, ParseObjectState(in.state()));
  ObjectInstance& o = r.instance;
  o.id = in.id();
  o.environment_id = in.environment_id();
  o.label = in.label();
  o.attributes = in.attributes();
  o.box = Box3D{FromWire(in.box().min()), FromWire(in.box().max())};
  o.first_seen_ns = in.first_seen_ns();
  o.last_seen_ns = in.last_seen_ns();
  o.last_absent_ns = in.last_absent_ns();
  o.sightings = in.sightings();
  o.absences = in.absences();
  r.confidence = in.confidence();
  r.state_since_ns = in.state_since_ns();
  return r;
}

void ToWire(const ObjectEvent& in, msg::ObjectEvent* out) {
  out->absent(in.absent);
  out->episode_id(in.episode_id);
  out->step(in.step);
  out->stamp_ns(in.stamp_ns);
  ToWire(in.pose, &out->pose());
  ToWire(in.box.min, &out->box().min());
  ToWire(in.box.max, &out->box().max());
}

ObjectEvent FromWire(const msg::ObjectEvent& in) {
  ObjectEvent e;
  e.absent = in.absent();
  e.episode_id = in.episode_id();
  e.step = in.step();
  e.stamp_ns = in.stamp_ns();
  e.pose = FromWire(in.pose());
  e.box = Box3D{FromWire(in.box().min()), FromWire(in.box().max())};
  return e;
}

void ToWire(const Frontier& in, msg::Frontier* out) {
  out->id(in.id);
  out->x(in.point.x());
  out->y(in.point.y());
  out->cells(in.cells);
}

Frontier FromWire(const msg::Frontier& in) {
  Frontier f;
  f.id = in.id();
  f.point = {in.x(), in.y()};
  f.centroid = f.point;
  f.cells = in.cells();
  return f;
}

void ToWire(const MapMark& in, msg::MapMark* out) {
  ToWire(in.at, &out->at());
  out->label(in.label);
}

MapMark FromWire(const msg::MapMark& in) { return {FromWire(in.at()), in.label()}; }

void ToWire(const RecallCandidate& in, msg::RecallCandidate* out) {
  out->observation_id(in.observation_id);
  out->episode_id(in.episode_id);
  out->step(in.step);
  ToWire(in.pose, &out->pose());
  out->similarity(in.similarity);
  out->verified(in.verified);
  out->reason(in.reason);
}

RecallCandidate FromWire(const msg::RecallCandidate& in) {
  return {in.observation_id(), in.episode_id(), in.step(),  FromWire(in.pose()),
          in.similarity(),     in.verified(),   in.reason()};
}

void ToWire(const Rule& in, msg::Rule* out) {
  out->rule_id(in.rule_id);
  out->key(in.key);
  out->form(std::string(ToString(in.form)));
  out->when(in.when);
  out->then(in.then);
  out->category(in.category);
  out->question(in.question);
  EmbeddingToWire(in.question_embedding, &out->question_embedding());
  out->sources().resize(in.sources.size());
  for (size_t i = 0; i < in.sources.size(); ++i) {
    out->sources()[i].episode_id(in.sources[i].episode_id);
    out->sources()[i].steps(in.sources[i].steps);
  }
  out->support(in.support);
  out->retrieved(in.retrieved);
  out->created_ns(in.created_ns);
  out->updated_ns(in.updated_ns);
}

Result<Rule> FromWire(const msg::Rule& in) {
  Rule r;
  r.rule_id = in.rule_id();
  r.key = in.key();
  HIMM_ASSIGN_OR_RETURN(r.form, ParseRuleForm(in.form()));
  r.when = in.when();
  r.then = in.then();
  r.category = in.category();
  r.question = in.question();
  r.question_embedding = EmbeddingFromWire(in.question_embedding());
  for (const auto& s : in.sources()) r.sources.push_back({s.episode_id(), s.steps()});
  r.support = in.support();
  r.retrieved = in.retrieved();
  r.created_ns = in.created_ns();
  r.updated_ns = in.updated_ns();
  return r;
}

void ToWire(const ExtractionRecord& in, msg::ExtractionRecord* out) {
  out->episode_id(in.episode_id);
  out->extractor(in.extractor);
  out->threshold(in.threshold);
  out->outcome(in.outcome);
  out->deviations(in.deviations);
  out->pseudocode(in.pseudocode);
  out->rules_added(in.rules_added);
  out->rules_merged(in.rules_merged);
  out->extracted_ns(in.extracted_ns);
}

ExtractionRecord FromWire(const msg::ExtractionRecord& in) {
  ExtractionRecord r;
  r.episode_id = in.episode_id();
  r.extractor = in.extractor();
  r.threshold = in.threshold();
  r.outcome = in.outcome();
  r.deviations = in.deviations();
  r.pseudocode = in.pseudocode();
  r.rules_added = in.rules_added();
  r.rules_merged = in.rules_merged();
  r.extracted_ns = in.extracted_ns();
  return r;
}

}  // namespace himm::wire
