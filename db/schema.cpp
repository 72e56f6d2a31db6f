// The schema's migrations, applied in order inside one transaction each.
#include "db/schema.hpp"

#include <array>
#include <string>

namespace ss::db {

namespace {

// Version 1. Runs are keyed by their content hash so the same run is never stored (or computed)
// twice; campaign_runs maps each campaign's design points onto them. JSON columns are checked
// with json_valid so malformed text cannot get in from any writer.
constexpr const char* kSchemaV1 = R"sql(
CREATE TABLE campaigns (
  id         INTEGER PRIMARY KEY AUTOINCREMENT,  -- never reused: ids end up in URLs
  name       TEXT NOT NULL,
  spec_json  TEXT NOT NULL CONSTRAINT campaign_spec_is_json CHECK (json_valid(spec_json)),
  status     TEXT NOT NULL DEFAULT 'queued' CONSTRAINT campaign_status_known
               CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  created_at REAL NOT NULL,
  updated_at REAL NOT NULL
);

CREATE TABLE runs (
  hash        TEXT PRIMARY KEY NOT NULL CONSTRAINT run_hash_is_lowercase_hex
                CHECK (length(hash) BETWEEN 1 AND 128 AND hash NOT GLOB '*[^0-9a-f]*'),
  scene_json  TEXT NOT NULL CONSTRAINT run_scene_is_json CHECK (json_valid(scene_json)),
  seed        INTEGER NOT NULL,  -- the uint64 seed's bits, read back as uint64
  status      TEXT NOT NULL DEFAULT 'queued' CONSTRAINT run_status_known
                CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled', 'unstable')),
  attempts    INTEGER NOT NULL DEFAULT 0 CHECK (attempts >= 0),
  worker_pid  INTEGER,
  started_at  REAL,
  ended_at    REAL,
  reason      TEXT NOT NULL DEFAULT '',
  wall_time_s REAL
);
CREATE INDEX runs_by_status ON runs (status);

CREATE TABLE campaign_runs (
  campaign_id     INTEGER NOT NULL REFERENCES campaigns (id) ON DELETE CASCADE,
  point_index     INTEGER NOT NULL CHECK (point_index >= 0),
  replicate_kind  TEXT NOT NULL,
  replicate_index INTEGER NOT NULL CHECK (replicate_index >= 0),
  factors_json    TEXT NOT NULL CONSTRAINT factors_are_json CHECK (json_valid(factors_json)),
  run_hash        TEXT NOT NULL REFERENCES runs (hash),
  PRIMARY KEY (campaign_id, point_index, replicate_kind, replicate_index)
) WITHOUT ROWID;
CREATE INDEX campaign_runs_by_run ON campaign_runs (run_hash);

CREATE TABLE metrics (
  run_hash TEXT NOT NULL REFERENCES runs (hash) ON DELETE CASCADE,
  key      TEXT NOT NULL,
  value    REAL,  -- NULL holds NaN, which SQLite cannot store
  PRIMARY KEY (run_hash, key)
) WITHOUT ROWID;

CREATE TABLE series (
  run_hash  TEXT NOT NULL REFERENCES runs (hash) ON DELETE CASCADE,
  key       TEXT NOT NULL,
  json_text TEXT NOT NULL CONSTRAINT series_is_json CHECK (json_valid(json_text)),
  PRIMARY KEY (run_hash, key)
);

CREATE TABLE events (
  id          INTEGER PRIMARY KEY AUTOINCREMENT,  -- monotonic: pollers ask for ids after N
  ts          REAL NOT NULL,
  campaign_id INTEGER REFERENCES campaigns (id) ON DELETE SET NULL,
  run_hash    TEXT REFERENCES runs (hash) ON DELETE SET NULL,
  kind        TEXT NOT NULL,
  message     TEXT NOT NULL
);
CREATE INDEX events_by_campaign ON events (campaign_id, id);
)sql";

// Version 2. A calibration fits free parameters to targets; its runs are the links of one
// campaign (campaign_id), so they share the runs table, its dedupe and the scheduler. Each
// evaluated point is kept in order (seq) so a fit can be watched while it runs.
constexpr const char* kSchemaV2 = R"sql(
CREATE TABLE calibrations (
  id          INTEGER PRIMARY KEY AUTOINCREMENT,  -- never reused: ids end up in URLs
  name        TEXT NOT NULL,
  spec_json   TEXT NOT NULL CONSTRAINT calibration_spec_is_json CHECK (json_valid(spec_json)),
  status      TEXT NOT NULL DEFAULT 'queued' CONSTRAINT calibration_status_known
                CHECK (status IN ('queued', 'running', 'done', 'failed', 'cancelled')),
  campaign_id INTEGER REFERENCES campaigns (id) ON DELETE SET NULL,
  result_json TEXT CONSTRAINT calibration_result_is_json
                CHECK (result_json IS NULL OR json_valid(result_json)),
  reason      TEXT NOT NULL DEFAULT '',
  created_at  REAL NOT NULL,
  updated_at  REAL NOT NULL
);

CREATE TABLE calibration_evaluations (
  calibration_id INTEGER NOT NULL REFERENCES calibrations (id) ON DELETE CASCADE,
  seq            INTEGER NOT NULL CHECK (seq >= 0),
  phase          TEXT NOT NULL,
  params_json    TEXT NOT NULL CONSTRAINT evaluation_params_are_json CHECK (json_valid(params_json)),
  outputs_json   TEXT NOT NULL CONSTRAINT evaluation_outputs_are_json
                   CHECK (json_valid(outputs_json)),
  misfit         REAL,  -- NULL where a run failed
  PRIMARY KEY (calibration_id, seq)
) WITHOUT ROWID;
)sql";

