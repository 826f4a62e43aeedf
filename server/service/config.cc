#include "himm/server/config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>

#include "himm/wire/dds_fields.h"

namespace himm::server {
namespace {

// The one list of configuration fields (besides embedding_spaces), visited by the parser and
// by the printer. `C` is ServerConfig or const ServerConfig.
template <typename C, typename Visitor>
void VisitFields(C& c, Visitor& v) {
  v.Section("store");
  v.Field("backend", c.store.backend);
  v.Field("path", c.store.path);
  v.Field("postgresql", c.store.postgresql);
  v.Field("synchronous", c.store.synchronous);
  v.Field("busy_timeout_ms", c.store.busy_timeout_ms);
  v.Field("write_queue_capacity", c.store.write_queue_capacity);
  v.Field("max_batch", c.store.max_batch);
  v.Field("read_connections", c.store.read_connections);
  v.Field("reserve_bytes", c.store.reserve_bytes);
  v.Section("dds");
  wire::VisitDdsFields(c.dds, v);
  v.Section("security");
  wire::VisitSecurityFields(c.dds.security, v);
  v.Section("views");
  v.Field("environments", c.views.environments);
  v.Field("frame", c.views.frame);
  v.Field("period_ms", c.views.period_ms);
  v.Section("workers");
  v.Field("threads", c.workers.threads);
  v.Field("queue_capacity", c.workers.queue_capacity);
  v.Field("drain_timeout_ms", c.workers.drain_timeout_ms);
  v.Section("limits");
  v.Field("max_observation_bytes", c.limits.max_observation_bytes);
  v.Field("max_regions", c.limits.max_regions);
  v.Field("max_text_bytes", c.limits.max_text_bytes);
  v.Field("max_trajectory_points", c.limits.max_trajectory_points);
  v.Field("quaternion_tolerance", c.limits.quaternion_tolerance);
  v.Field("max_id_bytes", c.limits.max_id_bytes);
  v.Field("max_request_bytes", c.limits.max_request_bytes);
  v.Field("max_bulk_request_bytes", c.limits.max_bulk_request_bytes);
  v.Field("max_render_pixels", c.limits.max_render_pixels);
  v.Field("max_concurrent_renders", c.limits.max_concurrent_renders);
  v.Field("max_coordinate_m", c.limits.max_coordinate_m);
  v.Field("max_map_radius_m", c.limits.max_map_radius_m);
  v.Field("max_image_side", c.limits.max_image_side);
  v.Field("min_field_of_view_deg", c.limits.min_field_of_view_deg);
  v.Field("max_field_of_view_deg", c.limits.max_field_of_view_deg);
  v.Section("maps");
  v.Field("cell_size", c.maps.map.cell_size);
  v.Field("floor_z", c.maps.map.floor_z);
  v.Field("min_obstacle_height", c.maps.map.min_obstacle_height);
  v.Field("max_obstacle_height", c.maps.map.max_obstacle_height);
  v.Field("max_depth", c.maps.map.max_depth);
  v.Field("explored_radius", c.maps.map.explored_radius);
  v.Field("pixel_stride", c.maps.map.pixel_stride);
  v.Field("min_frontier_cells", c.maps.map.min_frontier_cells);
  v.Field("min_unknown_region", c.maps.map.min_unknown_region);
  v.Field("frontier_match_distance", c.maps.map.frontier_match_distance);
  v.Field("max_cells_per_side", c.maps.map.max_cells_per_side);
  v.Field("batch", c.maps.batch);
  v.Field("cache_size", c.maps.cache_size);
  v.Field("decoded_depth_bytes", c.maps.decoded_depth_bytes);
  v.Section("objects");
  v.Field("track", c.maps.track_objects);
  v.Field("match_distance_m", c.maps.objects.match_distance_m);
  v.Field("match_cosine", c.maps.objects.match_cosine);
  v.Field("attribute_mismatch_cost", c.maps.objects.attribute_mismatch_cost);
  v.Field("absence_range_m", c.maps.objects.absence_range_m);
  v.Field("absence_image_margin", c.maps.objects.absence_image_margin);
  v.Field("occlusion_tolerance_m", c.maps.objects.occlusion_tolerance_m);
  v.Field("miss_range_m", c.maps.objects.miss_range_m);
  v.Field("confidence_half_life_s", c.maps.objects.confidence_half_life_s);
  v.Field("uncertain_below", c.maps.objects.uncertain_below);
  v.Field("moved_min_sightings", c.maps.objects.moved_min_sightings);
  v.Section("semantic");
  v.Field("embed_images", c.semantic.embed_images);
  v.Field("image_space", c.semantic.image_space);
  v.Field("embed_region_labels", c.semantic.embed_region_labels);
  v.Field("compute_region_boxes", c.semantic.compute_region_boxes);
  v.Field("region_label_space", c.semantic.region_label_space);
  v.Field("min_region_similarity", c.semantic.min_region_similarity);
  v.Field("rule_space", c.semantic.rule_space);
  v.Field("rule_merge_similarity", c.semantic.rule_merge_similarity);
  v.Section("index");
  v.Field("kind", c.index.kind);
  v.Field("hnsw_min_vectors", c.index.hnsw_min_vectors);
  v.Field("hnsw_m", c.index.hnsw_m);
  v.Field("hnsw_ef_construction", c.index.hnsw_ef_construction);
  v.Field("hnsw_ef_search", c.index.hnsw_ef_search);
  v.Field("build_threads", c.index.build_threads);
  v.Field("int8_spaces", c.index.int8_spaces);
  v.Field("int8_candidates", c.index.int8_candidates);
  v.Field("snapshot_dir", c.index.snapshot_dir);
  v.Field("snapshot_interval_s", c.index.snapshot_interval_s);
  v.Section("episodic");
  v.Field("verify_min_similarity", c.episodic.verify_min_similarity);
  v.Field("verify_max_distance", c.episodic.verify_max_distance);
  v.Field("explore_min_similarity", c.episodic.explore_min_similarity);
  v.Field("explore_min_sightings", c.episodic.explore_min_sightings);
  v.Field("explored_share", c.episodic.explored_share);
  v.Field("frontier_radius", c.episodic.frontier_radius);
  v.Field("d_min", c.episodic.d_min);
  v.Field("frontier_rule", c.episodic.frontier_rule);
  v.Section("reasoner");
  v.Field("decompose", c.reasoner.decompose);
  v.Field("verify_place", c.reasoner.verify_place);
  v.Field("decide_explore", c.reasoner.decide_explore);
  v.Field("choose_frontiers", c.reasoner.choose_frontiers);
  v.Field("extract_rules", c.reasoner.extract_rules);
  v.Field("on_remote_failure", c.reasoner.on_remote_failure);
  v.Field("base_url", c.chat.base_url);
  v.Field("model", c.chat.model);
  v.Field("api_key_env", c.chat.api_key_env);
  v.Field("timeout_ms", c.chat.timeout_ms);
  v.Field("max_attempts", c.chat.max_attempts);
  v.Field("max_concurrency", c.chat.max_concurrency);
  v.Field("prompt_dir", c.chat.prompt_dir);
  v.Section("regions");
  v.Field("propose", c.regions.propose);
  v.Field("queue", c.regions.queue);
  v.Field("max_regions", c.regions.max_regions);
  v.Section("log");
  v.Field("level", c.log.level);
  v.Field("format", c.log.format);
  v.End();
}

// Reads the keys of YAML mappings into fields, rejecting keys nobody claimed; each key read
// is noted in `sources` (when given) as coming from `source`.
class Parser {
 public:
  Parser(const YAML::Node& root, ConfigSources* sources, std::string source)
      : root_(root), sources_(sources), source_(std::move(source)) {}

