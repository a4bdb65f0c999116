#pragma once

// Private to efase_store: the one SQL interface the store is written against, with an
// SQLite and a PostgreSQL implementation (sqlite_connection.h, postgres_connection.h). A
// Connection prepares statements (cached by their text) and runs transactions; a Query is one
// execution of a prepared statement: bind, step, read columns, and it is reset when it goes out
// of scope; a Transaction rolls back unless committed. Every error becomes a Status naming the
// database and the engine's message.
//
// SQL is written once for both engines: parameters as ?1, ?2, ... (PostgreSQL gets $1, $2, ...),
// INSERT ... ON CONFLICT (...) DO UPDATE, RETURNING for generated ids; what differs (column
// types, the schema version's place) is translated by engine where the schema is made
// (store_schema.cc).
//
// Not thread-safe: the Store serializes its calls.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "base/status.h"

namespace efase::store::internal {

enum class Engine { kSqlite, kPostgres };

// One execution of a prepared statement, as an engine does it.
class QueryImpl {
 public:
  virtual ~QueryImpl() = default;
  // Parameters are 1-based. A blob is not copied: it must stay valid until the query is done.
  virtual Status BindInt(int index, int64_t value) = 0;
  virtual Status BindDouble(int index, double value) = 0;
  virtual Status BindText(int index, std::string_view text) = 0;
  virtual Status BindNull(int index) = 0;
  virtual Status BindBlob(int index, const void* data, size_t bytes) = 0;
  // Steps once: *row true when a row is ready, false at the end.
  virtual Status Step(bool* row) = 0;
  // Columns of the current row, 0-based.
  virtual bool IsNull(int column) const = 0;
  virtual int64_t Int(int column) const = 0;
  virtual double Double(int column) const = 0;
  virtual std::string Text(int column) const = 0;
  virtual std::span<const uint8_t> Blob(int column) const = 0;
};

// Binding errors are kept and reported by the first Next() or Run(); a statement that failed to
// prepare reports its error the same way, so call sites read as: Bind..., then Run() or
// `while (q.Next()) {...}` and status().
class Query {
 public:
  Query(std::unique_ptr<QueryImpl> impl, Status status)
      : impl_(std::move(impl)), status_(std::move(status)) {}
  Query(Query&& other) noexcept = default;
  Query& operator=(Query&&) = delete;
  Query(const Query&) = delete;
  Query& operator=(const Query&) = delete;
  ~Query() = default;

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
  const Status& status() const { return status_; }

  bool IsNull(int column) const { return impl_->IsNull(column); }
  int64_t Int(int column) const { return impl_->Int(column); }
  double Double(int column) const { return impl_->Double(column); }
  std::string Text(int column) const { return impl_->Text(column); }
  // Valid until the next Next() or the end of this Query.
  std::span<const uint8_t> Blob(int column) const { return impl_->Blob(column); }

 private:
  void Keep(Status s) {
    if (!s.ok() && status_.ok()) status_ = std::move(s);
  }
  std::unique_ptr<QueryImpl> impl_;  // null when preparing failed
  Status status_;
  bool done_ = false;
};

class Connection {
 public:
  virtual ~Connection() = default;

  virtual Engine engine() const = 0;
  // A Query over the statement for `sql` (one statement), prepared on first use and kept. The
  // same statement may not be used by two live Queries at once (a bug: EFASE_CHECK).
  virtual Query Prepare(const std::string& sql) = 0;
  // Runs `sql` (any number of statements, no parameters, rows discarded), uncached.
  virtual Status Exec(const std::string& sql) = 0;
  // Rows changed by the last INSERT, UPDATE or DELETE run through this connection.
  virtual int64_t Changes() const = 0;
  // True outside a transaction.
  virtual bool AutoCommit() const = 0;
  // The largest blob or text the engine accepts, in bytes.
  virtual int64_t MaxLength() const = 0;
  // What the store is called in messages: the file, or the server and database (no password).
  virtual const std::string& path() const = 0;

  enum class Mode {
    kRead,   // one consistent snapshot for several SELECTs
    kWrite,  // takes the write lock now (SQLite: BEGIN IMMEDIATE; PostgreSQL: the store's
             // advisory write lock)
  };
  virtual Status Begin(Mode mode) = 0;
  virtual Status Commit() = 0;
  virtual Status Rollback() = 0;

  // Notifications between connections (PostgreSQL's NOTIFY and LISTEN; an engine without them
  // does nothing and opens no listener). Notify: one on `channel`, delivered when the current
  // transaction commits. OpenListener: another connection to the same database, listening on
  // `channel`; nullptr without notifications (it only reads how to connect, so another thread
  // may use this connection meanwhile). WaitForNotification, on a listener: up to
  // `timeout_s` for one; true when one came (all that came are taken).
  virtual Status Notify(const std::string& channel);
  // A lock that lives as long as the session was taken (+1) or let go (-1): a connection to a
  // server is not opened again after a loss while one is held.
  virtual void CountSessionLock(int delta) { (void)delta; }
  virtual Result<std::unique_ptr<Connection>> OpenListener(const std::string& channel);
  virtual Result<bool> WaitForNotification(double timeout_s);
};

// A transaction that rolls back when it goes out of scope uncommitted.
class Transaction {
 public:
  using Mode = Connection::Mode;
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

}  // namespace efase::store::internal
