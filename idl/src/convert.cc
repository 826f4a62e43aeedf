#include "himm/wire/convert.h"

namespace himm::wire {

namespace msg = himm_msgs::msg;

namespace {

void PointToWire(const Eigen::Vector3d& p, msg::Point* out) {
  out->x(p.x());
  out->y(p.y());
  out->z(p.z());
}

Eigen::Vector3d PointFromWire(const msg::Point& p) { return {p.x(), p.y(), p.z()}; }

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

void ToWire(const Status& in, msg::ReplyStatus* out) {
  out->code(static_cast<int32_t>(in.code()));
  out->message(in.message());
}

Status FromWire(const msg::ReplyStatus& in) {
  if (in.code() == 0) return Status::Ok();
  return {static_cast<Code>(in.code()), in.message()};
}

void ToWire(const Pose& in, msg::Pose* out) {
  PointToWire(in.position, &out->position());
  auto& q = out->orientation();
  q.x(in.orientation.x());
  q.y(in.orientation.y());
  q.z(in.orientation.z());
  q.w(in.orientation.w());
}

Pose FromWire(const msg::Pose& in) {
  Pose p;
  p.position = PointFromWire(in.position());
  const auto& q = in.orientation();
  p.orientation = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
  return p;
}

void ToWire(const Outcome& in, msg::Outcome* out) {
  out->success(in.success);
  out->answer(in.answer);
  out->path_length(in.path_length);
}

Outcome FromWire(const msg::Outcome& in) { return {in.success(), in.answer(), in.path_length()}; }

void ToWire(const Episode& in, msg::Episode* out) {
  out->episode_id(in.episode_id);
  out->environment_id(in.environment_id);
  out->robot_id(in.robot_id);
  out->task_kind(std::string(ToString(in.task_kind)));
  out->instruction(in.instruction);
  out->split(std::string(ToString(in.split)));
  out->start_ns(in.start_ns);
  out->end_ns(in.end_ns);
  ToWire(in.outcome, &out->outcome());
  out->ground_truth_answer(in.ground_truth_answer);
  out->ground_truth_trajectory().resize(in.ground_truth_trajectory.size());
  for (size_t i = 0; i < in.ground_truth_trajectory.size(); ++i) {
    PointToWire(in.ground_truth_trajectory[i], &out->ground_truth_trajectory()[i]);
  }
  out->observation_count(in.observation_count);
}

Result<Episode> FromWire(const msg::Episode& in) {
  Episode e;
  e.episode_id = in.episode_id();
  e.environment_id = in.environment_id();
  e.robot_id = in.robot_id();
  HIMM_ASSIGN_OR_RETURN(e.task_kind,
                        ParseTaskKind(in.task_kind().empty() ? "free" : in.task_kind()));
  e.instruction = in.instruction();
  HIMM_ASSIGN_OR_RETURN(e.split, ParseSplit(in.split().empty() ? "live" : in.split()));
  e.start_ns = in.start_ns();
  e.end_ns = in.end_ns();
  e.outcome = FromWire(in.outcome());
  e.ground_truth_answer = in.ground_truth_answer();
  e.ground_truth_trajectory.reserve(in.ground_truth_trajectory().size());
  for (const auto& p : in.ground_truth_trajectory()) {
    e.ground_truth_trajectory.push_back(PointFromWire(p));
  }
  e.observation_count = in.observation_count();
  return e;
}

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
    w.box().x(r.box.x);
    w.box().y(r.box.y);
    w.box().width(r.box.width);
    w.box().height(r.box.height);
    w.mask_png(r.mask_png);
    w.box_3d().clear();
    if (r.box_3d) {
      msg::Box3D b;
      PointToWire(r.box_3d->min, &b.min());
      PointToWire(r.box_3d->max, &b.max());
      w.box_3d().push_back(b);
    }
    EmbeddingToWire(r.embedding, &w.embedding());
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
    r.box = {w.box().x(), w.box().y(), w.box().width(), w.box().height()};
    r.mask_png = w.mask_png();
    if (!w.box_3d().empty()) {
      r.box_3d = Box3D{PointFromWire(w.box_3d()[0].min()), PointFromWire(w.box_3d()[0].max())};
    }
    r.embedding = EmbeddingFromWire(w.embedding());
    o.regions.push_back(std::move(r));
  }
  HIMM_ASSIGN_OR_RETURN(o.cognitive_state, ParseCognitiveState(in.cognitive_state()));
  o.decision_log = in.decision_log();
  return o;
}

}  // namespace himm::wire