constexpr std::array kMigrations = {
    Migration{1, kSchemaV1},
    Migration{2, kSchemaV2},
};

}  // namespace

std::span<const Migration> schema_migrations() { return kMigrations; }

int latest_schema_version() { return static_cast<int>(kMigrations.size()); }

int read_user_version(Connection& conn) {
  auto stmt = conn.prepare("PRAGMA user_version");
  if (!stmt.step()) throw DbError("PRAGMA user_version returned no row");
  return static_cast<int>(stmt.int64_at(0));
}

int migrate(Connection& conn, std::span<const Migration> steps) {
  for (size_t i = 0; i < steps.size(); ++i) {
    if (steps[i].version != static_cast<int>(i) + 1) {
      throw DbError("migration list is malformed: step " + std::to_string(i) + " has version " +
                    std::to_string(steps[i].version) + ", expected " + std::to_string(i + 1));
    }
  }
  const int known = static_cast<int>(steps.size());
  auto refuse_if_newer = [&](int found) {
    if (found > known) {
      throw DbError("database '" + conn.path() + "' has schema version " + std::to_string(found) +
                    ", newer than the version " + std::to_string(known) +
                    " this build knows; use a newer spreadsense or another database file");
    }
  };
  int current = read_user_version(conn);
  refuse_if_newer(current);
  int applied = 0;
  while (current < known) {
    Transaction tx(conn);
    // Read again under the write lock: another process may have migrated meanwhile.
    current = read_user_version(conn);
    refuse_if_newer(current);
    if (current == known) break;
    const Migration& step = steps[static_cast<size_t>(current)];
    try {
      conn.exec(step.sql);
      // PRAGMA takes no bound parameters; the value is our own integer, not input.
      conn.exec(("PRAGMA user_version = " + std::to_string(step.version)).c_str());
      tx.commit();
    } catch (const DbError& e) {
      throw DbError(
          "migration to schema version " + std::to_string(step.version) + " failed: " + e.what(),
          e.code());
    }
    current = step.version;
    ++applied;
  }
  return applied;
}

}  // namespace ss::db
