#include "database/sqlite_connection.h"

#include <utility>

#include "base/check.h"

namespace efase::database::internal {

Query::Query(Connection* connection, sqlite3_stmt* stmt, bool* in_use, Status status)
    : connection_(connection), stmt_(stmt), in_use_(in_use), status_(std::move(status)) {}

Query::Query(Query&& other) noexcept
    : connection_(other.connection_),
      stmt_(std::exchange(other.stmt_, nullptr)),
      in_use_(std::exchange(other.in_use_, nullptr)),
      status_(std::move(other.status_)),
      done_(other.done_) {}

Query::~Query() {
  if (stmt_ != nullptr) {
    // The step's error, if any, is already in status_.
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  if (in_use_ != nullptr) *in_use_ = false;
}

void Query::Check(int rc) {
  if (rc != SQLITE_OK && status_.ok()) status_ = connection_->Error(rc);
}

Query& Query::BindInt(int index, int64_t value) {
  if (stmt_ != nullptr) Check(sqlite3_bind_int64(stmt_, index, value));
  return *this;
}

Query& Query::BindDouble(int index, double value) {
  if (stmt_ != nullptr) Check(sqlite3_bind_double(stmt_, index, value));
  return *this;
}

Query& Query::BindText(int index, std::string_view text) {
  // A null pointer would bind NULL, not the empty string.
  const char* data = text.data() != nullptr ? text.data() : "";
  if (stmt_ != nullptr) {
    Check(sqlite3_bind_text64(stmt_, index, data, text.size(), SQLITE_TRANSIENT, SQLITE_UTF8));
  }
  return *this;
}

Query& Query::BindTextOrNull(int index, std::string_view text) {
  return text.empty() ? BindNull(index) : BindText(index, text);
}

Query& Query::BindNull(int index) {
  if (stmt_ != nullptr) Check(sqlite3_bind_null(stmt_, index));
  return *this;
}

Query& Query::BindBlob(int index, const void* data, size_t bytes) {
  if (stmt_ == nullptr) return *this;
  if (bytes == 0) {
    Check(sqlite3_bind_zeroblob(stmt_, index, 0));
  } else {
    Check(sqlite3_bind_blob64(stmt_, index, data, bytes, SQLITE_STATIC));
  }
  return *this;
}

bool Query::Next() {
  if (!status_.ok() || done_) return false;
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  done_ = true;
  if (rc != SQLITE_DONE) Check(rc);
  return false;
}

Status Query::Run() {
  while (Next()) {
  }
  return status_;
}

bool Query::IsNull(int column) const { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }

int64_t Query::Int(int column) const { return sqlite3_column_int64(stmt_, column); }

double Query::Double(int column) const { return sqlite3_column_double(stmt_, column); }

std::string Query::Text(int column) const {
  const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, column));
  if (text == nullptr) return {};
  return std::string(text, static_cast<size_t>(sqlite3_column_bytes(stmt_, column)));
}

std::span<const uint8_t> Query::Blob(int column) const {
  const auto* data = static_cast<const uint8_t*>(sqlite3_column_blob(stmt_, column));
  const int bytes = sqlite3_column_bytes(stmt_, column);
  if (data == nullptr) return {};
  return {data, static_cast<size_t>(bytes)};
}

Result<std::unique_ptr<Connection>> Connection::Open(const std::string& path, int busy_timeout_ms) {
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
  return std::unique_ptr<Connection>(new Connection(path, db));
}

Connection::~Connection() {
  for (auto& entry : cache_) sqlite3_finalize(entry.second->stmt);
  cache_.clear();
  sqlite3_close(db_);
}

Query Connection::Prepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it == cache_.end()) {
    sqlite3_stmt* stmt = nullptr;
    const int rc = sqlite3_prepare_v3(
        db_, sql.c_str(), static_cast<int>(sql.size()), SQLITE_PREPARE_PERSISTENT, &stmt, nullptr);
    if (rc != SQLITE_OK) return Query(this, nullptr, nullptr, Error(rc));
    auto cached = std::make_unique<Cached>();
    cached->stmt = stmt;
    it = cache_.emplace(sql, std::move(cached)).first;
  }
  Cached& cached = *it->second;
  EFASE_CHECK(!cached.in_use) << "statement used twice at once: " << sql;
  cached.in_use = true;
  return Query(this, cached.stmt, &cached.in_use, Status::Ok());
}

Status Connection::Exec(const std::string& sql) {
  const int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr);
  return rc == SQLITE_OK ? Status::Ok() : Error(rc);
}

Status Connection::Error(int rc) const {
  // sqlite3_errmsg describes the most recent failing call on this handle; when that is not the
  // code we were given (a bind error, say), the generic text of the code is the honest message.
  const bool same = (sqlite3_extended_errcode(db_) & 0xff) == (rc & 0xff);
  const std::string message = same ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
  return Status::Error(path_ + ": " + message);
}

int64_t Connection::LastInsertRowId() const { return sqlite3_last_insert_rowid(db_); }

int64_t Connection::Changes() const { return sqlite3_changes64(db_); }

bool Connection::AutoCommit() const { return sqlite3_get_autocommit(db_) != 0; }

int64_t Connection::MaxLength() const { return sqlite3_limit(db_, SQLITE_LIMIT_LENGTH, -1); }

Transaction::~Transaction() {
  // A failed statement may have rolled the transaction back already (SQLITE_FULL, an I/O
  // error); ROLLBACK then has nothing to do.
  if (active_ && !db_.AutoCommit()) {
    Query rollback = db_.Prepare("ROLLBACK");
    (void)rollback.Run();
  }
}

Status Transaction::Begin(Mode mode) {
  EFASE_CHECK(!active_) << "transaction begun twice";
  EFASE_RETURN_IF_ERROR(db_.Prepare(mode == Mode::kWrite ? "BEGIN IMMEDIATE" : "BEGIN").Run());
  active_ = true;
  return Status::Ok();
}

Status Transaction::Commit() {
  EFASE_CHECK(active_) << "commit without a transaction";
  EFASE_RETURN_IF_ERROR(db_.Prepare("COMMIT").Run());
  active_ = false;
  return Status::Ok();
}

}  // namespace efase::database::internal
