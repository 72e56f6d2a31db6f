#pragma once
// Schema versioning: PRAGMA user_version holds the number of migration steps applied.
#include <span>

#include "db/sqlite.hpp"

namespace ss::db {

// One forward step from version `version - 1` to `version`. `sql` is fixed text (no values).
struct Migration {
  int version;
  const char* sql;
};

// The project's migrations, versions 1..N in order. Append new steps; never edit old ones.
std::span<const Migration> schema_migrations();

// The version a database has once schema_migrations() are applied.
int latest_schema_version();

int read_user_version(Connection& conn);

// Applies the missing steps of `steps`, each in its own IMMEDIATE transaction together with its
// user_version bump, so a crash leaves the database at a whole version. Refuses (DbError) a
// database whose version is newer than `steps` knows. Returns how many steps were applied.
int migrate(Connection& conn, std::span<const Migration> steps);

}  // namespace ss::db
