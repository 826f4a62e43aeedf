#pragma once

// The durable store: episodes and observations, maps, vectors and regions, rules. On SQLite
// (the embedded default, a file in WAL mode) or on PostgreSQL (a database several himmd
// share). One writer thread groups concurrent writes of every interface into one transaction
// (group commit), readers run on their own connections. A write that returned OK is committed
// with the configured durability (SQLite's synchronous level, PostgreSQL's synchronous_commit).

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "himm/common/clock.h"
#include "himm/common/mutex.h"
#include "himm/common/service_types.h"
#include "himm/common/status.h"
#include "himm/common/types.h"
#include "himm/server/store_types.h"

namespace himm::server {

struct StoreOptions {
  // "sqlite" (one file on this host) or "postgresql" (a database server). Default: "sqlite".
  std::string backend = "sqlite";
  // SQLite: the database file. Default: "himm.db" in the working directory.
  std::string path = "himm.db";
  // PostgreSQL: a libpq connection string ("host=db1,db2 dbname=himm user=himmd
  // target_session_attrs=read-write sslmode=verify-full ..."; docs/scale-out.md). The database
  // must be UTF8. Default: empty (libpq's environment defaults).
  std::string postgresql;
  // SQLite's synchronous level: "full" (an acknowledged write survives power loss) or
  // "normal" (survives a crash of himmd, may lose the last commits on power loss).
  // Default: "full".
  std::string synchronous = "full";
  // How long a connection waits on a lock before failing. Default: 5000 ms.
  int busy_timeout_ms = 5000;
  // Writes queued for the writer thread before further writes are refused. Default: 1024.
  size_t write_queue_capacity = 1024;
  // Most writes committed in one transaction. Default: 128.
  size_t max_batch = 128;
  // Reader connections (one per concurrent read). Default: 4.
  size_t read_connections = 4;
  // Space kept in `<path>.reserve` so that episodes can still be deleted, and space won
  // back, when the disk is full: a delete that fails for want of space releases the
  // reserve and tries again; the reserve is taken again once writes succeed. 0 = none.
  // Default: 32 MiB.
  uint64_t reserve_bytes = 32u << 20;
  // SQLite VFS the database and the reserve are written through (tests inject faults with
  // their own). Default: empty, SQLite's default for the platform.
  std::string vfs;
};

struct StoreStats {
  uint64_t episodes = 0;
  uint64_t open_episodes = 0;
  uint64_t observations = 0;
  uint64_t database_bytes = 0;  // main file plus WAL
  uint32_t schema_version = 0;
  uint32_t write_queue_depth = 0;
  uint32_t write_queue_capacity = 0;
};

// Episodes and their observations. Thread-safe.
class EpisodeStore {
 public:
  virtual ~EpisodeStore() = default;

  // Opens an episode; an empty episode_id gets a fresh one. The same episode again is a
  // duplicate; the same id with other content is ALREADY_EXISTS.
  virtual Result<BeginResult> BeginEpisode(const Episode& episode) = 0;
  // Ends an episode (end_ns 0 = now). Returns true when it had already ended with the same
  // outcome (a duplicate). NOT_FOUND for unknown ids, FAILED_PRECONDITION when it ended with
  // another outcome.
  virtual Result<bool> EndEpisode(const std::string& episode_id, int64_t end_ns,
                                  const Outcome& outcome) = 0;
  // Stores a validated observation. Same (episode, step) and content: duplicate; other
  // content: ALREADY_EXISTS; unknown episode: NOT_FOUND; ended episode: FAILED_PRECONDITION.
  virtual Result<IngestResult> PutObservation(const Observation& obs) = 0;
  // Adds regions to a stored observation after its own (himmd's proposals, their source
  // set), in the next indices; the observation's content digest stays the robot's.
  // NOT_FOUND when the observation is gone (its episode deleted meanwhile).
  virtual Status AddRegions(int64_t observation_id, const std::vector<Region>& regions) = 0;
  // Deletes an episode with its observations, maps and vectors; returns how many
  // observations went. On a full disk the store gives up its reserve for it (StoreOptions).
  virtual Result<uint32_t> DeleteEpisode(const std::string& episode_id) = 0;

