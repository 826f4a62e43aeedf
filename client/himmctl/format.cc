#include "format.h"

#include <cinttypes>
#include <cstdio>
#include <ctime>

namespace himm::ctl {

using nlohmann::json;

namespace {
json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }
json ImageJson(const Image& im) {
  return {{"encoding", ToString(im.encoding)}, {"bytes", im.data.size()}};
}
json EmbeddingJson(const Embedding& e) {
  if (e.empty()) return nullptr;
  return {{"space", e.space}, {"dimension", e.values.size()}};
}
}  // namespace

std::string FormatTime(int64_t ns) {
  if (ns == 0) return "-";
  const time_t secs = static_cast<time_t>(ns / 1000000000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string FormatBytes(uint64_t b) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  double v = static_cast<double>(b);
  int u = 0;
  while (v >= 1024 && u < 4) {
    v /= 1024;
    ++u;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, u == 0 ? "%.0f %s" : "%.1f %s", v, units[u]);
  return buf;
}

Result<int64_t> ParseTime(const std::string& text) {
  std::tm tm{};
  char* end = nullptr;
  if ((end = strptime(text.c_str(), "%Y-%m-%dT%H:%M:%SZ", &tm)) && *end == '\0') {
    return static_cast<int64_t>(timegm(&tm)) * 1000000000;
  }
  tm = {};
  if ((end = strptime(text.c_str(), "%Y-%m-%d", &tm)) && *end == '\0') {
    return static_cast<int64_t>(timegm(&tm)) * 1000000000;
  }
  char* num_end = nullptr;
  const long long secs = std::strtoll(text.c_str(), &num_end, 10);
  if (!text.empty() && *num_end == '\0') return static_cast<int64_t>(secs) * 1000000000;
  return Status::InvalidArgument("time '" + text +
                                 "' is neither YYYY-MM-DD[THH:MM:SSZ] nor UNIX seconds");
}

json EpisodeJson(const Episode& e) {
  json traj = json::array();
  for (const auto& p : e.ground_truth_trajectory) traj.push_back(Vec(p));
  return {{"episode_id", e.episode_id},
          {"environment_id", e.environment_id},
          {"robot_id", e.robot_id},
          {"task_kind", ToString(e.task_kind)},
          {"instruction", e.instruction},
          {"split", ToString(e.split)},
          {"start_ns", e.start_ns},
          {"end_ns", e.end_ns},
          {"ended", e.ended()},
          {"outcome",
           {{"success", e.outcome.success},
            {"answer", e.outcome.answer},
            {"path_length", e.outcome.path_length}}},
          {"ground_truth", {{"answer", e.ground_truth_answer}, {"trajectory", traj}}},
          {"observation_count", e.observation_count}};
}

json ObservationJson(int64_t id, const Observation& o) {
  json regions = json::array();
  for (const Region& r : o.regions) {
    json rj = {{"label", r.label},
               {"score", r.score},
               {"box", {r.box.x, r.box.y, r.box.width, r.box.height}},
               {"mask_bytes", r.mask_png.size()},
               {"embedding", EmbeddingJson(r.embedding)}};
    rj["box_3d"] = r.box_3d ? json{{"min", Vec(r.box_3d->min)}, {"max", Vec(r.box_3d->max)}}
                            : json(nullptr);
    regions.push_back(std::move(rj));
  }
  const auto& q = o.pose.orientation;
  const auto& k = o.intrinsics;
  return {{"observation_id", id},
          {"episode_id", o.episode_id},
          {"step", o.step},
          {"stamp_ns", o.stamp_ns},
          {"pose", {{"position", Vec(o.pose.position)}, {"orientation", {q.x(), q.y(), q.z(), q.w()}}}},
          {"intrinsics",
           {{"width", k.width}, {"height", k.height}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}}},
          {"rgb", ImageJson(o.rgb)},
          {"depth", ImageJson(o.depth)},
          {"global_embedding", EmbeddingJson(o.global_embedding)},
          {"regions", regions},
          {"cognitive_state", ToString(o.cognitive_state)},
          {"decision_log", o.decision_log}};
}

json ServerInfoJson(const client::ServerInfo& s) {
  json queues = json::array();
  for (const auto& q : s.queues) {
    queues.push_back({{"name", q.name}, {"depth", q.depth}, {"capacity", q.capacity}});
  }
  json j = {{"version", s.version},
            {"uptime_s", s.uptime_s},
            {"episodes", s.episodes},
            {"open_episodes", s.open_episodes},
            {"observations", s.observations},
            {"database_bytes", s.database_bytes},
            {"schema_version", s.schema_version},
            {"queues", queues}};
  if (!s.integrity.empty()) j["integrity"] = s.integrity;
  return j;
}

}  // namespace himm::ctl