  void Section(const std::string& name) {
    Close();
    section_ = name;
    node_ = root_[name];
    claimed_.clear();
  }

  template <typename T>
  void Field(const char* key, T& out) {
    claimed_.insert(key);
    if (!status_.ok() || !node_ || !node_.IsMap() || !node_[key]) return;
    try {
      out = node_[key].template as<T>();
      if (sources_ != nullptr) (*sources_)[section_ + "." + key] = source_;
    } catch (const YAML::Exception& e) {
      status_ = Status::InvalidArgument(section_ + "." + key + ": " + e.msg);
    }
  }

  void End() { Close(); }
  const Status& status() const { return status_; }

 private:
  void Close() {
    if (!status_.ok() || section_.empty() || !node_) return;
    if (!node_.IsMap()) {
      status_ = Status::InvalidArgument(section_ + " must be a mapping");
      return;
    }
    for (const auto& kv : node_) {
      const auto key = kv.first.as<std::string>();
      if (!claimed_.contains(key)) {
        status_ =
            Status::InvalidArgument("unknown configuration key '" + section_ + "." + key + "'");
        return;
      }
    }
  }

  YAML::Node root_;
  ConfigSources* sources_;
  std::string source_;
  YAML::Node node_;
  std::string section_;
  std::set<std::string> claimed_;
  Status status_;
};

// Writes the fields as YAML, each with a comment naming where its value came from when
// `sources` is given.
class Printer {
 public:
  Printer(YAML::Emitter& out, const ConfigSources* sources) : out_(out), sources_(sources) {}

