#pragma once

#include <string_view>
#include <vector>

#include "himm/common/status.h"
#include "sql.h"

namespace himm::server {

// One forward step of the schema: applying `sql`, then `code`, to version `version - 1`
// gives `version`.
struct Migration {
  int version;
  std::string_view description;
  std::string_view sql;
  Status (*code)(Connection&) = nullptr;
};

// All migrations of a dialect's schema, in order. SQLite's schema version is PRAGMA
// user_version; PostgreSQL's the row of table schema_version. The two schemas hold the same
// tables and columns (StoreSchemaTest compares them); PostgreSQL's began at SQLite's version
// 10, so its versions count on from there.
const std::vector<Migration>& Migrations(Dialect dialect = Dialect::kSqlite);
int LatestSchemaVersion(Dialect dialect = Dialect::kSqlite);

// Brings the database up to the latest version, each migration in its own transaction
// (PostgreSQL: under an advisory lock, so that himmd starting together migrate once).
// Fails with FAILED_PRECONDITION when the database is newer than this build knows.
Status Migrate(Connection& conn);
Result<int> SchemaVersion(Connection& conn);

}  // namespace himm::server
