#include "store/postgres_connection.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <utility>

#include <poll.h>
#include <unistd.h>

#include "base/check.h"
#include "base/clock.h"

#include "store/libpq.h"

namespace efase::store::internal {
namespace {

// Type oids of the columns the store reads (fixed in every PostgreSQL: pg_type.dat).
constexpr Oid kBool = 16, kInt8 = 20, kInt2 = 21, kInt4 = 23, kFloat4 = 700, kFloat8 = 701;

// The first line of a libpq message, without its "ERROR:  " prefix.
std::string FirstLine(const char* message) {
  std::string m = message != nullptr ? message : "";
  if (const size_t end = m.find('\n'); end != std::string::npos) m.resize(end);
  for (const char* prefix : {"ERROR:  ", "FATAL:  "}) {
    if (m.rfind(prefix, 0) == 0) m.erase(0, std::strlen(prefix));
  }
  return m.empty() ? "no message from the server" : m;
}

uint64_t BigEndian(const char* p, int bytes) {
  uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v = (v << 8) | static_cast<uint8_t>(p[i]);
  return v;
}

struct ResultDeleter {
  void operator()(PGresult* r) const { Pq().PQclear(r); }
};
using ResultPtr = std::unique_ptr<PGresult, ResultDeleter>;

class PostgresQuery final : public QueryImpl {
 public:
  PostgresQuery(PostgresConnection* db, const std::string* statement, int params, bool* in_use)
      : db_(db),
        statement_(statement),
        in_use_(in_use),
        values_(params),
        null_(params, true),
        blob_(params, nullptr),
        lengths_(params, 0),
        formats_(params, 0) {}
  ~PostgresQuery() override { *in_use_ = false; }

  Status BindInt(int index, int64_t value) override { return Set(index, std::to_string(value)); }
  Status BindDouble(int index, double value) override {
    char text[40];
    std::snprintf(text, sizeof text, "%.17g", value);
    return Set(index, text);
  }
  Status BindText(int index, std::string_view text) override {
    return Set(index, std::string(text));
  }
  Status BindNull(int index) override {
    EFASE_RETURN_IF_ERROR(CheckIndex(index));
    null_[index - 1] = true;
    return Status::Ok();
  }
  Status BindBlob(int index, const void* data, size_t bytes) override {
    EFASE_RETURN_IF_ERROR(CheckIndex(index));
    if (bytes > static_cast<size_t>(db_->MaxLength())) {
      return Status::Error(db_->path() + ": a value of " + std::to_string(bytes) +
                           " bytes is larger than the server takes");
    }
    const size_t i = static_cast<size_t>(index - 1);
    null_[i] = false;
    blob_[i] = bytes == 0 ? "" : static_cast<const char*>(data);
    lengths_[i] = static_cast<int>(bytes);
    formats_[i] = 1;
    return Status::Ok();
  }

  Status Step(bool* row) override {
    if (!result_) {
      std::vector<const char*> values(values_.size());
      for (size_t i = 0; i < values_.size(); ++i) {
        values[i] = null_[i] ? nullptr : blob_[i] != nullptr ? blob_[i] : values_[i].c_str();
      }
      result_.reset(Pq().PQexecPrepared(db_->handle(),
                                        statement_->c_str(),
                                        static_cast<int>(values.size()),
                                        values.data(),
                                        lengths_.data(),
                                        formats_.data(),
                                        /*resultFormat=*/1));
      const ExecStatusType s = result_ ? Pq().PQresultStatus(result_.get()) : PGRES_FATAL_ERROR;
      if (s != PGRES_COMMAND_OK && s != PGRES_TUPLES_OK) {
        const std::string message = FirstLine(result_ ? Pq().PQresultErrorMessage(result_.get())
                                                      : Pq().PQerrorMessage(db_->handle()));
        *row = false;
        return Status::Error(db_->path() + ": " + message);
      }
      const char* changed = Pq().PQcmdTuples(result_.get());
      db_->set_changes(changed != nullptr && *changed ? std::atoll(changed) : 0);
      rows_ = Pq().PQntuples(result_.get());
      next_ = 0;
    }
    *row = next_ < rows_;
    if (*row) current_ = next_++;
    return Status::Ok();
  }