  void Section(const char* name) {
    if (open_) out_ << YAML::EndMap;
    out_ << YAML::Key << name << YAML::Value << YAML::BeginMap;
    open_ = true;
    section_ = name;
  }
  template <typename T>
  void Field(const char* key, const T& value) {
    out_ << YAML::Key << key << YAML::Value << value;
    Source(key);
  }
  void Field(const char* key, const std::vector<std::string>& value) {
    out_ << YAML::Key << key << YAML::Value << YAML::Flow << value;
    Source(key);
  }
  void End() {
    if (open_) out_ << YAML::EndMap;
    open_ = false;
  }

 private:
  void Source(const char* key) {
    if (sources_ == nullptr) return;
    out_ << YAML::Comment(SourceOf(*sources_, section_ + "." + key));
  }

  YAML::Emitter& out_;
  const ConfigSources* sources_;
  std::string section_;
  bool open_ = false;
};

Status ParseSpaces(const YAML::Node& spaces, ServerConfig& c) {
  if (!spaces) return Status::Ok();
  if (!spaces.IsSequence()) {
    return Status::InvalidArgument("embedding_spaces must be a list of {name, dimension}");
  }
  c.embedding_spaces.clear();
  for (size_t i = 0; i < spaces.size(); ++i) {
    const std::string where = "embedding_spaces[" + std::to_string(i) + "]";
    if (!spaces[i].IsMap()) return Status::InvalidArgument(where + " must be a mapping");
    EmbeddingSpace s;
    for (const auto& kv : spaces[i]) {
      const auto key = kv.first.as<std::string>();
      try {
        if (key == "name") {
          s.name = kv.second.as<std::string>();
        } else if (key == "dimension") {
          s.dimension = kv.second.as<uint32_t>();
        } else if (key == "provider") {
          s.provider = kv.second.as<std::string>();
        } else {
          return Status::InvalidArgument("unknown configuration key '" + where + "." + key + "'");
        }
      } catch (const YAML::Exception& e) {
        return Status::InvalidArgument(where + "." + key + ": " + e.msg);
      }
    }
    if (s.name.empty() || s.dimension == 0) {
      return Status::InvalidArgument(where + " needs a name and a positive dimension");
    }
    c.embedding_spaces.push_back(std::move(s));
  }
  return Status::Ok();
}

Status ParseEndpoints(const YAML::Node& list, ServerConfig& c) {
  if (!list) return Status::Ok();
  if (!list.IsSequence()) {
    return Status::InvalidArgument("embedding_endpoints must be a list of {name, base_url, model}");
  }
  c.embedding_endpoints.clear();
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string where = "embedding_endpoints[" + std::to_string(i) + "]";
    if (!list[i].IsMap()) return Status::InvalidArgument(where + " must be a mapping");
    NamedEndpoint n;
    EmbeddingEndpoint& e = n.endpoint;
    for (const auto& kv : list[i]) {
      const auto key = kv.first.as<std::string>();
      try {
        if (key == "name") {
          n.name = kv.second.as<std::string>();
        } else if (key == "base_url") {
          e.base_url = kv.second.as<std::string>();
        } else if (key == "model") {
          e.model = kv.second.as<std::string>();
        } else if (key == "api_key_env") {
          e.api_key_env = kv.second.as<std::string>();
        } else if (key == "timeout_ms") {
          e.timeout_ms = kv.second.as<int>();
        } else if (key == "max_attempts") {
          e.max_attempts = kv.second.as<int>();
        } else if (key == "images") {
          e.images = kv.second.as<bool>();
        } else {
          return Status::InvalidArgument("unknown configuration key '" + where + "." + key + "'");
        }
      } catch (const YAML::Exception& ex) {
        return Status::InvalidArgument(where + "." + key + ": " + ex.msg);
      }
    }
    if (n.name.empty() || n.name == "builtin" || n.name == "client") {
      return Status::InvalidArgument(where + " needs a name other than builtin and client");
    }
    if (e.timeout_ms <= 0 || e.max_attempts <= 0) {
      return Status::InvalidArgument(where + ": timeout_ms and max_attempts must be positive");
    }
    c.embedding_endpoints.push_back(std::move(n));
  }
  return Status::Ok();
}

// Collects the section names VisitFields knows, next to the two lists parsed on their own.
struct Sections {
  std::set<std::string> names = {"embedding_spaces", "embedding_endpoints"};
  void Section(const std::string& name) { names.insert(name); }
  template <typename T>
  void Field(const char*, const T&) {}
  void End() {}
};

Status ParseInto(const YAML::Node& root, ServerConfig& c, ConfigSources* sources,
                 const std::string& source) {
  if (!root || root.IsNull()) return Status::Ok();
  if (!root.IsMap()) return Status::InvalidArgument("configuration must be a YAML mapping");
  static const std::set<std::string> kSections = [] {
    Sections sections;
    const ServerConfig defaults;
    VisitFields(defaults, sections);
    return sections.names;
  }();
  for (const auto& kv : root) {
    const auto key = kv.first.as<std::string>();
    if (!kSections.contains(key)) {
      return Status::InvalidArgument("unknown configuration section '" + key + "'");
    }
  }
  Parser parser(root, sources, source);
  VisitFields(c, parser);
  HIMM_RETURN_IF_ERROR(parser.status());
  if (sources != nullptr) {
    for (const char* list : {"embedding_spaces", "embedding_endpoints"}) {
      if (root[list]) (*sources)[list] = source;
    }
  }
  HIMM_RETURN_IF_ERROR(ParseSpaces(root["embedding_spaces"], c));
  return ParseEndpoints(root["embedding_endpoints"], c);
}

Status Check(const ServerConfig& c) {
  if (c.store.backend != "sqlite" && c.store.backend != "postgresql") {
    return Status::InvalidArgument("store.backend must be sqlite or postgresql");
  }
  if (c.store.synchronous != "full" && c.store.synchronous != "normal") {
    return Status::InvalidArgument("store.synchronous must be full or normal");
  }
  if (c.workers.threads == 0) return Status::InvalidArgument("workers.threads must be >= 1");
  if (c.views.period_ms < 100 || c.views.period_ms > 600'000) {
    return Status::InvalidArgument("views.period_ms must be 100 to 600000");
  }
  if (c.views.frame.empty()) return Status::InvalidArgument("views.frame must not be empty");
  if (c.regions.propose != "none" && c.regions.propose != "remote") {
    return Status::InvalidArgument("regions.propose must be none or remote, not '" +
                                   c.regions.propose + "'");
  }
  if (c.regions.queue < 1 || c.regions.queue > 100'000) {
    return Status::InvalidArgument("regions.queue must be 1 to 100000");
  }
  if (c.regions.max_regions < 1 || c.regions.max_regions > 64) {
    return Status::InvalidArgument("regions.max_regions must be 1 to 64");
  }
  if (c.workers.queue_capacity == 0) {
    return Status::InvalidArgument("workers.queue_capacity must be >= 1");
  }
  if (!(c.maps.map.cell_size > 0) || !(c.maps.map.max_depth > 0) ||
      c.maps.map.max_obstacle_height <= c.maps.map.min_obstacle_height) {
    return Status::InvalidArgument(
        "maps: cell_size and max_depth must be positive and max_obstacle_height above "
        "min_obstacle_height");
  }
  if (c.index.kind != "exact" && c.index.kind != "hnsw" && c.index.kind != "auto") {
    return Status::InvalidArgument("index.kind must be exact, hnsw or auto");
  }
  if (const ObjectOptions& o = c.maps.objects;
      !(o.match_distance_m > 0) || !(o.absence_range_m > 0) || !(o.occlusion_tolerance_m >= 0) ||
      !(o.confidence_half_life_s > 0) || !(o.miss_range_m >= 0) ||
      !(o.absence_image_margin >= 0 && o.absence_image_margin < 0.5) ||
      !(o.match_cosine >= -1 && o.match_cosine <= 1) || !std::isfinite(o.attribute_mismatch_cost) ||
      !(o.uncertain_below >= 0 && o.uncertain_below <= 1)) {
    return Status::InvalidArgument(
        "objects: match_distance_m, absence_range_m and confidence_half_life_s must be positive, "
        "occlusion_tolerance_m and miss_range_m >= 0, absence_image_margin in [0, 0.5), "
        "match_cosine in [-1, 1], attribute_mismatch_cost finite and uncertain_below in [0, 1]");
  }
  if (c.index.hnsw_m < 2 || c.index.hnsw_ef_construction == 0 || c.index.hnsw_ef_search == 0 ||
      c.index.snapshot_interval_s <= 0) {
    return Status::InvalidArgument(
        "index: hnsw_m must be >= 2, hnsw_ef_construction, hnsw_ef_search and "
        "snapshot_interval_s positive");
  }
  if (c.index.int8_candidates == 0 || c.index.int8_candidates > 100) {
    return Status::InvalidArgument("index.int8_candidates must be 1 to 100");
  }
  for (const std::string& space : c.index.int8_spaces) {
    if (std::none_of(c.embedding_spaces.begin(), c.embedding_spaces.end(),
                     [&](const EmbeddingSpace& s) { return s.name == space; })) {
      return Status::InvalidArgument("index.int8_spaces names '" + space +
                                     "', which is not one of embedding_spaces");
    }
  }
  if (c.episodic.frontier_rule != "beyond" && c.episodic.frontier_rule != "within") {
    return Status::InvalidArgument("episodic.frontier_rule must be beyond or within");
  }
  if (!(c.episodic.d_min >= 0) || !(c.episodic.verify_max_distance >= 0) ||
      !(c.episodic.frontier_radius > 0)) {
    return Status::InvalidArgument(
        "episodic: d_min and verify_max_distance must be >= 0, frontier_radius positive");
  }
  for (const std::string* route :
       {&c.reasoner.decompose, &c.reasoner.verify_place, &c.reasoner.decide_explore,
        &c.reasoner.choose_frontiers, &c.reasoner.extract_rules}) {
    if (*route != "builtin" && *route != "remote") {
      return Status::InvalidArgument("reasoner routes must be builtin or remote, not '" + *route +
                                     "'");
    }
  }
  if (c.reasoner.on_remote_failure != "fallback" && c.reasoner.on_remote_failure != "fail") {
    return Status::InvalidArgument("reasoner.on_remote_failure must be fallback or fail");
  }
  if (c.chat.timeout_ms <= 0 || c.chat.max_attempts <= 0 || c.chat.max_concurrency <= 0) {
    return Status::InvalidArgument(
        "reasoner: timeout_ms, max_attempts and max_concurrency must be positive");
  }
  if (c.log.format != "text" && c.log.format != "json") {
    return Status::InvalidArgument("log.format must be text or json");
  }
  static const std::set<std::string> kLevels = {"trace", "debug", "info", "warn", "error"};
  if (!kLevels.contains(c.log.level)) {
    return Status::InvalidArgument("log.level must be trace, debug, info, warn or error");
  }
  return Status::Ok();
}

}  // namespace

