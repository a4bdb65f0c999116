#pragma once

// Private to efase_store: the SQL connection (sql_connection.h) over an SQLite file, a thin
// RAII layer over the SQLite C API with a cache of prepared statements.

#include <memory>
#include <string>
#include <unordered_map>

#include <sqlite3.h>

#include "store/sql_connection.h"

namespace efase::store::internal {

class SqliteConnection final : public Connection {
 public:
  // Opens (creating when absent) the SQLite file at `path` (":memory:" for a private in-memory
  // database), with extended result codes and a busy timeout of `busy_timeout_ms`.
  static Result<std::unique_ptr<SqliteConnection>> Open(const std::string& path,
                                                        int busy_timeout_ms);
  ~SqliteConnection() override;
  SqliteConnection(const SqliteConnection&) = delete;
  SqliteConnection& operator=(const SqliteConnection&) = delete;

  Engine engine() const override { return Engine::kSqlite; }
  Query Prepare(const std::string& sql) override;
  Status Exec(const std::string& sql) override;
  int64_t Changes() const override;
  bool AutoCommit() const override;
  int64_t MaxLength() const override;
  const std::string& path() const override { return path_; }
  Status Begin(Mode mode) override;
  Status Commit() override;
  Status Rollback() override;

  // "<path>: <SQLite's message>" for the result code `rc` of the last call.
  Status Error(int rc) const;

 private:
  SqliteConnection(std::string path, sqlite3* db) : path_(std::move(path)), db_(db) {}

  struct Cached {
    sqlite3_stmt* stmt = nullptr;
    bool in_use = false;
  };
  std::string path_;
  sqlite3* db_;
  std::unordered_map<std::string, std::unique_ptr<Cached>> cache_;
};

}  // namespace efase::store::internal