  bool IsNull(int column) const override {
    return Pq().PQgetisnull(result_.get(), current_, column);
  }
  int64_t Int(int column) const override {
    if (IsNull(column)) return 0;
    const char* p = Pq().PQgetvalue(result_.get(), current_, column);
    switch (Pq().PQftype(result_.get(), column)) {
      case kInt8:
        return static_cast<int64_t>(BigEndian(p, 8));
      case kInt4:
        return static_cast<int32_t>(BigEndian(p, 4));
      case kInt2:
        return static_cast<int16_t>(BigEndian(p, 2));
      case kBool:
        return p[0] != 0;
      case kFloat8:
      case kFloat4:
        return static_cast<int64_t>(Double(column));
      default:
        return 0;
    }
  }
  double Double(int column) const override {
    if (IsNull(column)) return 0;
    const char* p = Pq().PQgetvalue(result_.get(), current_, column);
    switch (Pq().PQftype(result_.get(), column)) {
      case kFloat8: {
        const uint64_t bits = BigEndian(p, 8);
        double d;
        std::memcpy(&d, &bits, sizeof d);
        return d;
      }
      case kFloat4: {
        const uint32_t bits = static_cast<uint32_t>(BigEndian(p, 4));
        float f;
        std::memcpy(&f, &bits, sizeof f);
        return f;
      }
      default:
        return static_cast<double>(Int(column));
    }
  }
  std::string Text(int column) const override {
    if (IsNull(column)) return {};
    const Oid type = Pq().PQftype(result_.get(), column);
    if (type == kInt8 || type == kInt4 || type == kInt2) return std::to_string(Int(column));
    return std::string(Pq().PQgetvalue(result_.get(), current_, column),
                       static_cast<size_t>(Pq().PQgetlength(result_.get(), current_, column)));
  }
  std::span<const uint8_t> Blob(int column) const override {
    if (IsNull(column)) return {};
    return {reinterpret_cast<const uint8_t*>(Pq().PQgetvalue(result_.get(), current_, column)),
            static_cast<size_t>(Pq().PQgetlength(result_.get(), current_, column))};
  }

 private:
  Status CheckIndex(int index) const {
    if (index < 1 || index > static_cast<int>(values_.size())) {
      return Status::Error(db_->path() + ": parameter " + std::to_string(index) +
                           " is not one of the statement's " + std::to_string(values_.size()));
    }
    return Status::Ok();
  }
  Status Set(int index, std::string text) {
    EFASE_RETURN_IF_ERROR(CheckIndex(index));
    const size_t i = static_cast<size_t>(index - 1);
    values_[i] = std::move(text);
    null_[i] = false;
    blob_[i] = nullptr;
    lengths_[i] = 0;
    formats_[i] = 0;
    return Status::Ok();
  }

