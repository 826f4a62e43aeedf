#pragma once

// Everything himmd runs besides its DDS edge, built from one configuration: the store, the
// mapper, the text embedders, the semantic index and the memory service over them. Started
// in dependency order, stopped in reverse. himmd, the in-process benchmarks and tests use
// this, so they all run the same server.

#include <memory>

#include "himm/common/status.h"
#include "himm/server/config.h"
#include "himm/server/mapper.h"
#include "himm/server/memory_service.h"
#include "himm/server/reasoner.h"
#include "himm/server/semantic_index.h"
#include "himm/server/space_embedders.h"
#include "himm/server/store.h"

namespace himm::server {

class Core {
 public:
  // Opens the store, registers the spaces, starts the mapper and loads the index. An empty
  // index.snapshot_dir becomes "<store.path>.index".
  static Result<std::unique_ptr<Core>> Start(ServerConfig config);
  ~Core();

  MemoryService& service() { return *service_; }
  Store& store() { return *store_; }
  SemanticIndex& index() { return *index_; }
  const ServerConfig& config() const { return config_; }

  // Stops the mapper and the index (writing its snapshots) and closes the store. Idempotent.
  Status Stop();

 private:
  explicit Core(ServerConfig config) : config_(std::move(config)) {}

  ServerConfig config_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<Mapper> mapper_;
  std::unique_ptr<SpaceEmbedders> embedders_;
  std::unique_ptr<SemanticIndex> index_;
  std::unique_ptr<Reasoner> reasoner_;
  std::unique_ptr<RegionProposer> proposer_;
  std::unique_ptr<MemoryService> service_;
  bool stopped_ = false;
};

}  // namespace himm::server
