#pragma once

// Private to efase_store: the store's schema and its migrations.

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"

#include "store/sqlite_connection.h"

namespace efase::store::internal {

// The schema version this program writes (the number of migrations).
int SchemaVersion();

// The SQL of migration `index` (0-based: it takes a file from version `index` to `index` + 1),
// and the PRAGMA application_id the first one sets with it. For tests that build a file of an
// older version; an index outside 0 .. SchemaVersion() - 1 is a bug (EFASE_CHECK).
const char* MigrationSql(int index);
int64_t ApplicationId();

// Migration `index` for PostgreSQL (store/schema_postgres.cc): the SQLite migration converted
// (column types: INTEGER -> BIGINT, REAL -> DOUBLE PRECISION, BLOB -> BYTEA, TEXT compared byte by
// byte as in SQLite; AUTOINCREMENT ids -> identity columns; an SQLite rowid table gets a `rowid`
// identity column, so ORDER BY rowid means insertion order on both), its triggers in PL/pgSQL,
// and large values stored uncompressed. The version is kept in efase_schema (application,
// version) instead of the file header's PRAGMAs.
std::string PostgresMigrationSql(int index);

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

}  // namespace efase::store::internal