Result<ServerConfig> ParseConfig(const std::string& yaml_text, ServerConfig base,
                                 ConfigSources* sources, const std::string& source) {
  try {
    HIMM_RETURN_IF_ERROR(ParseInto(YAML::Load(yaml_text), base, sources, source));
  } catch (const YAML::Exception& e) {
    return Status::InvalidArgument(std::string("configuration is not valid YAML: ") + e.what());
  }
  HIMM_RETURN_IF_ERROR(Check(base));
  return base;
}

Result<ServerConfig> LoadConfigFile(const std::string& path, ServerConfig base,
                                    ConfigSources* sources) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot read configuration file " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  auto parsed = ParseConfig(ss.str(), std::move(base), sources, "file " + path);
  if (!parsed.ok()) return parsed.status().WithContext(path);
  return parsed;
}

Status ApplyOverride(ServerConfig& config, const std::string& assignment, ConfigSources* sources) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    return Status::InvalidArgument("override '" + assignment +
                                   "' is not section.field=value (or section=value)");
  }
  const std::string key = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  const auto dot = key.find('.');
  const std::string yaml = dot == std::string::npos ? key + ": " + value + "\n"
                                                    : key.substr(0, dot) + ":\n  " +
                                                          key.substr(dot + 1) + ": " + value + "\n";
  HIMM_ASSIGN_OR_RETURN(config, ParseConfig(yaml, config, sources, "flag --set " + key));
  return Status::Ok();
}

