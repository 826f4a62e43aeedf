#include "format.h"

#include "himm/common/json_codec.h"
#include "himm/common/validation.h"

#include <cinttypes>
#include <cstdio>
#include <ctime>

namespace himm::ctl {

using nlohmann::json;

namespace {
json ImageJson(const Image& im) {
  return {{"encoding", ToString(im.encoding)}, {"bytes", im.data.size()}};
}
json EmbeddingJson(const Embedding& e) {
  if (e.empty()) return nullptr;
  return {{"space", e.space}, {"dimension", e.values.size()}};
}
}  // namespace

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
  json j = ToJson(e, field::kView);
  j["ended"] = e.ended();
  return j;
}

json ObservationJson(int64_t id, const Observation& o) {
  json regions = json::array();
  for (const Region& r : o.regions) {
    json rj = {{"label", r.label},
               {"score", r.score},
               {"box", {r.box.x, r.box.y, r.box.width, r.box.height}},
               {"mask_bytes", r.mask_png.size()},
               {"embedding", EmbeddingJson(r.embedding)},
               {"source", r.source.empty() ? "robot" : r.source}};
    rj["box_3d"] = r.box_3d ? ToJson(*r.box_3d) : json(nullptr);
    regions.push_back(std::move(rj));
  }
  return {{"observation_id", id},
          {"episode_id", o.episode_id},
          {"step", o.step},
          {"stamp_ns", o.stamp_ns},
          {"pose", ToJson(o.pose)},
          {"intrinsics", ToJson(o.intrinsics)},
          {"rgb", ImageJson(o.rgb)},
          {"depth", ImageJson(o.depth)},
          {"global_embedding", EmbeddingJson(o.global_embedding)},
          {"regions", regions},
          {"cognitive_state", ToString(o.cognitive_state)},
          {"decision_log", o.decision_log}};
}

