#pragma once

// Private to efase_database: the store's schema and its migrations.

#include "base/status.h"
#include "database/sqlite_connection.h"

namespace efase::database::internal {

// The schema version this program writes (the number of migrations).
int SchemaVersion();

// Checks, before anything writes to it, that the file at `db` is an efase database this program
// can use or an empty one; returns its schema version (0 for an empty file). Errors: not an
// SQLite file, an SQLite file of another program, a version newer than SchemaVersion().
Result<int> CheckSchema(Connection& db);

// Applies the migrations the file lacks, each in its own transaction that also sets PRAGMA
// user_version. Returns the version afterwards (SchemaVersion()).
Result<int> MigrateSchema(Connection& db);

}  // namespace efase::database::internal
