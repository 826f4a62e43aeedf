#include "himm/server/core.h"

#include "himm/server/remote_reasoner.h"

namespace himm::server {

Result<std::unique_ptr<Core>> Core::Start(ServerConfig config) {
  if (config.index.snapshot_dir.empty()) config.index.snapshot_dir = config.store.path + ".index";
  auto core = std::unique_ptr<Core>(new Core(std::move(config)));
  const ServerConfig& c = core->config_;
  HIMM_ASSIGN_OR_RETURN(core->store_, Store::Open(c.store));
  HIMM_RETURN_IF_ERROR(core->store_->vectors().RegisterSpaces(c.embedding_spaces));
  HIMM_ASSIGN_OR_RETURN(core->embedders_,
                        SpaceEmbedders::Create(c.embedding_spaces, c.embedding_endpoints));
  core->mapper_ = std::make_unique<Mapper>(core->store_->maps(), c.maps);
  HIMM_RETURN_IF_ERROR(core->mapper_->Start());
  core->index_ =
      std::make_unique<SemanticIndex>(core->store_->vectors(), c.index, c.embedding_spaces);
  HIMM_RETURN_IF_ERROR(core->index_->Start());
  std::unique_ptr<Reasoner> remote;
  const ReasonerRoutes& routes = c.reasoner;
  for (const std::string* route : {&routes.decompose, &routes.verify_place, &routes.decide_explore,
                                   &routes.choose_frontiers, &routes.extract_rules}) {
    if (*route == "remote" && !remote) {
      HIMM_ASSIGN_OR_RETURN(remote, MakeRemoteReasoner(c.chat));
    }
  }
  core->reasoner_ = MakeRoutedReasoner(MakeBuiltinReasoner(c.episodic), std::move(remote), routes);
  if (c.regions.propose == "remote") {
    HIMM_ASSIGN_OR_RETURN(core->proposer_, RegionProposer::Make(c.chat, c.regions, c.limits));
  }
  ServiceParts parts;
  parts.proposer = core->proposer_.get();
  parts.reasoner = core->reasoner_.get();
  parts.mapper = core->mapper_.get();
  parts.index = core->index_.get();
  parts.embedders = core->embedders_.get();
  core->service_ = std::make_unique<MemoryService>(*core->store_, c.limits, parts, c.semantic);
  return core;
}

Core::~Core() { (void)Stop(); }

Status Core::Stop() {
  if (stopped_) return Status::Ok();
  stopped_ = true;
  if (proposer_) proposer_->Stop();  // its sink writes to the store
  if (mapper_) mapper_->Stop();
  if (index_) index_->Stop();
  return store_ ? store_->Close() : Status::Ok();
}

}  // namespace himm::server