Result<ConfigSources> EnvironmentSources() {
  ConfigSources out;
  static constexpr std::pair<const char*, const char*> kVariables[] = {
      {"ROS_DOMAIN_ID", "dds.domain"},
      {"ROS_DISCOVERY_SERVER", "dds.discovery_servers"},
      {"ROS_SECURITY_ENABLE", "security.enable"},
      {"ROS_SECURITY_KEYSTORE", "security.keystore"},
      {"ROS_SECURITY_ENCLAVE", "security.enclave"},
      {"ROS_SECURITY_STRATEGY", "security.strategy"},
  };
  for (const auto& [variable, key] : kVariables) {
    const char* value = std::getenv(variable);
    if (value == nullptr || *value == '\0') continue;
    out[key] = std::string("environment ") + variable;
  }
  // A domain id the environment gets wrong is an error, not domain 0.
  if (const char* id = std::getenv("ROS_DOMAIN_ID"); id != nullptr && *id != '\0') {
    char* end = nullptr;
    const long v = std::strtol(id, &end, 10);
    if (end == id || *end != '\0' || v < 0 || v > 232) {
      return Status::InvalidArgument(std::string("ROS_DOMAIN_ID '") + id +
                                     "' is not a DDS domain id (0 to 232)");
    }
  }
  if (const char* on = std::getenv("ROS_SECURITY_ENABLE"); on != nullptr && *on != '\0' &&
                                                           std::string_view(on) != "true" &&
                                                           std::string_view(on) != "false") {
    return Status::InvalidArgument(std::string("ROS_SECURITY_ENABLE '") + on +
                                   "' is neither true nor false");
  }
  return out;
}

