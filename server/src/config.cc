#include "himm/server/config.h"

#include <yaml-cpp/yaml.h>

#include <fstream>
#include <set>
#include <sstream>

namespace himm::server {
namespace {

// Reads the keys of one YAML mapping into fields, rejecting keys nobody claimed.
class Section {
 public:
  Section(const YAML::Node& node, std::string path) : node_(node), path_(std::move(path)) {}

  template <typename T>
  Section& Field(const char* key, T& out) {
    claimed_.insert(key);
    if (!node_ || !node_[key]) return *this;
    if (!status_.ok()) return *this;
    try {
      out = node_[key].template as<T>();
    } catch (const YAML::Exception& e) {
      status_ = Status::InvalidArgument(path_ + key + ": " + e.msg);
    }
    return *this;
  }

  Status Finish() const {
    if (!status_.ok()) return status_;
    if (!node_) return Status::Ok();
    if (!node_.IsMap()) return Status::InvalidArgument(path_ + " must be a mapping");
    for (const auto& kv : node_) {
      const auto key = kv.first.as<std::string>();
      if (!claimed_.contains(key)) {
        return Status::InvalidArgument("unknown configuration key '" + path_ + key + "'");
      }
    }
    return Status::Ok();
  }

 private:
  YAML::Node node_;
  std::string path_;
  std::set<std::string> claimed_;
  Status status_;
};

Status ParseInto(const YAML::Node& root, ServerConfig& c) {
  if (!root || root.IsNull()) return Status::Ok();
  if (!root.IsMap()) return Status::InvalidArgument("configuration must be a YAML mapping");
  for (const auto& kv : root) {
    static const std::set<std::string> kSections = {"store", "dds", "workers", "limits", "log",
                                                    "embedding_spaces"};
    const auto key = kv.first.as<std::string>();
    if (!kSections.contains(key)) {
      return Status::InvalidArgument("unknown configuration section '" + key + "'");
    }
  }
  HIMM_RETURN_IF_ERROR(Section(root["store"], "store.")
                           .Field("path", c.store.path)
                           .Field("synchronous", c.store.synchronous)
                           .Field("busy_timeout_ms", c.store.busy_timeout_ms)
                           .Field("write_queue_capacity", c.store.write_queue_capacity)
                           .Field("max_batch", c.store.max_batch)
                           .Field("read_connections", c.store.read_connections)
                           .Finish());
  HIMM_RETURN_IF_ERROR(Section(root["dds"], "dds.")
                           .Field("domain", c.dds.domain)
                           .Field("partition", c.dds.partition)
                           .Field("shm_segment_bytes", c.dds.shm_segment_bytes)
                           .Field("socket_buffer_bytes", c.dds.socket_buffer_bytes)
                           .Field("interfaces", c.dds.interfaces)
                           .Field("initial_peers", c.dds.initial_peers)
                           .Field("shared_memory", c.dds.shared_memory)
                           .Finish());
  HIMM_RETURN_IF_ERROR(Section(root["workers"], "workers.")
                           .Field("threads", c.workers.threads)
                           .Field("queue_capacity", c.workers.queue_capacity)
                           .Field("drain_timeout_ms", c.workers.drain_timeout_ms)
                           .Finish());
  HIMM_RETURN_IF_ERROR(Section(root["limits"], "limits.")
                           .Field("max_observation_bytes", c.limits.max_observation_bytes)
                           .Field("max_regions", c.limits.max_regions)
                           .Field("max_text_bytes", c.limits.max_text_bytes)
                           .Field("max_trajectory_points", c.limits.max_trajectory_points)
                           .Field("quaternion_tolerance", c.limits.quaternion_tolerance)
                           .Field("max_id_bytes", c.limits.max_id_bytes)
                           .Finish());
  HIMM_RETURN_IF_ERROR(Section(root["log"], "log.")
                           .Field("level", c.log.level)
                           .Field("format", c.log.format)
                           .Finish());
  if (const YAML::Node spaces = root["embedding_spaces"]) {
    if (!spaces.IsSequence()) {
      return Status::InvalidArgument("embedding_spaces must be a list of {name, dimension}");
    }
    c.embedding_spaces.clear();
    for (size_t i = 0; i < spaces.size(); ++i) {
      EmbeddingSpace s;
      HIMM_RETURN_IF_ERROR(Section(spaces[i], "embedding_spaces[" + std::to_string(i) + "].")
                               .Field("name", s.name)
                               .Field("dimension", s.dimension)
                               .Field("provider", s.provider)
                               .Finish());
      if (s.name.empty() || s.dimension == 0) {
        return Status::InvalidArgument("embedding_spaces[" + std::to_string(i) +
                                       "] needs a name and a positive dimension");
      }
      c.embedding_spaces.push_back(std::move(s));
    }
  }
  return Status::Ok();
}

Status Check(const ServerConfig& c) {
  if (c.store.synchronous != "full" && c.store.synchronous != "normal") {
    return Status::InvalidArgument("store.synchronous must be full or normal");
  }
  if (c.workers.threads == 0) return Status::InvalidArgument("workers.threads must be >= 1");
  if (c.workers.queue_capacity == 0) {
    return Status::InvalidArgument("workers.queue_capacity must be >= 1");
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

Result<ServerConfig> ParseConfig(const std::string& yaml_text, ServerConfig base) {
  try {
    HIMM_RETURN_IF_ERROR(ParseInto(YAML::Load(yaml_text), base));
  } catch (const YAML::Exception& e) {
    return Status::InvalidArgument(std::string("configuration is not valid YAML: ") + e.what());
  }
  HIMM_RETURN_IF_ERROR(Check(base));
  return base;
}

Result<ServerConfig> LoadConfigFile(const std::string& path, ServerConfig base) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot read configuration file " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  auto parsed = ParseConfig(ss.str(), std::move(base));
  if (!parsed.ok()) return parsed.status().WithContext(path);
  return parsed;
}

Status ApplyOverride(ServerConfig& config, const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    return Status::InvalidArgument("override '" + assignment +
                                   "' is not section.field=value (or section=value)");
  }
  const std::string key = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  const auto dot = key.find('.');
  const std::string yaml = dot == std::string::npos
                               ? key + ": " + value + "\n"
                               : key.substr(0, dot) + ":\n  " + key.substr(dot + 1) + ": " +
                                     value + "\n";
  HIMM_ASSIGN_OR_RETURN(config, ParseConfig(yaml, config));
  return Status::Ok();
}

std::string ToYaml(const ServerConfig& c) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "store" << YAML::Value << YAML::BeginMap
      << YAML::Key << "path" << YAML::Value << c.store.path
      << YAML::Key << "synchronous" << YAML::Value << c.store.synchronous
      << YAML::Key << "busy_timeout_ms" << YAML::Value << c.store.busy_timeout_ms
      << YAML::Key << "write_queue_capacity" << YAML::Value << c.store.write_queue_capacity
      << YAML::Key << "max_batch" << YAML::Value << c.store.max_batch
      << YAML::Key << "read_connections" << YAML::Value << c.store.read_connections
      << YAML::EndMap;
  out << YAML::Key << "dds" << YAML::Value << YAML::BeginMap
      << YAML::Key << "domain" << YAML::Value << c.dds.domain
      << YAML::Key << "partition" << YAML::Value << c.dds.partition
      << YAML::Key << "shm_segment_bytes" << YAML::Value << c.dds.shm_segment_bytes
      << YAML::Key << "socket_buffer_bytes" << YAML::Value << c.dds.socket_buffer_bytes
      << YAML::Key << "interfaces" << YAML::Value << YAML::Flow << c.dds.interfaces
      << YAML::Key << "initial_peers" << YAML::Value << YAML::Flow << c.dds.initial_peers
      << YAML::Key << "shared_memory" << YAML::Value << c.dds.shared_memory
      << YAML::EndMap;
  out << YAML::Key << "workers" << YAML::Value << YAML::BeginMap
      << YAML::Key << "threads" << YAML::Value << c.workers.threads
      << YAML::Key << "queue_capacity" << YAML::Value << c.workers.queue_capacity
      << YAML::Key << "drain_timeout_ms" << YAML::Value << c.workers.drain_timeout_ms
      << YAML::EndMap;
  out << YAML::Key << "limits" << YAML::Value << YAML::BeginMap
      << YAML::Key << "max_observation_bytes" << YAML::Value << c.limits.max_observation_bytes
      << YAML::Key << "max_regions" << YAML::Value << c.limits.max_regions
      << YAML::Key << "max_text_bytes" << YAML::Value << c.limits.max_text_bytes
      << YAML::Key << "max_trajectory_points" << YAML::Value << c.limits.max_trajectory_points
      << YAML::Key << "quaternion_tolerance" << YAML::Value << c.limits.quaternion_tolerance
      << YAML::Key << "max_id_bytes" << YAML::Value << c.limits.max_id_bytes
      << YAML::EndMap;
  out << YAML::Key << "log" << YAML::Value << YAML::BeginMap
      << YAML::Key << "level" << YAML::Value << c.log.level
      << YAML::Key << "format" << YAML::Value << c.log.format << YAML::EndMap;
  out << YAML::Key << "embedding_spaces" << YAML::Value << YAML::BeginSeq;
  for (const auto& s : c.embedding_spaces) {
    out << YAML::Flow << YAML::BeginMap << YAML::Key << "name" << YAML::Value << s.name
        << YAML::Key << "dimension" << YAML::Value << s.dimension << YAML::Key << "provider"
        << YAML::Value << s.provider << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace himm::server
