#pragma once

// Private to efase_store: the SQL connection (sql_connection.h) to a PostgreSQL server, over
// libpq. Statements are prepared on the server once per connection (named by their text's place
// in a cache), parameters sent as text except blobs (binary bytea), results read in binary.
// A write transaction takes the store's advisory lock, so writers queue as SQLite's do and a
// check followed by an insert sees no other writer in between.

#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "store/sql_connection.h"

struct pg_conn;

namespace efase::store::internal {

// The advisory lock key every write transaction holds ("EFAS" "writ").
inline constexpr int64_t kWriteLockKey = 0x4546415377726974;

class PostgresConnection final : public Connection {
 public:
  // Connects with the libpq connection URI `url` (postgresql://user@host:port/db?...). Errors:
  // the server cannot be reached, the credentials are refused, the database does not exist —
  // each one line naming the server without the password. Without connect_timeout in the URL,
  // a server that does not answer is given up on after 10 s. A connection lost later (the
  // server restarted, a network cut) fails the transaction it was in; a transaction begun
  // after it connects again.
  static Result<std::unique_ptr<PostgresConnection>> Open(const std::string& url);
  ~PostgresConnection() override;
  PostgresConnection(const PostgresConnection&) = delete;
  PostgresConnection& operator=(const PostgresConnection&) = delete;

  Engine engine() const override { return Engine::kPostgres; }
  Query Prepare(const std::string& sql) override;
  Status Exec(const std::string& sql) override;
  int64_t Changes() const override { return changes_; }
  bool AutoCommit() const override;
  int64_t MaxLength() const override { return int64_t{1} << 30; }  // bytea's limit
  const std::string& path() const override { return name_; }
  Status Begin(Mode mode) override;
  Status Commit() override;
  Status Rollback() override;
  void CountSessionLock(int delta) override { session_locks_ += delta; }
  // NOTIFY/LISTEN; channels are SQL identifiers (letters, digits, _).
  Status Notify(const std::string& channel) override;
  Result<std::unique_ptr<Connection>> OpenListener(const std::string& channel) override;
  Result<bool> WaitForNotification(double timeout_s) override;

  // Internal to the connection's queries.
  pg_conn* handle() const { return conn_; }
  void set_changes(int64_t n) { changes_ = n; }
  Status Error(const std::string& what) const;

  // `sql` with ?N parameters written $N (outside quoted strings and identifiers).
  static std::string Placeholders(const std::string& sql);
  // The URL without its password, for messages.
  static std::string Redacted(const std::string& url);

 private:
  PostgresConnection(std::string url, std::string name, pg_conn* conn)
      : url_(std::move(url)), name_(std::move(name)), conn_(conn) {}

  struct Cached {
    std::string statement;  // the server-side name
    int params = 0;
    bool in_use = false;
  };
  std::string url_;  // with any password: for OpenListener only, never in a message
  std::string name_;
  pg_conn* conn_;
  std::unordered_map<std::string, std::unique_ptr<Cached>> cache_;
  int64_t changes_ = 0;
  int session_locks_ = 0;
  bool in_transaction_ = false;  // between Begin and Commit/Rollback
  bool set_up_ = false;          // Setup() went through on this connection
  bool setting_up_ = false;      // Setup() runs (its statements need no check)

  // The session's settings, after connecting.
  Status Setup();
  // A connection lost between transactions is opened again (its statements prepared again as
  // they are used); lost inside one, or while a session lock is held, it is an error.
  Status EnsureConnected();
};

}  // namespace efase::store::internal
