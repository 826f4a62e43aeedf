#pragma once

// himmd configuration. Every field has an in-class default; the YAML file mirrors these
// structs one to one (deploy/himmd.example.yaml lists them all), and every field can be
// overridden on the command line with --set section.field=value.

#include <string>
#include <vector>

#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/common/validation.h"
#include "himm/server/mapper.h"
#include "himm/server/memory_service.h"
#include "himm/server/reasoner.h"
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
  wire::DdsOptions dds;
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

// Parses YAML text over the defaults. Unknown keys and wrong types fail with
// INVALID_ARGUMENT naming the key, so typos do not pass silently.
Result<ServerConfig> ParseConfig(const std::string& yaml_text, ServerConfig base = {});
Result<ServerConfig> LoadConfigFile(const std::string& path, ServerConfig base = {});
// Applies one "section.field=value" override (value in YAML syntax).
Status ApplyOverride(ServerConfig& config, const std::string& assignment);
// The effective configuration as YAML, as himmd --print-config shows it.
std::string ToYaml(const ServerConfig& config);

}  // namespace himm::server
