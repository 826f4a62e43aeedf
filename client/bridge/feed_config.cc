#include "himm/bridge/feed_config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <set>

#include "himm/wire/dds_fields.h"

namespace himm::bridge {

namespace {

// A fully qualified ROS 2 name: "/" and parts of letters, digits and "_" split by single "/",
// none starting with a digit (design.ros2.org, "Topic and Service name design").
bool IsRosName(const std::string& name) {
  if (name.size() < 2 || name.front() != '/' || name.back() == '/') return false;
  bool part_start = true;
  for (size_t i = 1; i < name.size(); ++i) {
    const char c = name[i];
    if (c == '/') {
      if (part_start) return false;  // "//"
      part_start = true;
      continue;
    }
    const bool digit = c >= '0' && c <= '9';
    const bool word = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    if (!(word || digit) || (digit && part_start)) return false;
    part_start = false;
  }
  return true;
}

// Reads the keys of one YAML map into their fields; every key of the map must be one of
// them.
class MapReader {
 public:
  MapReader(const YAML::Node& map, std::string where) : map_(map), where_(std::move(where)) {}

  template <typename T>
  void Field(const std::string& key, T& value) {
    known_.insert(key);
    if (const YAML::Node n = map_[key]) value = n.as<T>();
  }
  // A value the file gives in other units than the field: `scale` of the file's per field's.
  template <typename T>
  void Scaled(const std::string& key, T& value, double scale) {
    known_.insert(key);
    if (const YAML::Node n = map_[key])
      value = static_cast<T>(std::llround(n.as<double>() * scale));
  }
  void Angle(const std::string& key, double& radians) {
    known_.insert(key);
    if (const YAML::Node n = map_[key]) radians = n.as<double>() * M_PI / 180;
  }
  // A nested map, read by `read(MapReader&)`.
  template <typename F>
  Status Section(const std::string& key, F&& read) {
    known_.insert(key);
    const YAML::Node n = map_[key];
    if (!n) return Status::Ok();
    if (!n.IsMap()) return Status::InvalidArgument(where_ + key + " must be a map");
    MapReader inner(n, where_ + key + ".");
    HIMM_RETURN_IF_ERROR(read(inner));
    return inner.Unknown();
  }
  Status Unknown() const {
    for (const auto& kv : map_) {
      const std::string key = kv.first.as<std::string>();
      if (!known_.contains(key))
        return Status::InvalidArgument("unknown key '" + where_ + key + "'");
    }
    return Status::Ok();
  }

