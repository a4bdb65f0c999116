#pragma once

// Private to efase_database: a thin RAII layer over the SQLite C API. A Connection owns the
// sqlite3 handle and a cache of prepared statements; a Query borrows one cached statement, binds
// it, steps it and resets it when it goes out of scope; a Transaction rolls back unless committed.
// Every SQLite error becomes a Status naming the database path and SQLite's message.
//
// Not thread-safe: the Store serializes its calls.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>

#include <sqlite3.h>

#include "base/status.h"

namespace efase::database::internal {

class Connection;

// One execution of a cached prepared statement. Binding errors are kept and reported by the
// first Next() or Run(); a statement that failed to prepare reports its error the same way, so
// call sites read as: Bind..., then Run() or `while (q.Next()) {...}` and status().
class Query {
 public:
  Query(Query&& other) noexcept;
  Query& operator=(Query&&) = delete;
  Query(const Query&) = delete;
  Query& operator=(const Query&) = delete;
  ~Query();

  // Parameters are 1-based, as in SQLite.
  Query& BindInt(int index, int64_t value);
  Query& BindDouble(int index, double value);
  // The text is copied.
  Query& BindText(int index, std::string_view text);
  // NULL when `text` is empty, else as BindText.
  Query& BindTextOrNull(int index, std::string_view text);
  Query& BindNull(int index);
  // Binds `bytes` bytes without copying them: they must stay valid and unchanged until this Query
  // is destroyed. Zero bytes bind an empty blob (not NULL).
  Query& BindBlob(int index, const void* data, size_t bytes);

  // Steps once: true when a row is ready, false at the end or on an error (see status()).
  bool Next();
  // Steps to the end (discarding any rows); the outcome.
  Status Run();
  // The first error met so far, or Ok.
  const Status& status() const { return status_; }

  // Columns of the current row, 0-based.
  bool IsNull(int column) const;
  int64_t Int(int column) const;
  double Double(int column) const;
  std::string Text(int column) const;
  // Valid until the next Next() or the end of this Query.
  std::span<const uint8_t> Blob(int column) const;

 private:
  friend class Connection;
  Query(Connection* connection, sqlite3_stmt* stmt, bool* in_use, Status status);
  void Check(int rc);

  Connection* connection_;
  sqlite3_stmt* stmt_;  // null when preparing failed
  bool* in_use_;        // the cache entry's flag, cleared on destruction
  Status status_;
  bool done_ = false;
};

class Connection {
 public:
  // Opens (creating when absent) the SQLite file at `path` (":memory:" for a private in-memory
  // database), with extended result codes and a busy timeout of `busy_timeout_ms`.
  static Result<std::unique_ptr<Connection>> Open(const std::string& path, int busy_timeout_ms);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // A Query over the statement for `sql` (one statement), prepared on first use and kept. The
  // same statement may not be used by two live Queries at once (a bug: EFASE_CHECK).
  Query Prepare(const std::string& sql);
  // Runs `sql` (any number of statements, no parameters, rows discarded), uncached.
  Status Exec(const std::string& sql);

  // "<path>: <SQLite's message>" for the result code `rc` of the last call.
  Status Error(int rc) const;
  int64_t LastInsertRowId() const;
  // Rows changed by the last INSERT, UPDATE or DELETE.
  int64_t Changes() const;
  // True outside a transaction.
  bool AutoCommit() const;
  // The largest blob or text SQLite accepts, in bytes.
  int64_t MaxLength() const;
  const std::string& path() const { return path_; }

 private:
  Connection(std::string path, sqlite3* db) : path_(std::move(path)), db_(db) {}

  struct Cached {
    sqlite3_stmt* stmt = nullptr;
    bool in_use = false;
  };
  std::string path_;
  sqlite3* db_;
  std::unordered_map<std::string, std::unique_ptr<Cached>> cache_;
};

// A transaction that rolls back when it goes out of scope uncommitted.
class Transaction {
 public:
  enum class Mode {
    kRead,   // BEGIN: one consistent snapshot for several SELECTs
    kWrite,  // BEGIN IMMEDIATE: takes the write lock now (waiting up to the busy timeout)
  };
  explicit Transaction(Connection& db) : db_(db) {}
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;

  Status Begin(Mode mode);
  Status Commit();

 private:
  Connection& db_;
  bool active_ = false;
};

}  // namespace efase::database::internal
