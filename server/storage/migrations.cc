#include "migrations.h"

#include "text_repair.h"

#include <string>

namespace himm::server {

namespace {

const std::vector<Migration>& SqliteMigrations() {
  static const std::vector<Migration> kMigrations = {
      {1, "episodes, observations, images, regions, embeddings", R"sql(
CREATE TABLE embedding_spaces (
  name      TEXT PRIMARY KEY,
  dimension INTEGER NOT NULL CHECK (dimension > 0),
  provider  TEXT NOT NULL DEFAULT ''
);
CREATE TABLE episodes (
  id                INTEGER PRIMARY KEY,
  uid               TEXT NOT NULL UNIQUE,
  environment_id    TEXT NOT NULL,
  robot_id          TEXT NOT NULL,
  task_kind         TEXT NOT NULL,
  instruction       TEXT NOT NULL,
  split             TEXT NOT NULL,
  start_ns          INTEGER NOT NULL,
  end_ns            INTEGER NOT NULL DEFAULT 0,
  success           INTEGER NOT NULL DEFAULT 0,
  answer            TEXT NOT NULL DEFAULT '',
  path_length       REAL NOT NULL DEFAULT 0,
  outcome_digest    INTEGER NOT NULL DEFAULT 0,
  ground_truth_answer TEXT NOT NULL DEFAULT '',
  ground_truth_trajectory BLOB,           -- himm.proto.Trajectory
  observation_count INTEGER NOT NULL DEFAULT 0,
  digest            INTEGER NOT NULL
);
CREATE INDEX episodes_by_start ON episodes (start_ns DESC, id DESC);
CREATE INDEX episodes_by_environment ON episodes (environment_id, start_ns DESC);
CREATE INDEX episodes_by_robot ON episodes (robot_id, start_ns DESC);
CREATE TABLE observations (
  id              INTEGER PRIMARY KEY,
  episode_id      INTEGER NOT NULL REFERENCES episodes (id) ON DELETE CASCADE,
  step            INTEGER NOT NULL,
  stamp_ns        INTEGER NOT NULL,
  px REAL NOT NULL, py REAL NOT NULL, pz REAL NOT NULL,
  qx REAL NOT NULL, qy REAL NOT NULL, qz REAL NOT NULL, qw REAL NOT NULL,
  width INTEGER NOT NULL, height INTEGER NOT NULL,
  fx REAL NOT NULL, fy REAL NOT NULL, cx REAL NOT NULL, cy REAL NOT NULL,
  cognitive_state TEXT NOT NULL,
  log             BLOB,                   -- himm.proto.StepLog
  digest          INTEGER NOT NULL,
  UNIQUE (episode_id, step)
);
CREATE TABLE observation_images (
  observation_id INTEGER PRIMARY KEY REFERENCES observations (id) ON DELETE CASCADE,
  rgb_encoding   TEXT NOT NULL,
  rgb            BLOB NOT NULL,
  depth_encoding TEXT NOT NULL,
  depth          BLOB
);
CREATE TABLE global_embeddings (
  observation_id INTEGER PRIMARY KEY REFERENCES observations (id) ON DELETE CASCADE,
  space          TEXT NOT NULL REFERENCES embedding_spaces (name),
  vector         BLOB NOT NULL            -- float32, little endian
);
CREATE INDEX global_embeddings_by_space ON global_embeddings (space);
CREATE TABLE regions (
  id              INTEGER PRIMARY KEY,
  observation_id  INTEGER NOT NULL REFERENCES observations (id) ON DELETE CASCADE,
  idx             INTEGER NOT NULL,
  label           TEXT NOT NULL,
  score           REAL NOT NULL,
  bx REAL NOT NULL, by REAL NOT NULL, bw REAL NOT NULL, bh REAL NOT NULL,
  mask            BLOB,                   -- 8-bit PNG
  has_box_3d      INTEGER NOT NULL,
  min_x REAL, min_y REAL, min_z REAL, max_x REAL, max_y REAL, max_z REAL,
  embedding_space TEXT REFERENCES embedding_spaces (name),
  embedding       BLOB,                   -- float32, little endian
  UNIQUE (observation_id, idx)
);
CREATE INDEX regions_by_space ON regions (embedding_space);
)sql"},
      {2, "occupancy exploration maps", R"sql(
CREATE TABLE maps (
  episode_id          INTEGER PRIMARY KEY REFERENCES episodes (id) ON DELETE CASCADE,
  state               BLOB NOT NULL,      -- himm.proto.OccupancyMapState
  last_observation_id INTEGER NOT NULL,   -- every observation up to this rowid is in it
  observations        INTEGER NOT NULL,
  updated_ns          INTEGER NOT NULL
);
)sql"},
      {3, "task categories and semantic-memory rules", R"sql(
ALTER TABLE episodes ADD COLUMN category TEXT NOT NULL DEFAULT '';
CREATE TABLE rules (
  id         INTEGER PRIMARY KEY,
  uid        TEXT NOT NULL UNIQUE,
  key        TEXT NOT NULL,             -- the variable or function of P it is keyed to
  form       TEXT NOT NULL,             -- if_then | situation_suggestion | problem_solution
  body       BLOB NOT NULL,             -- himm.proto.RuleBody
  category   TEXT NOT NULL,
  question   TEXT NOT NULL,
  space      TEXT NOT NULL REFERENCES embedding_spaces (name),
  embedding  BLOB NOT NULL,             -- float32: the question's embedding
  support    INTEGER NOT NULL DEFAULT 1,  -- episodes it was extracted from (merged)
  retrieved  INTEGER NOT NULL DEFAULT 0,
  created_ns INTEGER NOT NULL,
  updated_ns INTEGER NOT NULL
);
CREATE INDEX rules_by_category ON rules (category);
CREATE TABLE rule_sources (
  rule_id     INTEGER NOT NULL REFERENCES rules (id) ON DELETE CASCADE,
  episode_uid TEXT NOT NULL,
  steps       BLOB,                     -- himm.proto.DeviationSteps
  PRIMARY KEY (rule_id, episode_uid)
);
CREATE TABLE rule_extractions (
  episode_uid  TEXT PRIMARY KEY REFERENCES episodes (uid) ON DELETE CASCADE,
  extracted_ns INTEGER NOT NULL,
  extractor    TEXT NOT NULL,
  threshold    REAL NOT NULL,
  outcome      TEXT NOT NULL,           -- in_range | fewer | nearest
  deviations   BLOB,                    -- himm.proto.DeviationSteps
  pseudocode   TEXT NOT NULL,           -- P the episode's rules are keyed to
  rules_added  INTEGER NOT NULL,
  rules_merged INTEGER NOT NULL
);
)sql"},
      // ServerStatus reads these instead of aggregating every episode: kept by triggers in
      // the writes' own transactions, so they always agree with the rows.
      {4, "episode totals kept by triggers", R"sql(
CREATE TABLE episode_totals (
  id            INTEGER PRIMARY KEY CHECK (id = 1),
  episodes      INTEGER NOT NULL,
  open_episodes INTEGER NOT NULL,
  observations  INTEGER NOT NULL
);
INSERT INTO episode_totals
  SELECT 1, COUNT(*), COALESCE(SUM(end_ns = 0), 0), COALESCE(SUM(observation_count), 0)
  FROM episodes;
CREATE TRIGGER episode_totals_insert AFTER INSERT ON episodes BEGIN
  UPDATE episode_totals SET episodes = episodes + 1,
    open_episodes = open_episodes + (NEW.end_ns = 0),
    observations = observations + NEW.observation_count WHERE id = 1;
END;
CREATE TRIGGER episode_totals_delete AFTER DELETE ON episodes BEGIN
  UPDATE episode_totals SET episodes = episodes - 1,
    open_episodes = open_episodes - (OLD.end_ns = 0),
    observations = observations - OLD.observation_count WHERE id = 1;
END;
CREATE TRIGGER episode_totals_update AFTER UPDATE OF end_ns, observation_count ON episodes BEGIN
  UPDATE episode_totals SET
    open_episodes = open_episodes + (NEW.end_ns = 0) - (OLD.end_ns = 0),
    observations = observations + NEW.observation_count - OLD.observation_count WHERE id = 1;
END;
)sql"},
      // Object instances are derived from the regions, as maps from the observations: an
      // instance's sightings are its regions and its absences the observations that showed
      // its place empty; counts, times and the last box are summed from those rows, so a
      // deleted episode takes its evidence with it.
      {5, "object instances, their sightings and absences", R"sql(
CREATE TABLE objects (
  id             INTEGER PRIMARY KEY,
  environment_id TEXT NOT NULL,
  label          TEXT NOT NULL,           -- the category
  attributes     TEXT NOT NULL,           -- sorted, space separated
  created_ns     INTEGER NOT NULL
);
CREATE INDEX objects_by_environment ON objects (environment_id, label);
CREATE TABLE object_sightings (
  object_id INTEGER NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
  region_id INTEGER NOT NULL REFERENCES regions (id) ON DELETE CASCADE,
  PRIMARY KEY (object_id, region_id)
) WITHOUT ROWID;
CREATE INDEX object_sightings_by_region ON object_sightings (region_id);
CREATE TABLE object_absences (
  object_id      INTEGER NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
  observation_id INTEGER NOT NULL REFERENCES observations (id) ON DELETE CASCADE,
  PRIMARY KEY (object_id, observation_id)
) WITHOUT ROWID;
CREATE INDEX object_absences_by_observation ON object_absences (observation_id);
)sql"},
      // A view that showed an instance's place as it was without detecting it (a miss) is a
      // row of object_absences too: one view of one instance is an absence or a miss, never
      // both. Databases of version 5 have no misses; their instances gain them from the next
      // views.
      {6, "misses: views that showed an object's place and did not detect it", R"sql(
ALTER TABLE object_absences ADD COLUMN missed INTEGER NOT NULL DEFAULT 0;
)sql"},
      // An outcome's success is what the task's judge decided: 1 yes, 0 no, -1 unknown; what
      // the robot reported (it stopped, it answered) is reported_done. Before version 7 the
      // success column held the robot's report, so every stored outcome becomes a report
      // with success unknown.
      {7, "outcomes: judged success apart from the robot's report", R"sql(
ALTER TABLE episodes ADD COLUMN reported_done INTEGER NOT NULL DEFAULT 0;
UPDATE episodes SET reported_done = success, success = -1;
)sql"},
      // Maps integrate observations in step order, whatever order they arrive in: a map holds
      // the observations with step <= last_step and id <= last_observation_id. Maps of
      // version 7 were built in arrival order: they are rebuilt when next loaded (their
      // observations' object evidence is kept, not counted again).
      {8, "maps: observations integrated in step order", R"sql(
ALTER TABLE maps ADD COLUMN last_step INTEGER NOT NULL DEFAULT -1;
ALTER TABLE maps ADD COLUMN step_ordered INTEGER NOT NULL DEFAULT 1;
UPDATE maps SET step_ordered = 0, last_step = COALESCE((SELECT MAX(o.step) FROM observations o
  WHERE o.episode_id = maps.episode_id AND o.id <= maps.last_observation_id), -1);
)sql"},
      // Text is UTF-8 without NUL: the edge refuses anything else from now on, and what a
      // store of version 8 holds otherwise (a rule imported with the bytes ff fe, which no
      // read could parse) is mended, each bad part replaced by U+FFFD and logged.
      {9, "text: every stored text UTF-8", "", RepairStoredText},
      // Regions himmd proposes for observations that came without any (a vision-language
      // model's, docs/ros2.md) are stored beside the robot's, marked by their source.
      {10, "regions: who found each", R"sql(
ALTER TABLE regions ADD COLUMN source TEXT NOT NULL DEFAULT '';
)sql"},
  };
  return kMigrations;
}

// PostgreSQL's schema: SQLite's version 10 in PostgreSQL's types (BIGINT for INTEGER, DOUBLE
// PRECISION for REAL, BYTEA for BLOB, identity columns for rowids). Flags stay 0/1 integers
// and the totals are rows summed, one per writer slot (himm.totals_slot, set by each writer
// connection), so that several himmd writing at once do not queue on one row.
const std::vector<Migration>& PostgresMigrations() {
  static const std::vector<Migration> kMigrations = {
      {10, "the schema of SQLite's version 10", R"sql(
CREATE TABLE embedding_spaces (
  name      TEXT PRIMARY KEY,
  dimension BIGINT NOT NULL CHECK (dimension > 0),
  provider  TEXT NOT NULL DEFAULT ''
);
CREATE TABLE episodes (
  id                BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  uid               TEXT NOT NULL UNIQUE,
  environment_id    TEXT NOT NULL,
  robot_id          TEXT NOT NULL,
  task_kind         TEXT NOT NULL,
  instruction       TEXT NOT NULL,
  split             TEXT NOT NULL,
  start_ns          BIGINT NOT NULL,
  end_ns            BIGINT NOT NULL DEFAULT 0,
  success           BIGINT NOT NULL DEFAULT 0,
  answer            TEXT NOT NULL DEFAULT '',
  path_length       DOUBLE PRECISION NOT NULL DEFAULT 0,
  outcome_digest    BIGINT NOT NULL DEFAULT 0,
  ground_truth_answer TEXT NOT NULL DEFAULT '',
  ground_truth_trajectory BYTEA,
  observation_count BIGINT NOT NULL DEFAULT 0,
  digest            BIGINT NOT NULL,
  category          TEXT NOT NULL DEFAULT '',
  reported_done     BIGINT NOT NULL DEFAULT 0
);
CREATE INDEX episodes_by_start ON episodes (start_ns DESC, id DESC);
CREATE INDEX episodes_by_environment ON episodes (environment_id, start_ns DESC);
CREATE INDEX episodes_by_robot ON episodes (robot_id, start_ns DESC);
CREATE TABLE observations (
  id              BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  episode_id      BIGINT NOT NULL REFERENCES episodes (id) ON DELETE CASCADE,
  step            BIGINT NOT NULL,
  stamp_ns        BIGINT NOT NULL,
  px DOUBLE PRECISION NOT NULL, py DOUBLE PRECISION NOT NULL, pz DOUBLE PRECISION NOT NULL,
  qx DOUBLE PRECISION NOT NULL, qy DOUBLE PRECISION NOT NULL, qz DOUBLE PRECISION NOT NULL,
  qw DOUBLE PRECISION NOT NULL,
  width BIGINT NOT NULL, height BIGINT NOT NULL,
  fx DOUBLE PRECISION NOT NULL, fy DOUBLE PRECISION NOT NULL,
  cx DOUBLE PRECISION NOT NULL, cy DOUBLE PRECISION NOT NULL,
  cognitive_state TEXT NOT NULL,
  log             BYTEA,
  digest          BIGINT NOT NULL,
  UNIQUE (episode_id, step)
);
CREATE TABLE observation_images (
  observation_id BIGINT PRIMARY KEY REFERENCES observations (id) ON DELETE CASCADE,
  rgb_encoding   TEXT NOT NULL,
  rgb            BYTEA NOT NULL,
  depth_encoding TEXT NOT NULL,
  depth          BYTEA
);
-- Images are compressed already: stored as they come, out of line, without a second pass
-- of PostgreSQL's compression.
ALTER TABLE observation_images ALTER COLUMN rgb SET STORAGE EXTERNAL;
ALTER TABLE observation_images ALTER COLUMN depth SET STORAGE EXTERNAL;
CREATE TABLE global_embeddings (
  observation_id BIGINT PRIMARY KEY REFERENCES observations (id) ON DELETE CASCADE,
  space          TEXT NOT NULL REFERENCES embedding_spaces (name),
  vector         BYTEA NOT NULL
);
CREATE INDEX global_embeddings_by_space ON global_embeddings (space);
CREATE TABLE regions (
  id              BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  observation_id  BIGINT NOT NULL REFERENCES observations (id) ON DELETE CASCADE,
  idx             BIGINT NOT NULL,
  label           TEXT NOT NULL,
  score           DOUBLE PRECISION NOT NULL,
  bx DOUBLE PRECISION NOT NULL, by DOUBLE PRECISION NOT NULL,
  bw DOUBLE PRECISION NOT NULL, bh DOUBLE PRECISION NOT NULL,
  mask            BYTEA,
  has_box_3d      BIGINT NOT NULL,
  min_x DOUBLE PRECISION, min_y DOUBLE PRECISION, min_z DOUBLE PRECISION,
  max_x DOUBLE PRECISION, max_y DOUBLE PRECISION, max_z DOUBLE PRECISION,
  embedding_space TEXT REFERENCES embedding_spaces (name),
  embedding       BYTEA,
  source          TEXT NOT NULL DEFAULT '',
  UNIQUE (observation_id, idx)
);
CREATE INDEX regions_by_space ON regions (embedding_space);
CREATE TABLE maps (
  episode_id          BIGINT PRIMARY KEY REFERENCES episodes (id) ON DELETE CASCADE,
  state               BYTEA NOT NULL,
  last_observation_id BIGINT NOT NULL,
  observations        BIGINT NOT NULL,
  updated_ns          BIGINT NOT NULL,
  last_step           BIGINT NOT NULL DEFAULT -1,
  step_ordered        BIGINT NOT NULL DEFAULT 1
);
CREATE TABLE rules (
  id         BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  uid        TEXT NOT NULL UNIQUE,
  key        TEXT NOT NULL,
  form       TEXT NOT NULL,
  body       BYTEA NOT NULL,
  category   TEXT NOT NULL,
  question   TEXT NOT NULL,
  space      TEXT NOT NULL REFERENCES embedding_spaces (name),
  embedding  BYTEA NOT NULL,
  support    BIGINT NOT NULL DEFAULT 1,
  retrieved  BIGINT NOT NULL DEFAULT 0,
  created_ns BIGINT NOT NULL,
  updated_ns BIGINT NOT NULL
);
CREATE INDEX rules_by_category ON rules (category);
CREATE TABLE rule_sources (
  rule_id     BIGINT NOT NULL REFERENCES rules (id) ON DELETE CASCADE,
  episode_uid TEXT NOT NULL,
  steps       BYTEA,
  PRIMARY KEY (rule_id, episode_uid)
);
CREATE TABLE rule_extractions (
  episode_uid  TEXT PRIMARY KEY REFERENCES episodes (uid) ON DELETE CASCADE,
  extracted_ns BIGINT NOT NULL,
  extractor    TEXT NOT NULL,
  threshold    DOUBLE PRECISION NOT NULL,
  outcome      TEXT NOT NULL,
  deviations   BYTEA,
  pseudocode   TEXT NOT NULL,
  rules_added  BIGINT NOT NULL,
  rules_merged BIGINT NOT NULL
);
CREATE TABLE episode_totals (
  id            BIGINT PRIMARY KEY,
  episodes      BIGINT NOT NULL,
  open_episodes BIGINT NOT NULL,
  observations  BIGINT NOT NULL
);
CREATE FUNCTION episode_totals_follow() RETURNS trigger LANGUAGE plpgsql AS $$
DECLARE
  slot BIGINT := COALESCE(NULLIF(current_setting('himm.totals_slot', true), ''), '0')::bigint;
  d_episodes BIGINT := 0;
  d_open BIGINT := 0;
  d_observations BIGINT := 0;
BEGIN
  IF TG_OP = 'INSERT' OR TG_OP = 'UPDATE' THEN
    d_open := d_open + (NEW.end_ns = 0)::int;
    d_observations := d_observations + NEW.observation_count;
  END IF;
  IF TG_OP = 'DELETE' OR TG_OP = 'UPDATE' THEN
    d_open := d_open - (OLD.end_ns = 0)::int;
    d_observations := d_observations - OLD.observation_count;
  END IF;
  IF TG_OP = 'INSERT' THEN d_episodes := 1; ELSIF TG_OP = 'DELETE' THEN d_episodes := -1; END IF;
  INSERT INTO episode_totals AS t (id, episodes, open_episodes, observations)
    VALUES (slot, d_episodes, d_open, d_observations)
    ON CONFLICT (id) DO UPDATE SET episodes = t.episodes + EXCLUDED.episodes,
      open_episodes = t.open_episodes + EXCLUDED.open_episodes,
      observations = t.observations + EXCLUDED.observations;
  RETURN NULL;
END $$;
CREATE TRIGGER episode_totals_follow
  AFTER INSERT OR DELETE OR UPDATE OF end_ns, observation_count ON episodes
  FOR EACH ROW EXECUTE FUNCTION episode_totals_follow();
CREATE TABLE objects (
  id             BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
  environment_id TEXT NOT NULL,
  label          TEXT NOT NULL,
  attributes     TEXT NOT NULL,
  created_ns     BIGINT NOT NULL
);
CREATE INDEX objects_by_environment ON objects (environment_id, label);
CREATE TABLE object_sightings (
  object_id BIGINT NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
  region_id BIGINT NOT NULL REFERENCES regions (id) ON DELETE CASCADE,
  PRIMARY KEY (object_id, region_id)
);
CREATE INDEX object_sightings_by_region ON object_sightings (region_id);
CREATE TABLE object_absences (
  object_id      BIGINT NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
  observation_id BIGINT NOT NULL REFERENCES observations (id) ON DELETE CASCADE,
  missed         BIGINT NOT NULL DEFAULT 0,
  PRIMARY KEY (object_id, observation_id)
);
CREATE INDEX object_absences_by_observation ON object_absences (observation_id);
)sql"},
  };
  return kMigrations;
}

constexpr int64_t kMigrationLock = 0x68696d6d;  // "himm": the advisory lock migrations take

Status SetVersion(Connection& conn, int version) {
  if (conn.dialect() == Dialect::kSqlite) {
    return conn.Exec("PRAGMA user_version = " + std::to_string(version));
  }
  return conn.Exec("DELETE FROM schema_version; INSERT INTO schema_version VALUES (" +
                   std::to_string(version) + ")");
}

}  // namespace

const std::vector<Migration>& Migrations(Dialect dialect) {
  return dialect == Dialect::kSqlite ? SqliteMigrations() : PostgresMigrations();
}

int LatestSchemaVersion(Dialect dialect) { return Migrations(dialect).back().version; }

Result<int> SchemaVersion(Connection& conn) {
  HIMM_ASSIGN_OR_RETURN(Statement * st,
                        conn.Prepare(conn.dialect() == Dialect::kSqlite
                                         ? "PRAGMA user_version"
                                         : "SELECT COALESCE(MAX(version), 0) FROM schema_version"));
  HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
  const int v = row ? static_cast<int>(st->Int(0)) : 0;
  st->Reset();
  return v;
}

namespace {

// Brings the schema up to date; on PostgreSQL while holding the advisory lock.
Status MigrateLocked(Connection& conn) {
  const Dialect dialect = conn.dialect();
  HIMM_ASSIGN_OR_RETURN(int current, SchemaVersion(conn));
  if (current > LatestSchemaVersion(dialect)) {
    return Status::FailedPrecondition(
        "database schema version " + std::to_string(current) + " is newer than this himmd (" +
        std::to_string(LatestSchemaVersion(dialect)) + "); upgrade himmd");
  }
  for (const Migration& m : Migrations(dialect)) {
    if (m.version <= current) continue;
    HIMM_RETURN_IF_ERROR(conn.Exec(dialect == Dialect::kSqlite ? "BEGIN IMMEDIATE" : "BEGIN"));
    Status st = m.sql.empty() ? Status::Ok() : conn.Exec(m.sql);
    if (st.ok() && m.code != nullptr) st = m.code(conn);
    if (st.ok()) st = SetVersion(conn, m.version);
    if (st.ok()) st = conn.Exec("COMMIT");
    if (!st.ok()) {
      (void)conn.Exec("ROLLBACK");
      return st.WithContext("migration to schema version " + std::to_string(m.version));
    }
  }
  return Status::Ok();
}

}  // namespace

Status Migrate(Connection& conn) {
  if (conn.dialect() == Dialect::kSqlite) return MigrateLocked(conn);
  // himmd starting together on one database: one migrates, the others then find it done.
  const std::string lock = std::to_string(kMigrationLock);
  HIMM_RETURN_IF_ERROR(conn.Exec("SELECT pg_advisory_lock(" + lock + ")"));
  Status st = conn.Exec("CREATE TABLE IF NOT EXISTS schema_version (version BIGINT)");
  if (st.ok()) st = MigrateLocked(conn);
  Status unlocked = conn.Exec("SELECT pg_advisory_unlock(" + lock + ")");
  return st.ok() ? unlocked : st;
}

}  // namespace himm::server