 private:
  const YAML::Node map_;
  std::string where_;
  std::set<std::string> known_;
};

Status ReadRoot(MapReader& r, FeedConfig* c) {
  r.Field("robot_id", c->robot_id);
  r.Field("environment_id", c->environment_id);
  r.Field("map_frame", c->feed.topics.map_frame);
  HIMM_RETURN_IF_ERROR(r.Section("topics", [&](MapReader& t) {
    FeedTopics& f = c->feed.topics;
    t.Field("colour", f.colour);
    t.Field("depth", f.depth);
    t.Field("camera_info", f.camera_info);
    t.Field("depth_camera_info", f.depth_camera_info);
    t.Field("detections", f.detections);
    t.Field("tf", f.tf);
    t.Field("tf_static", f.tf_static);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(r.Section("keyframes", [&](MapReader& k) {
    KeyframeOptions& o = c->feed.keyframes;
    k.Scaled("max_skew_ms", o.max_skew_ns, 1e6);
    k.Scaled("min_interval_s", o.min_interval_ns, 1e9);
    k.Scaled("max_interval_s", o.max_interval_ns, 1e9);
    k.Field("min_translation_m", o.min_translation_m);
    k.Angle("min_rotation_deg", o.min_rotation_rad);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(r.Section("recorder", [&](MapReader& k) {
    RecorderSettings& s = c->recorder;
    k.Field("episode_id", s.episode_id);
    k.Field("begin", s.begin);
    k.Field("services", s.services);
    k.Field("idle_timeout_s", s.idle_timeout_s);
    k.Field("hold_ms", s.hold_ms);
    k.Field("queue", s.queue);
    k.Field("window", s.window);
    k.Field("diagnostics_period_s", s.diagnostics_period_s);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(r.Section("regions", [&](MapReader& k) {
    RobotRegions& g = c->regions;
    k.Field("propose", g.proposal.propose);
    k.Field("queue", g.proposal.queue);
    k.Field("max_regions", g.proposal.max_regions);
    k.Field("wait_ms", g.wait_ms);
    k.Field("base_url", g.chat.base_url);
    k.Field("model", g.chat.model);
    k.Field("api_key_env", g.chat.api_key_env);
    k.Field("timeout_ms", g.chat.timeout_ms);
    k.Field("max_attempts", g.chat.max_attempts);
    k.Field("max_concurrency", g.chat.max_concurrency);
    return Status::Ok();
  }));
  HIMM_RETURN_IF_ERROR(r.Section("ros", [&](MapReader& h) {
    wire::VisitDdsFields(c->ros, h);
    return Status::Ok();
  }));
  return r.Section("himm", [&](MapReader& h) {
    wire::VisitDdsFields(c->himm, h);
    return h.Section("security", [&](MapReader& s) {
      wire::VisitSecurityFields(c->himm.security, s);
      return Status::Ok();
    });
  });
}

// The settings' own checks, past what the YAML types say.
Status Check(const FeedConfig& c) {
  const RecorderSettings& r = c.recorder;
  if (r.begin != "start" && r.begin != "service") {
    return Status::InvalidArgument("recorder.begin is '" + r.begin +
                                   "'; it is start (record from the start) or service (record "
                                   "from a call of begin_episode)");
  }
  if (!r.services.empty() && !IsRosName(r.services)) {
    return Status::InvalidArgument("recorder.services '" + r.services +
                                   "' is no ROS 2 name: /, then letters, digits and _ in "
                                   "parts split by single /, no / at the end");
  }
  const RobotRegions& g = c.regions;
  if (g.proposal.propose != "none" && g.proposal.propose != "remote") {
    return Status::InvalidArgument("regions.propose is '" + g.proposal.propose +
                                   "'; it is none or remote");
  }
  if (g.wait_ms < 0 || g.wait_ms > 600'000) {
    return Status::InvalidArgument("regions.wait_ms must be 0 to 600000");
  }
  if (r.begin == "service" && r.services.empty()) {
    return Status::InvalidArgument(
        "recorder.begin is service but recorder.services is empty: nothing could begin an "
        "episode");
  }
  for (const auto& [name, dds] : {std::pair{"ros", &c.ros}, std::pair{"himm", &c.himm}}) {
    if (dds->domain < 0 || dds->domain > 232) {
      return Status::InvalidArgument(std::string(name) + ".domain " + std::to_string(dds->domain) +
                                     " is outside 0..232");
    }
  }
  if (!(r.idle_timeout_s >= 0) || !(r.diagnostics_period_s >= 0) || r.hold_ms < 0 ||
      r.hold_ms > 10'000) {
    return Status::InvalidArgument(
        "recorder.idle_timeout_s and diagnostics_period_s must be >= 0, hold_ms 0..10000");
  }
  if (r.queue < 1 || r.queue > 4096 || r.window < 1 || r.window > 64) {
    return Status::InvalidArgument("recorder.queue must be 1..4096 and window 1..64");
  }
  const KeyframeOptions& k = c.feed.keyframes;
  if (k.max_skew_ns < 0 || k.min_interval_ns < 0 || k.max_interval_ns < k.min_interval_ns ||
      !(k.min_translation_m >= 0) || !(k.min_rotation_rad >= 0)) {
    return Status::InvalidArgument(
        "keyframes: values must be >= 0 and max_interval_s at least min_interval_s");
  }
  return Status::Ok();
}

}  // namespace

Status ReadFeedConfig(const std::string& file, FeedConfig* config) {
  try {
    const YAML::Node root = YAML::LoadFile(file);
    if (root.IsNull()) return Check(*config);  // an empty file: every default
    if (!root.IsMap()) return Status::InvalidArgument(file + ": the file must be a map");
    MapReader r(root, "");
    Status st = ReadRoot(r, config);
    if (st.ok()) st = r.Unknown();
    if (st.ok()) st = Check(*config);
    return st.ok() ? st : Status(st.code(), file + ": " + st.message());
  } catch (const std::exception& e) {
    return Status::InvalidArgument(file + ": " + e.what());
  }
}

}  // namespace himm::bridge
