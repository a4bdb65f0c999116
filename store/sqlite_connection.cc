#include "store/sqlite_connection.h"

#include <utility>

#include "base/check.h"

namespace efase::store::internal {
namespace {

// One execution of a cached statement; resets it and gives it back when done.
class SqliteQuery final : public QueryImpl {
 public:
  SqliteQuery(const SqliteConnection* db, sqlite3_stmt* stmt, bool* in_use)
      : db_(db), stmt_(stmt), in_use_(in_use) {}
  ~SqliteQuery() override {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
    *in_use_ = false;
  }

  Status BindInt(int index, int64_t value) override {
    return Check(sqlite3_bind_int64(stmt_, index, value));
  }
  Status BindDouble(int index, double value) override {
    return Check(sqlite3_bind_double(stmt_, index, value));
  }
  Status BindText(int index, std::string_view text) override {
    // A null pointer would bind NULL, not the empty string.
    const char* data = text.data() != nullptr ? text.data() : "";
    return Check(
        sqlite3_bind_text64(stmt_, index, data, text.size(), SQLITE_TRANSIENT, SQLITE_UTF8));
  }
  Status BindNull(int index) override { return Check(sqlite3_bind_null(stmt_, index)); }
  Status BindBlob(int index, const void* data, size_t bytes) override {
    if (bytes == 0) return Check(sqlite3_bind_zeroblob(stmt_, index, 0));
    return Check(sqlite3_bind_blob64(stmt_, index, data, bytes, SQLITE_STATIC));
  }
  Status Step(bool* row) override {
    const int rc = sqlite3_step(stmt_);
    *row = rc == SQLITE_ROW;
    if (rc == SQLITE_ROW || rc == SQLITE_DONE) return Status::Ok();
    return db_->Error(rc);
  }
  bool IsNull(int column) const override {
    return sqlite3_column_type(stmt_, column) == SQLITE_NULL;
  }
  int64_t Int(int column) const override { return sqlite3_column_int64(stmt_, column); }
  double Double(int column) const override { return sqlite3_column_double(stmt_, column); }
  std::string Text(int column) const override {
    const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, column));
    if (text == nullptr) return {};
    return std::string(text, static_cast<size_t>(sqlite3_column_bytes(stmt_, column)));
  }
  std::span<const uint8_t> Blob(int column) const override {
    const auto* data = static_cast<const uint8_t*>(sqlite3_column_blob(stmt_, column));
    const int bytes = sqlite3_column_bytes(stmt_, column);
    if (data == nullptr) return {};
    return {data, static_cast<size_t>(bytes)};
  }

 private:
  Status Check(int rc) const { return rc == SQLITE_OK ? Status::Ok() : db_->Error(rc); }

  const SqliteConnection* db_;
  sqlite3_stmt* stmt_;
  bool* in_use_;
};

}  // namespace

Result<std::unique_ptr<SqliteConnection>> SqliteConnection::Open(const std::string& path,
                                                                 int busy_timeout_ms) {
  sqlite3* db = nullptr;
  const int rc = sqlite3_open_v2(
      path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    std::string message = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    sqlite3_close(db);
    return Status::Error("cannot open database " + path + ": " + message);
  }
  sqlite3_extended_result_codes(db, 1);
  sqlite3_busy_timeout(db, busy_timeout_ms);
  return std::unique_ptr<SqliteConnection>(new SqliteConnection(path, db));
}

SqliteConnection::~SqliteConnection() {
  for (auto& entry : cache_) sqlite3_finalize(entry.second->stmt);
  cache_.clear();
  sqlite3_close(db_);
}

Query SqliteConnection::Prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) {
    sqlite3_stmt* stmt = nullptr;
    const int rc = sqlite3_prepare_v3(
        db_, sql.c_str(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT, &stmt, nullptr);
    if (rc != SQLITE_OK) return Query(nullptr, Error(rc));
    auto cached = std::make_unique<Cached>();
    cached->stmt = stmt;
    it = cache_.emplace(sql, std::move(cached)).first;
  }
  Cached& cached = *it->second;
  EFASE_CHECK(!cached.in_use) << "statement used twice at once: " << sql;
  cached.in_use = true;
  return Query(std::make_unique<SqliteQuery>(this, cached.stmt, &cached.in_use), Status::Ok());
}

Status SqliteConnection::Exec(const std::string& sql) {
  const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr);
  return rc == SQLITE_OK ? Status::Ok() : Error(rc);
}

Status SqliteConnection::Error(int rc) const {
  // sqlite3_errmsg describes the most recent failing call on this handle; when that is not the
  // code we were given (a bind error, say), the generic text of the code is the honest message.
  const bool same = (sqlite3_extended_errcode(db_) & 0xff) == (rc & 0xff);
  const std::string message = same ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
  return Status::Error(path_ + ": " + message);
}

int64_t SqliteConnection::Changes() const { return sqlite3_changes64(db_); }

bool SqliteConnection::AutoCommit() const { return sqlite3_get_autocommit(db_) != 0; }

int64_t SqliteConnection::MaxLength() const { return sqlite3_limit(db_, SQLITE_LIMIT_LENGTH, -1); }

Status SqliteConnection::Begin(Mode mode) {
  return Prepare(mode == Mode::kWrite ? "BEGIN IMMEDIATE" : "BEGIN").Run();
}

Status SqliteConnection::Commit() { return Prepare("COMMIT").Run(); }

Status SqliteConnection::Rollback() {
  // A failed statement may have rolled the transaction back already (SQLITE_FULL, an I/O
  // error); ROLLBACK then has nothing to do.
  if (AutoCommit()) return Status::Ok();
  return Prepare("ROLLBACK").Run();
}

}  // namespace efase::store::internal
