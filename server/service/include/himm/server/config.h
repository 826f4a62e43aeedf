#pragma once

// himmd configuration. Every field has an in-class default; the YAML file mirrors these
// structs one to one (deploy/himmd.example.yaml lists them all), and every field can be
// overridden on the command line with --set section.field=value.

#include <map>
#include <string>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/common/validation.h"
#include "himm/server/mapper.h"
#include "himm/server/memory_service.h"
#include "himm/server/reasoner.h"
#include "himm/server/region_proposer.h"
#include "himm/server/remote_reasoner.h"
#include "himm/server/semantic_index.h"
#include "himm/server/space_embedders.h"
#include "himm/server/store.h"
#include "himm/wire/dds_options.h"

namespace himm::server {

struct WorkerOptions {
  // Threads that execute requests. Default: 4.
  size_t threads = 4;
  // Requests waiting for a thread before new ones are answered RESOURCE_EXHAUSTED ("busy").
  // Default: 256.
  size_t queue_capacity = 256;
  // On shutdown, how long queued requests may take to finish. Default: 10000 ms.
  int drain_timeout_ms = 10000;
};

struct LogOptions {
  // trace | debug | info | warn | error. Default: info.
  std::string level = "info";
  // text (logfmt key=value lines) or json (one object per line). Default: text.
  std::string format = "text";
};

struct ServerConfig {
  StoreOptions store;
  MapperOptions maps;
  SemanticOptions semantic;
  IndexOptions index;
  // The built-in reasoner's rules and thresholds (section "episodic").
  BuiltinReasonerOptions episodic;
  // Which reasoner takes each decision, and the chat endpoint of the remote one (section
  // "reasoner").
  ReasonerRoutes reasoner;
  ChatEndpoint chat;
  RegionProposalOptions regions;
  wire::DdsOptions dds;
  wire::ViewOptions views;
  WorkerOptions workers;
  ValidationLimits limits;
  LogOptions log;
  // Embedding spaces the server accepts vectors in. Default: the built-in himm-image-v1 and
  // himm-text-v1 (256 each), clip-vit-b32 (512) and minilm-l6-v2 (384).
  std::vector<EmbeddingSpace> embedding_spaces = {
      {"himm-image-v1", 256, "builtin"},
      {"himm-text-v1", 256, "builtin"},
      {"clip-vit-b32", 512, "client"},
      {"minilm-l6-v2", 384, "client"},
  };
  // OpenAI-compatible /v1/embeddings endpoints that spaces name as their provider. Default:
  // none (everything offline).
  std::vector<NamedEndpoint> embedding_endpoints;
};

// Where each value of a configuration came from, by "section.field" (and
// "embedding_spaces", "embedding_endpoints"): "environment ROS_DOMAIN_ID", "file PATH",
// "flag --set KEY", "flag --domain", ...; a key not listed has its default.
using ConfigSources = std::map<std::string, std::string>;

// The keys the ROS 2 environment decides for this process: dds.domain (ROS_DOMAIN_ID),
// dds.discovery_servers (ROS_DISCOVERY_SERVER) and security.enable, .keystore, .enclave,
// .strategy (ROS_SECURITY_*), each set and non-empty. (ServerConfig's defaults read them.)
// INVALID_ARGUMENT for a ROS_DOMAIN_ID outside 0..232 or a ROS_SECURITY_ENABLE other than
// true and false, which would otherwise pass as the default silently.
Result<ConfigSources> EnvironmentSources();
// "default", or the source `sources` names for `key`.
std::string SourceOf(const ConfigSources& sources, const std::string& key);

// Parses YAML text over `base`: a file sets only the keys it writes. Unknown keys and wrong
// types fail with INVALID_ARGUMENT naming the key, so typos do not pass silently. The keys
// read are noted in `sources` as `source`.
Result<ServerConfig> ParseConfig(const std::string& yaml_text, ServerConfig base = {},
                                 ConfigSources* sources = nullptr,
                                 const std::string& source = "file");
Result<ServerConfig> LoadConfigFile(const std::string& path, ServerConfig base = {},
                                    ConfigSources* sources = nullptr);
// Applies one "section.field=value" override (value in YAML syntax).
Status ApplyOverride(ServerConfig& config, const std::string& assignment,
                     ConfigSources* sources = nullptr);
// The effective configuration as YAML, as himmd --print-config shows it; with `sources`,
// each value carries a comment naming where it came from.
std::string ToYaml(const ServerConfig& config, const ConfigSources* sources = nullptr);

}  // namespace himm::server
