#pragma once

// Private to efase_database: the store's schema and its migrations.

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"
#include "database/sqlite_connection.h"

namespace efase::database::internal {

// The schema version this program writes (the number of migrations).
int SchemaVersion();

// The SQL of migration `index` (0-based: it takes a file from version `index` to `index` + 1),
// and the PRAGMA application_id the first one sets with it. For tests that build a file of an
// older version; an index outside 0 .. SchemaVersion() - 1 is a bug (EFASE_CHECK).
const char* MigrationSql(int index);
int64_t ApplicationId();

// Checks, before anything writes to it, that the file at `db` is an efase database this program
// can use or an empty one; returns its schema version (0 for an empty file). Errors: not an
// SQLite file, an SQLite file of another program, a version newer than SchemaVersion().
Result<int> CheckSchema(Connection& db);

// The tables of the current schema in the order they were made (parents before children), each
// with its columns and declared types (INTEGER, REAL, TEXT, BLOB), as the migrations define them.
struct SchemaColumn {
  std::string name;
  std::string type;
};
struct SchemaTable {
  std::string name;
  std::vector<SchemaColumn> columns;
  bool rowid = false;                 // SQLite keeps a rowid (PostgreSQL: a rowid column)
  std::vector<std::string> identity;  // columns the database numbers itself (AUTOINCREMENT)
};
std::vector<SchemaTable> SchemaTables();

// Applies the migrations the database lacks up to version `up_to` (an older one only for tests
// that build a database of that version), each in its own transaction that also records the
// version. Returns the version afterwards.
Result<int> MigrateSchema(Connection& db, int up_to = SchemaVersion());

}  // namespace efase::database::internal