  PostgresConnection* db_;
  const std::string* statement_;
  bool* in_use_;
  std::vector<std::string> values_;
  std::vector<bool> null_;
  std::vector<const char*> blob_;
  std::vector<int> lengths_;
  std::vector<int> formats_;
  ResultPtr result_;
  int rows_ = 0, next_ = 0, current_ = 0;
};

}  // namespace

std::string PostgresConnection::Redacted(const std::string& url) {
  // postgresql://user:password@host/...?password=...&x=y -> postgresql://user@host/...?x=y
  std::string out = url;
  const size_t scheme = out.find("://");
  if (scheme == std::string::npos) return out;
  const size_t at = out.find('@', scheme + 3);
  const size_t slash = out.find('/', scheme + 3);
  if (at != std::string::npos && (slash == std::string::npos || at < slash)) {
    const size_t colon = out.find(':', scheme + 3);
    if (colon != std::string::npos && colon < at) out.erase(colon, at - colon);
  }
  const size_t query = out.find('?');
  if (query == std::string::npos) return out;
  std::string kept;
  for (size_t from = query + 1; from <= out.size();) {
    const size_t end = std::min(out.find('&', from), out.size());
    const std::string item = out.substr(from, end - from);
    // The key as libpq reads it (percent-decoded): password and sslpassword are left out.
    std::string key;
    for (size_t i = 0; i < item.size() && item[i] != '='; ++i) {
      if (item[i] == '%' && i + 2 < item.size() &&
          std::isxdigit(static_cast<unsigned char>(item[i + 1])) &&
          std::isxdigit(static_cast<unsigned char>(item[i + 2]))) {
        key += static_cast<char>(std::stoi(item.substr(i + 1, 2), nullptr, 16));
        i += 2;
      } else {
        key += item[i];
      }
    }
    if (!item.empty() && key != "password" && key != "sslpassword") {
      kept += (kept.empty() ? "" : "&") + item;
    }
    from = end + 1;
  }
  return out.substr(0, query) + (kept.empty() ? "" : "?" + kept);
}

std::string PostgresConnection::Placeholders(const std::string& sql) {
  std::string out;
  out.reserve(sql.size());
  char quote = 0;
  for (char c : sql) {
    if (quote) {
      if (c == quote) quote = 0;
      out += c;
    } else if (c == '\'' || c == '"') {
      quote = c;
      out += c;
    } else {
      out += c == '?' ? '$' : c;
    }
  }
  return out;
}

Result<std::unique_ptr<PostgresConnection>> PostgresConnection::Open(const std::string& given) {
  // A server that does not answer is given up on after 10 s, unless the URL says otherwise.
  std::string url = given;
  if (url.find("connect_timeout=") == std::string::npos) {
    url += (url.find('?') == std::string::npos ? "?" : "&") + std::string("connect_timeout=10");
  }
  const std::string name = Redacted(given);
  Result<const Libpq*> libpq = LoadLibpq();
  if (!libpq.ok()) return libpq.status().WithContext("cannot connect to " + name);
  PGconn* conn = Pq().PQconnectdb(url.c_str());
  if (conn == nullptr) return Status::Error("cannot connect to " + name + ": out of memory");
  if (Pq().PQstatus(conn) != CONNECTION_OK) {
    const std::string message = FirstLine(Pq().PQerrorMessage(conn));
    Pq().PQfinish(conn);
    return Status::Error("cannot connect to " + name + ": " + message);
  }
  auto db = std::unique_ptr<PostgresConnection>(new PostgresConnection(url, name, conn));
  EFASE_RETURN_IF_ERROR(db->EnsureConnected());  // sets the session up
  return db;
}

Status PostgresConnection::Setup() {
  // Quiet notices ("relation already exists, skipping"), UTC timestamps in messages, and who we
  // are for other sessions (a lock's holder is named by it; the process first, as the name is
  // cut at 63 bytes).
  const std::string who = "efase process " + std::to_string(::getpid()) + " on " + HostName() +
                          ", since " + UtcNow("%Y-%m-%dT%H:%M:%SZ");
  set_up_ = false;
  EFASE_RETURN_IF_ERROR(Exec("SET client_min_messages = warning; SET TIME ZONE 'UTC'"));
  Query q = Prepare("SELECT set_config('application_name', ?1, false)");
  q.BindText(1, who.substr(0, 63));
  EFASE_RETURN_IF_ERROR(q.Run());
  set_up_ = true;
  return Status::Ok();
}

Status PostgresConnection::EnsureConnected() {
  if (Pq().PQstatus(conn_) == CONNECTION_OK && (set_up_ || setting_up_)) return Status::Ok();
  if (in_transaction_) {
    return Status::Error(name_ +
                         ": the connection to the server was lost in a transaction; "
                         "nothing of it was written");
  }
  if (session_locks_ > 0) {
    return Status::Error(name_ +
                         ": the connection to the server was lost, and with it a lock "
                         "this process held; start again");
  }
  for (const auto& [sql, cached] : cache_) {
    if (cached->in_use) {
      return Status::Error(name_ + ": the connection to the server was lost");
    }
  }
  cache_.clear();  // the server forgot them
  if (Pq().PQstatus(conn_) != CONNECTION_OK) Pq().PQreset(conn_);
  if (Pq().PQstatus(conn_) != CONNECTION_OK) {
    return Status::Error("cannot connect to " + name_ +
                         " again: " + FirstLine(Pq().PQerrorMessage(conn_)));
  }
  setting_up_ = true;
  const Status set_up = Setup();
  setting_up_ = false;
  return set_up;
}

PostgresConnection::~PostgresConnection() { Pq().PQfinish(conn_); }

Status PostgresConnection::Error(const std::string& what) const {
  return Status::Error(name_ + ": " + what + ": " + FirstLine(Pq().PQerrorMessage(conn_)));
}

Query PostgresConnection::Prepare(const std::string& sql) {
  if (Status connected = EnsureConnected(); !connected.ok()) {
    return Query(nullptr, std::move(connected));
  }
  auto it = cache_.find(sql);
  if (it == cache_.end()) {
    const std::string text = Placeholders(sql);
    // The parameters: the largest $N.
    int params = 0;
    for (size_t i = 0; i < text.size(); ++i) {
      if (text[i] != '$') continue;
      int n = 0;
      size_t j = i + 1;
      while (j < text.size() && text[j] >= '0' && text[j] <= '9') n = 10 * n + (text[j++] - '0');
      params = std::max(params, n);
    }
    auto cached = std::make_unique<Cached>();
    cached->statement = "efase_" + std::to_string(cache_.size() + 1);
    cached->params = params;
    ResultPtr r(Pq().PQprepare(conn_, cached->statement.c_str(), text.c_str(), 0, nullptr));
    if (!r || Pq().PQresultStatus(r.get()) != PGRES_COMMAND_OK) {
      const std::string message =
          FirstLine(r ? Pq().PQresultErrorMessage(r.get()) : Pq().PQerrorMessage(conn_));
      return Query(nullptr, Status::Error(name_ + ": " + message));
    }
    it = cache_.emplace(sql, std::move(cached)).first;
  }
  Cached& cached = *it->second;
  EFASE_CHECK(!cached.in_use) << "statement used twice at once: " << sql;
  cached.in_use = true;
  return Query(
      std::make_unique<PostgresQuery>(this, &cached.statement, cached.params, &cached.in_use),
      Status::Ok());
}

Status PostgresConnection::Exec(const std::string& sql) {
  EFASE_RETURN_IF_ERROR(EnsureConnected());
  ResultPtr r(Pq().PQexec(conn_, sql.c_str()));
  const ExecStatusType s = r ? Pq().PQresultStatus(r.get()) : PGRES_FATAL_ERROR;
  if (s != PGRES_COMMAND_OK && s != PGRES_TUPLES_OK) {
    return Status::Error(
        name_ + ": " +
        FirstLine(r ? Pq().PQresultErrorMessage(r.get()) : Pq().PQerrorMessage(conn_)));
  }
  return Status::Ok();
}

bool PostgresConnection::AutoCommit() const {
  return Pq().PQtransactionStatus(conn_) == PQTRANS_IDLE;
}

Status PostgresConnection::Begin(Mode mode) {
  const std::string begin = mode == Mode::kRead ? "BEGIN ISOLATION LEVEL REPEATABLE READ"
                                                : "BEGIN; SELECT pg_advisory_xact_lock(" +
                                                      std::to_string(kWriteLockKey) + ")";
  // A connection lost since the last call shows only now: connect again and begin once more.
  for (int attempt = 0;; ++attempt) {
    EFASE_RETURN_IF_ERROR(EnsureConnected());
    const Status begun = Exec(begin);
    if (begun.ok()) {
      in_transaction_ = true;
      return begun;
    }
    in_transaction_ = false;
    if (Pq().PQstatus(conn_) == CONNECTION_OK) {
      if (!AutoCommit()) (void)Exec("ROLLBACK");  // the lock's wait failed, say
      return begun;
    }
    if (attempt > 0 || session_locks_ > 0) return begun;
  }
}

Status PostgresConnection::Commit() {
  if (Pq().PQstatus(conn_) != CONNECTION_OK) {
    in_transaction_ = false;
    return Status::Error(name_ +
                         ": the connection to the server was lost before the commit; "
                         "nothing of the transaction was written");
  }
  const Status committed = Exec("COMMIT");
  if (!committed.ok() && Pq().PQstatus(conn_) != CONNECTION_OK) {
    in_transaction_ = false;
    return Status::Error(name_ +
                         ": the connection to the server was lost during the commit; the "
                         "transaction may or may not have been written");
  }
  in_transaction_ = !AutoCommit();
  return committed;
}

Status PostgresConnection::Rollback() {
  if (Pq().PQstatus(conn_) != CONNECTION_OK || AutoCommit()) {
    in_transaction_ = false;  // a lost connection's transaction the server rolled back
    return Status::Ok();
  }
  const Status rolled_back = Exec("ROLLBACK");
  in_transaction_ = false;
  return rolled_back;
}

namespace {

bool IsIdentifier(const std::string& name) {
  if (name.empty() || name.size() > 63) return false;
  for (char c : name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

}  // namespace

Status PostgresConnection::Notify(const std::string& channel) {
  EFASE_CHECK(IsIdentifier(channel)) << "channel " << channel;
  return Exec("NOTIFY " + channel);
}

Result<std::unique_ptr<Connection>> PostgresConnection::OpenListener(const std::string& channel) {
  EFASE_CHECK(IsIdentifier(channel)) << "channel " << channel;
  Result<std::unique_ptr<PostgresConnection>> listener = Open(url_);
  if (!listener.ok()) return listener.status();
  (*listener)->name_ = name_;
  EFASE_RETURN_IF_ERROR((*listener)->Exec("LISTEN " + channel));
  return std::unique_ptr<Connection>(std::move(*listener));
}

Result<bool> PostgresConnection::WaitForNotification(double timeout_s) {
  const auto take_all = [&] {
    bool any = false;
    while (PGnotify* n = Pq().PQnotifies(conn_)) {
      any = true;
      Pq().PQfreemem(n);
    }
    return any;
  };
  if (Pq().PQconsumeInput(conn_) == 0) return Error("waiting for notifications");
  if (take_all()) return true;
  pollfd p{Pq().PQsocket(conn_), POLLIN, 0};
  const int ready = ::poll(&p, 1, static_cast<int>(std::max(0.0, timeout_s) * 1000));
  if (ready < 0 && errno != EINTR) {
    return Status::Error(name_ + ": waiting for notifications: " + std::strerror(errno));
  }
  if (ready <= 0) return false;
  if (Pq().PQconsumeInput(conn_) == 0) return Error("waiting for notifications");
  return take_all();
}

}  // namespace efase::store::internal