  virtual Result<Episode> GetEpisode(const std::string& episode_id) const = 0;
  // Newest first. Listed episodes leave ground_truth_trajectory empty (GetEpisode has it),
  // so that a page stays small.
  virtual Result<EpisodePage> ListEpisodes(const EpisodeFilter& filter) const = 0;
  // `include_images` false leaves rgb, depth and masks empty (their encodings are kept).
  // `at_or_after` returns the first stored step >= `step` instead of exactly `step`.
  virtual Result<StoredObservation> GetObservation(const std::string& episode_id, uint32_t step,
                                                   bool include_images, bool at_or_after) const = 0;
  // The observations with these rowids, in the order asked; ids no longer stored are left out.
  virtual Result<std::vector<StoredObservation>> GetObservations(const std::vector<int64_t>& ids,
                                                                 bool include_images) const = 0;
};

// What a batch of an episode's observations said about its environment's object instances:
// instances it began, regions that were sightings, instances it saw absent. Entries refer to
// instances by their index in `instances` (the environment's, as the tracker holds them).
struct ObjectEvidence {
  std::vector<ObjectInstance>* instances = nullptr;
  std::vector<size_t> created;  // stored by PutMap, which sets their ids
  struct Sighting {
    size_t instance = 0;
    int64_t region_id = 0;
  };
  std::vector<Sighting> sightings;
  struct Absence {
    size_t instance = 0;
    int64_t observation_id = 0;
    bool missed = false;  // the view showed the place and did not detect it (a miss)
  };
  std::vector<Absence> absences;
};

// The episodes' persisted 2D maps and the environments' object instances, and the
// observations both are built from. Thread-safe.
class MapStore {
 public:
  virtual ~MapStore() = default;

  // The persisted map of an episode, or nullopt when none was stored yet. NOT_FOUND for
  // unknown episodes.
  virtual Result<std::optional<StoredMap>> GetMap(const std::string& episode_id) const = 0;
  // Stores the map and, when `objects` is given, in the same transaction the object evidence
  // of the observations it integrated: so the evidence of each observation is stored once,
  // with the map that says it was integrated. Sets the ids of the instances created.
  virtual Status PutMap(const std::string& episode_id, const StoredMap& map,
                        ObjectEvidence* objects) = 0;
  // Up to `limit` observations of the episode with steps above `after_step`, in step order,
  // with their depth images and their regions that have a 3D box.
  virtual Result<std::vector<MapInput>> MapInputs(const std::string& episode_id, int64_t after_step,
                                                  uint32_t limit) const = 0;
  // Whether the episode has an observation at or below `step` with an id above `after_id`:
  // one stored after a map that holds every step up to `step` was built.
  virtual Result<bool> HasLateObservations(const std::string& episode_id, int64_t step,
                                           int64_t after_id) const = 0;
  // The object instances of an environment with what their stored sightings, absences and
  // misses sum to (counts, first and last seen, last seen absent, the box and embedding of
  // the last sighting); instances whose every sighting was deleted are left out. Ordered by
  // id.
  // `label`: only the instances of this category (empty: all). `before_ns` (0: none): only
  // the sightings, absences and misses of observations stamped before it, as memory stood
  // then (a replay); instances not sighted before it are left out.
  virtual Result<std::vector<ObjectInstance>> Objects(const std::string& environment_id,
                                                      const std::string& label,
                                                      int64_t before_ns = 0) const = 0;
  // The instances the regions `region_ids` were sightings of, as Objects() sums them, by
  // region id; regions that are no instance's sighting (yet) are left out.
  virtual Result<std::map<int64_t, ObjectInstance>> ObjectsOfRegions(
      const std::vector<int64_t>& region_ids, int64_t before_ns = 0) const = 0;
  // One instance as Objects() sums it, and its sightings and absences (not its misses)
  // oldest first (ties in storage order). NOT_FOUND for unknown or deleted ids.
  virtual Result<std::pair<ObjectInstance, std::vector<ObjectEvent>>> ObjectHistory(
      int64_t object_id) const = 0;
  // Episodes holding observations that their stored map does not include yet.
  virtual Result<std::vector<std::string>> EpisodesWithStaleMaps() const = 0;
};

// Embedding spaces, the stored vectors (global and region embeddings) and regions.
// Thread-safe.
class VectorStore {
 public:
  virtual ~VectorStore() = default;

  // Records the embedding spaces the server accepts. A space already stored with another
  // dimension fails with FAILED_PRECONDITION (its vectors would no longer fit).
  virtual Status RegisterSpaces(const std::vector<EmbeddingSpace>& spaces) = 0;
  // Dimension of a registered space, or nullopt.
  virtual std::optional<uint32_t> SpaceDimension(std::string_view space) const = 0;
  virtual std::vector<EmbeddingSpace> Spaces() const = 0;

