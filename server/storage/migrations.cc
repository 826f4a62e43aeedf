#include "migrations.h"

#include "text_repair.h"

#include <string>

namespace himm::server {

const std::vector<Migration>& Migrations() {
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

int LatestSchemaVersion() { return Migrations().back().version; }

Result<int> SchemaVersion(Connection& conn) {
  HIMM_ASSIGN_OR_RETURN(Statement * st, conn.Prepare("PRAGMA user_version"));
  HIMM_ASSIGN_OR_RETURN(bool row, st->Step());
  const int v = row ? static_cast<int>(st->Int(0)) : 0;
  st->Reset();
  return v;
}

Status Migrate(Connection& conn) {
  HIMM_ASSIGN_OR_RETURN(int current, SchemaVersion(conn));
  if (current > LatestSchemaVersion()) {
    return Status::FailedPrecondition("database schema version " + std::to_string(current) +
                                      " is newer than this himmd (" +
                                      std::to_string(LatestSchemaVersion()) + "); upgrade himmd");
  }
  for (const Migration& m : Migrations()) {
    if (m.version <= current) continue;
    HIMM_RETURN_IF_ERROR(conn.Exec("BEGIN IMMEDIATE"));
    Status st = m.sql.empty() ? Status::Ok() : conn.Exec(m.sql);
    if (st.ok() && m.code != nullptr) st = m.code(conn);
    if (st.ok()) st = conn.Exec("PRAGMA user_version = " + std::to_string(m.version));
    if (st.ok()) st = conn.Exec("COMMIT");
    if (!st.ok()) {
      (void)conn.Exec("ROLLBACK");
      return st.WithContext("migration to schema version " + std::to_string(m.version));
    }
  }
  return Status::Ok();
}

}  // namespace himm::server