std::string SourceOf(const ConfigSources& sources, const std::string& key) {
  const auto it = sources.find(key);
  return it == sources.end() ? "default" : it->second;
}

std::string ToYaml(const ServerConfig& c, const ConfigSources* sources) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  Printer printer(out, sources);
  VisitFields(c, printer);
  out << YAML::Key << "embedding_spaces" << YAML::Value;
  if (sources != nullptr) out << YAML::Comment(SourceOf(*sources, "embedding_spaces"));
  out << YAML::BeginSeq;
  for (const auto& s : c.embedding_spaces) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "name" << YAML::Value << s.name << YAML::Key
        << "dimension" << YAML::Value << s.dimension << YAML::Key << "provider" << YAML::Value
        << s.provider << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "embedding_endpoints" << YAML::Value;
  if (sources != nullptr) out << YAML::Comment(SourceOf(*sources, "embedding_endpoints"));
  out << YAML::BeginSeq;
  for (const auto& n : c.embedding_endpoints) {
    out << YAML::BeginMap << YAML::Key << "name" << YAML::Value << n.name << YAML::Key << "base_url"
        << YAML::Value << n.endpoint.base_url << YAML::Key << "model" << YAML::Value
        << n.endpoint.model << YAML::Key << "api_key_env" << YAML::Value << n.endpoint.api_key_env
        << YAML::Key << "timeout_ms" << YAML::Value << n.endpoint.timeout_ms << YAML::Key
        << "max_attempts" << YAML::Value << n.endpoint.max_attempts << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace himm::server