  // Up to `limit` vectors of `kind` with ids above `after_id`, in id order, tagged with their
  // episode's environment and id and their observation's stamp. Ids are rowids: after a
  // deletion SQLite may hand out a deleted id again, so a reader that tails this must step
  // back to the largest id it still holds when rows are deleted.
  virtual Result<std::vector<VectorRow>> VectorsAfter(VectorKind kind, int64_t after_id,
                                                      uint32_t limit) const = 0;
  // The regions with these ids, in the order asked; ids no longer stored are left out.
  virtual Result<std::vector<RegionRecord>> GetRegions(const std::vector<int64_t>& ids) const = 0;
  // The stored float32 values of the vectors of `kind` with these ids (the rows' ids, as
  // VectorsAfter gives them), in the order asked; an id no longer stored gets no values.
  virtual Result<std::vector<std::vector<float>>> VectorValues(
      VectorKind kind, const std::vector<int64_t>& ids) const = 0;
};

// Semantic memory: rules with their sources, and the record of each episode's extraction.
// Thread-safe.
class RuleStore {
 public:
  virtual ~RuleStore() = default;

  // Rules with their sources, filtered by category and key (empty = any).
  virtual Result<std::vector<Rule>> ListRules(const std::string& category,
                                              const std::string& key) const = 0;
  virtual Result<Rule> GetRule(const std::string& rule_id) const = 0;
  // How the episode's rules were extracted, or nullopt when they were not yet.
  virtual Result<std::optional<ExtractionRecord>> GetExtraction(
      const std::string& episode_id) const = 0;
  // One transaction: the new rules inserted (a rule id already stored is merged instead),
  // merged sources added (support + 1), and, when `record` is given, the extraction recorded
  // so the episode is not extracted again.
  virtual Status ApplyRules(const std::vector<RuleWrite>& writes,
                            const std::optional<ExtractionRecord>& record) = 0;
  // Returns false for an unknown rule.
  virtual Result<bool> DeleteRule(const std::string& rule_id) = 0;
  // Counts one retrieval of each rule.
  virtual Status CountRetrievals(const std::vector<std::string>& rule_ids) = 0;
};

class Database;
class Connection;

// The store: one SQLite database, its four interfaces sharing the one writer, and the
// database-wide operations. Thread-safe: every method may be called from any thread.
class Store {
 public:
  // Opens or creates the database, takes the exclusive lock file `<path>.lock` (fails with
  // FAILED_PRECONDITION when another process holds it), applies pending migrations and
  // starts the writer thread.
  static Result<std::unique_ptr<Store>> Open(const StoreOptions& options,
                                             const Clock& clock = SystemClock());
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  EpisodeStore& episodes() { return *episodes_; }
  const EpisodeStore& episodes() const { return *episodes_; }
  MapStore& maps() { return *maps_; }
  const MapStore& maps() const { return *maps_; }
  VectorStore& vectors() { return *vectors_; }
  const VectorStore& vectors() const { return *vectors_; }
  RuleStore& rules() { return *rules_; }
  const RuleStore& rules() const { return *rules_; }

  // Never waits for a reader connection: the episode totals are kept by triggers in the
  // writes' own transactions and read by the writer after each commit, before the writes are
  // acknowledged (an acknowledged write is always counted).
  Result<StoreStats> Stats() const;
  // Runs PRAGMA integrity_check and checks the stored text (every TEXT value UTF-8 without
  // NUL, every rule body and step log parsing): "ok" or the problems found.
  Result<std::string> IntegrityCheck() const;
  // Online backup: a consistent copy of the database as of one moment, made with SQLite's
  // backup API from a reader connection while writes go on, into `path` (absolute, ending
  // in .db, not existing: INVALID_ARGUMENT, ALREADY_EXISTS; its directory must exist:
  // NOT_FOUND). Written to `path`.partial, checked (integrity_check, counts) from a
  // connection of its own, made one self-contained file (no WAL), synced and renamed into
  // place, so a file at `path` is always a whole backup. DATA_LOSS when the check fails.
  Result<BackupResult> Backup(const std::string& path) const;

  // Stops accepting writes, commits everything queued, checkpoints the WAL into the main
  // file and closes. Idempotent; reads and writes afterwards fail with UNAVAILABLE.
  Status Close();

 private:
  explicit Store(std::unique_ptr<Database> db);
  struct EpisodeTotals {
    uint64_t episodes = 0, open_episodes = 0, observations = 0;
  };
  // Reads episode_totals on `c` into totals_.
  Status ReadTotals(Connection& c);

  mutable Mutex totals_mu_;
  EpisodeTotals totals_ HIMM_GUARDED_BY(totals_mu_);  // as of the last commit
  std::unique_ptr<Database> db_;
  std::unique_ptr<EpisodeStore> episodes_;
  std::unique_ptr<MapStore> maps_;
  std::unique_ptr<VectorStore> vectors_;
  std::unique_ptr<RuleStore> rules_;
};

}  // namespace himm::server
