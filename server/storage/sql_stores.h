#pragma once

// The store's interfaces over one Database (private to himm_store), written once in the SQL
// both backends run: each class reads on the database's reader pool and writes through its
// one writer. Thread-safe.

#include "database.h"
#include "himm/common/mutex.h"
#include "himm/server/store.h"

namespace himm::server {

class SqlEpisodes final : public EpisodeStore {
 public:
  explicit SqlEpisodes(Database& db) : db_(db) {}
  Result<BeginResult> BeginEpisode(const Episode& episode) override;
  Result<bool> EndEpisode(const std::string& episode_id, int64_t end_ns,
                          const Outcome& outcome) override;
  Result<IngestResult> PutObservation(const Observation& obs) override;
  Status AddRegions(int64_t observation_id, const std::vector<Region>& regions) override;
  Result<uint32_t> DeleteEpisode(const std::string& episode_id) override;
  Result<Episode> GetEpisode(const std::string& episode_id) const override;
  Result<EpisodePage> ListEpisodes(const EpisodeFilter& filter) const override;
  Result<StoredObservation> GetObservation(const std::string& episode_id, uint32_t step,
                                           bool include_images, bool at_or_after) const override;
  Result<std::vector<StoredObservation>> GetObservations(const std::vector<int64_t>& ids,
                                                         bool include_images) const override;

 private:
  Database& db_;
};

class SqlMaps final : public MapStore {
 public:
  explicit SqlMaps(Database& db) : db_(db) {}
  Result<std::optional<StoredMap>> GetMap(const std::string& episode_id) const override;
  Status PutMap(const std::string& episode_id, const StoredMap& map,
                ObjectEvidence* objects) override;
  Result<std::vector<ObjectInstance>> Objects(const std::string& environment_id,
                                              const std::string& label,
                                              int64_t before_ns) const override;
  Result<std::map<int64_t, ObjectInstance>> ObjectsOfRegions(const std::vector<int64_t>& region_ids,
                                                             int64_t before_ns) const override;
  Result<std::pair<ObjectInstance, std::vector<ObjectEvent>>> ObjectHistory(
      int64_t object_id) const override;
  Result<std::vector<MapInput>> MapInputs(const std::string& episode_id, int64_t after_step,
                                          uint32_t limit) const override;
  Result<bool> HasLateObservations(const std::string& episode_id, int64_t step,
                                   int64_t after_id) const override;
  Result<std::vector<std::string>> EpisodesWithStaleMaps() const override;

 private:
  Database& db_;
};

class SqlVectors final : public VectorStore {
 public:
  explicit SqlVectors(Database& db) : db_(db) {}
  // Reads the registered spaces into the cache SpaceDimension and Spaces answer from.
  Status LoadSpaces();
  Status RegisterSpaces(const std::vector<EmbeddingSpace>& spaces) override;
  std::optional<uint32_t> SpaceDimension(std::string_view space) const override;
  std::vector<EmbeddingSpace> Spaces() const override;
  Result<std::vector<VectorRow>> VectorsAfter(VectorKind kind, int64_t after_id,
                                              uint32_t limit) const override;
  Result<std::vector<RegionRecord>> GetRegions(const std::vector<int64_t>& ids) const override;
  Result<std::vector<std::vector<float>>> VectorValues(
      VectorKind kind, const std::vector<int64_t>& ids) const override;

 private:
  Database& db_;
  mutable Mutex spaces_mu_;
  std::vector<EmbeddingSpace> spaces_ HIMM_GUARDED_BY(spaces_mu_);
};

class SqlRules final : public RuleStore {
 public:
  explicit SqlRules(Database& db) : db_(db) {}
  Result<std::vector<Rule>> ListRules(const std::string& category,
                                      const std::string& key) const override;
  Result<Rule> GetRule(const std::string& rule_id) const override;
  Result<std::optional<ExtractionRecord>> GetExtraction(
      const std::string& episode_id) const override;
  Status ApplyRules(const std::vector<RuleWrite>& writes,
                    const std::optional<ExtractionRecord>& record) override;
  Result<bool> DeleteRule(const std::string& rule_id) override;
  Status CountRetrievals(const std::vector<std::string>& rule_ids) override;

 private:
  Database& db_;
};

}  // namespace himm::server