json ServerInfoJson(const ServerInfo& s) {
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

std::string JoinOrDash(const std::vector<std::string>& v) {
  if (v.empty()) return "-";
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

nlohmann::json DecompositionJson(const Decomposition& d) {
  return {{"target_object", d.target_object},
          {"relative_objects", d.relative_objects},
          {"relative_areas", d.relative_areas},
          {"attributes", d.attributes}};
}

std::string DecompositionText(const Decomposition& d) {
  return "target: " + (d.target_object.empty() ? "-" : d.target_object) +
         "   attributes: " + JoinOrDash(d.attributes) +
         "   relative objects: " + JoinOrDash(d.relative_objects) +
         "   relative areas: " + JoinOrDash(d.relative_areas) + "\n";
}

std::string CentreText(const Box3D& b) {
  const Eigen::Vector3d c = b.centre();
  char buf[64];
  std::snprintf(buf, sizeof buf, "(%.2f, %.2f, %.2f)", c.x(), c.y(), c.z());
  return buf;
}

nlohmann::json ObjectJson(const ObjectReport& r) {
  const ObjectInstance& o = r.instance;
  return {{"id", o.id},
          {"environment_id", o.environment_id},
          {"label", o.label},
          {"attributes", o.attributes},
          {"state", ToString(r.state)},
          {"confidence", r.confidence},
          {"state_since", FormatUtc(r.state_since_ns)},
          {"state_since_ns", r.state_since_ns},
          {"first_seen_ns", o.first_seen_ns},
          {"last_seen_ns", o.last_seen_ns},
          {"last_absent_ns", o.last_absent_ns},
          {"sightings", o.sightings},
          {"absences", o.absences},
          {"box", ToJson(o.box)}};
}

nlohmann::json EvidenceJson(const Evidence& e) {
  const RegionRecord& r = e.region;
  nlohmann::json j = {{"tier", ToString(e.tier)},
                      {"query", e.query},
                      {"similarity", e.similarity},
                      {"region_id", r.region_id},
                      {"observation_id", r.observation_id},
                      {"episode_id", r.episode_id},
                      {"environment_id", r.environment_id},
                      {"step", r.step},
                      {"label", r.label},
                      {"score", r.score},
                      {"box", {r.box.x, r.box.y, r.box.width, r.box.height}},
                      {"pose", ToJson(r.pose)}};
  if (r.box_3d) {
    j["box_3d"] = {{"min", {r.box_3d->min.x(), r.box_3d->min.y(), r.box_3d->min.z()}},
                   {"max", {r.box_3d->max.x(), r.box_3d->max.y(), r.box_3d->max.z()}}};
  }
  if (e.object) j["object"] = ObjectJson(*e.object);
  if (!e.stale_reason.empty()) j["stale_reason"] = e.stale_reason;
  return j;
}

nlohmann::json EvidenceJson(const std::vector<Evidence>& evidence) {
  nlohmann::json out = nlohmann::json::array();
  for (const Evidence& e : evidence) out.push_back(EvidenceJson(e));
  return out;
}

std::string StaleText(const std::vector<Evidence>& stale) {
  std::ostringstream t;
  if (!stale.empty()) t << stale.size() << " no longer trusted:\n";
  for (const Evidence& e : stale) {
    t << "  '" << e.region.label << "' of " << e.region.episode_id << " step " << e.region.step
      << ": " << e.stale_reason << "\n";
  }
  return t.str();
}

json FrontiersJson(const std::vector<Frontier>& frontiers) {
  json out = json::array();
  for (const Frontier& f : frontiers) {
    out.push_back({{"id", f.id}, {"x", f.point.x()}, {"y", f.point.y()}, {"cells", f.cells}});
  }
  return out;
}

std::string FrontierLines(const std::vector<Frontier>& frontiers) {
  std::string out;
  for (const Frontier& f : frontiers) {
    char line[96];
    std::snprintf(line, sizeof line, "  frontier %-4u at (%.2f, %.2f)  %u cells\n", f.id,
                  f.point.x(), f.point.y(), f.cells);
    out += line;
  }
  return out;
}

json RuleJson(const Rule& r) {
  json sources = json::array();
  for (const auto& s : r.sources)
    sources.push_back({{"episode_id", s.episode_id}, {"steps", s.steps}});
  return {{"rule_id", r.rule_id},
          {"key", r.key},
          {"form", ToString(r.form)},
          {"when", r.when},
          {"then", r.then},
          {"category", r.category},
          {"question", r.question},
          {"sources", sources},
          {"support", r.support},
          {"retrieved", r.retrieved},
          {"created", FormatUtc(r.created_ns)},
          {"updated", FormatUtc(r.updated_ns)}};
}

// The export format is RuleJson's; embeddings are not exported (each server embeds the
// questions in its own rule space on import).
Result<Rule> RuleFromJson(const nlohmann::json& j, size_t index) {
  const std::string where = "rule " + std::to_string(index);
  try {
    Rule r;
    r.key = j.at("key").get<std::string>();
    auto form = ParseRuleForm(j.at("form").get<std::string>());
    if (!form.ok()) return form.status().WithContext(where);
    r.form = *form;
    r.when = j.at("when").get<std::string>();
    r.then = j.at("then").get<std::string>();
    r.category = j.value("category", "");
    r.question = j.value("question", "");
    for (const auto& s : j.value("sources", json::array())) {
      r.sources.push_back(
          {s.at("episode_id").get<std::string>(), s.value("steps", std::vector<uint32_t>{})});
    }
    // JSON's \u0000 is a NUL that sending would cut the text at: refused, not truncated.
    for (const auto& [text, field] : {std::pair{&r.key, "key"},
                                      {&r.when, "when"},
                                      {&r.then, "then"},
                                      {&r.category, "category"},
                                      {&r.question, "question"}}) {
      if (auto problem = TextProblem(*text)) {
        return Status::InvalidArgument(where + ": " + field + " " + *problem);
      }
    }
    for (const RuleSource& s : r.sources) {
      HIMM_RETURN_IF_ERROR(ValidateId(s.episode_id, "sources.episode_id", {}).WithContext(where));
    }
    return r;
  } catch (const json::exception& e) {
    return Status::InvalidArgument(where + ": " + e.what());
  }
}

std::string RuleLine(const Rule& r) {
  char head[160];
  std::snprintf(head, sizeof head, "%-22s %-22s support %-3u retrieved %-4u %s\n",
                r.rule_id.c_str(), r.key.c_str(), r.support, r.retrieved,
                r.category.empty() ? "-" : r.category.c_str());
  return std::string(head) + "    " + RuleText(r) + "\n";
}
nlohmann::json MapJson(const MapView& m) {
  return {{"cell_size", m.cell_size},
          {"origin", {m.origin.x(), m.origin.y()}},
          {"width", m.width},
          {"height", m.height},
          {"observations", m.observations},
          {"frontiers", FrontiersJson(m.frontiers)}};
}
nlohmann::json RecallJson(const RecallResult& r) {
  nlohmann::json candidates = nlohmann::json::array();
  for (const RecallCandidate& c : r.candidates) {
    candidates.push_back({{"observation_id", c.observation_id},
                          {"episode_id", c.episode_id},
                          {"step", c.step},
                          {"pose", ToJson(c.pose)},
                          {"similarity", c.similarity},
                          {"verified", c.verified},
                          {"reason", c.reason}});
  }
  nlohmann::json j = {{"decomposition", DecompositionJson(r.decomposition)},
                      {"candidates", candidates},
                      {"selected_episode_id", r.selected_episode_id},
                      {"evidence", EvidenceJson(r.evidence)},
                      {"stale", EvidenceJson(r.stale)},
                      {"explore", r.explore},
                      {"explore_reason", r.explore_reason}};
  if (r.target) j["target"] = ToJson(*r.target);
  if (r.target_object) j["target_object"] = ObjectJson(*r.target_object);
  return j;
}

std::string RecallText(const RecallResult& r) {
  std::ostringstream t;
  t << DecompositionText(r.decomposition);
  char line[256];
  std::snprintf(line, sizeof line, "%-3s %-24s %5s %5s  %-8s %s\n", "#", "episode", "step", "sim",
                "verified", "reason");
  t << r.candidates.size() << " candidates\n" << line;
  for (size_t i = 0; i < r.candidates.size(); ++i) {
    const RecallCandidate& c = r.candidates[i];
    std::snprintf(line, sizeof line, "%-3zu %-24.24s %5u %5.2f  %-8s %s\n", i + 1,
                  c.episode_id.c_str(), c.step, c.similarity, c.verified ? "yes" : "no",
                  c.reason.c_str());
    t << line;
  }
  t << "selected episode: " << (r.selected_episode_id.empty() ? "-" : r.selected_episode_id) << " ("
    << r.evidence.size() << " target evidence)\n";
  if (r.target) {
    std::snprintf(line, sizeof line, "target seen at (%.2f, %.2f, %.2f)\n", r.target->x(),
                  r.target->y(), r.target->z());
    t << line;
  }
  if (r.target_object) {
    const ObjectReport& o = *r.target_object;
    t << "target object " << o.instance.id << " (" << o.instance.label << "): " << ToString(o.state)
      << " since " << FormatUtc(o.state_since_ns) << ", confidence " << Fixed(o.confidence)
      << ", last seen " << FormatUtc(o.instance.last_seen_ns) << "\n";
  }
  t << StaleText(r.stale);
  t << "I_explore = " << (r.explore ? 1 : 0) << ": " << r.explore_reason << "\n";
  return t.str();
}

}  // namespace himm::ctl
