#pragma once

#include <string_view>
#include <vector>

#include "himm/common/status.h"
#include "sqlite.h"

namespace himm::server {

// One forward step of the schema: applying `sql`, then `code`, to version `version - 1`
// gives `version`.
struct Migration {
  int version;
  std::string_view description;
  std::string_view sql;
  Status (*code)(Connection&) = nullptr;
};

// All migrations, in order. The schema version is PRAGMA user_version.
const std::vector<Migration>& Migrations();
int LatestSchemaVersion();

// Brings the database up to the latest version, each migration in its own transaction.
// Fails with FAILED_PRECONDITION when the database is newer than this build knows.
Status Migrate(Connection& conn);
Result<int> SchemaVersion(Connection& conn);

}  // namespace himm::server
