#include "store/store.h"

#include <bit>
#include <set>
#include <string>
#include <utility>

#include "base/names.h"

#include "store/postgres_connection.h"
#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"
#include "store/store_schema.h"

namespace efase::store {

// Blobs hold float32 and float64 values in little-endian order and are copied with memcpy.
static_assert(std::endian::native == std::endian::little,
              "the store's blobs are little-endian; a big-endian host needs byte swapping");

std::string_view TakeStateName(TakeState state) {
  return state == TakeState::kClean ? "clean" : "raw";
}

namespace {
constexpr Named<WatchOutcome> kWatchOutcomes[] = {{WatchOutcome::kIngested, "ingested"},
                                                  {WatchOutcome::kSkipped, "skipped"},
                                                  {WatchOutcome::kFailed, "failed"}};
constexpr Named<RecordingState> kRecordingStates[] = {{RecordingState::kRecording, "recording"},
                                                      {RecordingState::kStopped, "stopped"},
                                                      {RecordingState::kIngested, "ingested"}};
constexpr Named<AttachmentKind> kAttachmentKinds[] = {{AttachmentKind::kAudio, "audio"},
                                                      {AttachmentKind::kAlignment, "alignment"},
                                                      {AttachmentKind::kVideo, "video"},
                                                      {AttachmentKind::kVideoTimes, "video_times"}};
constexpr Named<NodeEditKind> kNodeEditKinds[] = {{NodeEditKind::kDelete, "delete"},
                                                  {NodeEditKind::kRestore, "restore"},
                                                  {NodeEditKind::kDraw, "draw"}};
constexpr Named<ChangeKind> kChangeKinds[] = {{ChangeKind::kTake, "take"},
                                              {ChangeKind::kTakeDeleted, "take_deleted"},
                                              {ChangeKind::kAlignment, "alignment"},
                                              {ChangeKind::kModel, "model"},
                                              {ChangeKind::kNodes, "nodes"}};
}  // namespace

std::string_view AttachmentKindName(AttachmentKind kind) { return NameIn(kAttachmentKinds, kind); }
Result<AttachmentKind> ParseAttachmentKind(std::string_view name) {
  return ParseIn(kAttachmentKinds, name, "attachment kind");
}
std::string_view NodeEditKindName(NodeEditKind kind) { return NameIn(kNodeEditKinds, kind); }
Result<NodeEditKind> ParseNodeEditKind(std::string_view name) {
  return ParseIn(kNodeEditKinds, name, "node edit");
}
std::string_view ChangeKindName(ChangeKind kind) { return NameIn(kChangeKinds, kind); }
Result<ChangeKind> ParseChangeKind(std::string_view name) {
  return ParseIn(kChangeKinds, name, "change kind");
}
std::string_view WatchOutcomeName(WatchOutcome outcome) { return NameIn(kWatchOutcomes, outcome); }
Result<WatchOutcome> ParseWatchOutcome(std::string_view name) {
  return ParseIn(kWatchOutcomes, name, "watch outcome");
}
std::string_view RecordingStateName(RecordingState state) {
  return NameIn(kRecordingStates, state);
}
Result<RecordingState> ParseRecordingState(std::string_view name) {
  return ParseIn(kRecordingStates, name, "recording state");
}

int64_t TakeRecord::frames() const {
  if (raw_layout.names.empty()) return 0;
  return static_cast<int64_t>(raw.size()) / (3 * static_cast<int64_t>(raw_layout.size()));
}

int Store::CurrentSchemaVersion() { return internal::SchemaVersion(); }

namespace {

constexpr int kBusyTimeoutMs = 5000;

// PRAGMAs that cannot run in a transaction and hold per connection (foreign_keys, synchronous)
// or per file (journal_mode). synchronous=FULL makes every commit durable on return, which the
// recording API promises; WAL lets readers go on while a recording appends.
Status ConfigureConnection(internal::Connection& db) {
  // Frames are large blobs: 32 KiB pages (SQLite's default is 4 KiB) make inserting a long take
  // about twice and loading it about ten times faster (measured on 3000 frames x 102 markers), at a
  // few ms per small write. Only a new, empty file takes it; an existing one keeps its size.
  EFASE_RETURN_IF_ERROR(db.Exec("PRAGMA page_size = 32768"));
  {
    internal::Query q = db.Prepare("PRAGMA journal_mode = WAL");
    if (!q.Next()) {
      return q.status().ok() ? Status::Error(db.path() + ": no journal mode") : q.status();
    }
    const std::string mode = q.Text(0);
    // An in-memory database keeps its "memory" journal.
    if (mode != "wal" && db.path() != ":memory:") {
      return Status::Error(db.path() + ": cannot use write-ahead logging (journal mode is \"" +
                           mode + "\"); is the file on a network or read-only file system?");
    }
  }
  EFASE_RETURN_IF_ERROR(db.Exec("PRAGMA synchronous = FULL"));
  // After a checkpoint, give back the space a big transaction grew the WAL file to.
  EFASE_RETURN_IF_ERROR(db.Exec("PRAGMA journal_size_limit = 67108864"));
  EFASE_RETURN_IF_ERROR(db.Exec("PRAGMA foreign_keys = ON"));
  internal::Query q = db.Prepare("PRAGMA foreign_keys");
  if (!q.Next() || q.Int(0) != 1) {
    return q.status().ok() ? Status::Error(db.path() + ": SQLite without foreign key support")
                           : q.status();
  }
  return Status::Ok();
}

bool IsPostgresUrl(const std::string& path) {
  return path.rfind("postgresql://", 0) == 0 || path.rfind("postgres://", 0) == 0;
}

Result<std::unique_ptr<Store>> OpenPostgres(const std::string& url) {
  Result<std::unique_ptr<internal::PostgresConnection>> db =
      internal::PostgresConnection::Open(url);
  if (!db.ok()) return db.status();
  const Result<int> version = internal::MigrateSchema(**db);
  if (!version.ok()) return version.status();
  return std::unique_ptr<Store>(new internal::SqlStore(std::move(*db), *version));
}

}  // namespace

bool Store::IsServer(const std::string& path) { return IsPostgresUrl(path); }

std::string Store::Redacted(const std::string& location) {
  return IsPostgresUrl(location) ? internal::PostgresConnection::Redacted(location) : location;
}

Result<std::unique_ptr<Store>> Store::Open(const std::string& location) {
  if (location.empty()) return Status::Error("empty database path");
  if (IsPostgresUrl(location)) return OpenPostgres(location);
  // sqlite:PATH names a file as plainly as PATH does.
  const std::string path = location.rfind("sqlite:", 0) == 0 ? location.substr(7) : location;
  if (path.empty()) return Status::Error("sqlite: give the database file's path after it");
  Result<std::unique_ptr<internal::SqliteConnection>> db =
      internal::SqliteConnection::Open(path, kBusyTimeoutMs);
  if (!db.ok()) return db.status();
  // Check before the journal mode changes anything in a file that is not ours.
  const Result<int> found = internal::CheckSchema(**db);
  if (!found.ok()) return found.status();
  EFASE_RETURN_IF_ERROR(ConfigureConnection(**db));
  const Result<int> version = internal::MigrateSchema(**db);
  if (!version.ok()) return version.status();
  return std::unique_ptr<Store>(new internal::SqlStore(std::move(*db), *version));
}

}  // namespace efase::store

namespace efase::store::internal {

Result<std::string> SqlStore::IntegrityCheck() {
  std::lock_guard lock(mutex_);
  if (db_->engine() == internal::Engine::kPostgres) return PostgresIntegrityLocked();
  std::string report;
  Query q = db_->Prepare("PRAGMA integrity_check");
  while (q.Next()) {
    if (!report.empty()) report += '\n';
    report += q.Text(0);
  }
  EFASE_RETURN_IF_ERROR(q.status());
  // Rows whose parent is gone: integrity_check does not look at foreign keys.
  Query fk = db_->Prepare("PRAGMA foreign_key_check");
  bool first_violation = true;
  while (fk.Next()) {
    if (first_violation && report == "ok") report.clear();
    first_violation = false;
    if (!report.empty()) report += '\n';
    // WITHOUT ROWID tables report no rowid.
    const std::string row = fk.IsNull(1) ? "a row" : "row " + std::to_string(fk.Int(1));
    report += fk.Text(0) + " " + row + ": no parent row in " + fk.Text(2);
  }
  EFASE_RETURN_IF_ERROR(fk.status());
  return report;
}

Result<std::string> SqlStore::PostgresIntegrityLocked() {
  // The server keeps its own pages and checks every constraint as rows are written: what can
  // still be wrong is the schema itself (a table or column dropped or renamed by hand, a
  // migration half applied) and constraints added without being checked (NOT VALID).
  std::vector<std::string> problems;
  const Result<int> version = internal::CheckSchema(*db_);
  if (!version.ok()) return version.status();
  if (*version != schema_version_) {
    problems.push_back("schema version " + std::to_string(*version) + ", opened as " +
                       std::to_string(schema_version_));
  }
  for (const internal::SchemaTable& table : internal::SchemaTables()) {
    Query q = db_->Prepare(
        "SELECT column_name FROM information_schema.columns "
        "WHERE table_schema = current_schema() AND table_name = ?1");
    q.BindText(1, table.name);
    std::set<std::string> columns;
    while (q.Next()) columns.insert(q.Text(0));
    EFASE_RETURN_IF_ERROR(q.status());
    if (columns.empty()) {
      problems.push_back("table " + table.name + " is missing");
      continue;
    }
    for (const internal::SchemaColumn& c : table.columns) {
      if (columns.count(c.name) == 0) {
        problems.push_back("table " + table.name + " has no column " + c.name);
      }
    }
  }
  Query unchecked = db_->Prepare(
      "SELECT conrelid::regclass::text, conname FROM pg_constraint "
      "WHERE NOT convalidated AND connamespace = current_schema()::regnamespace");
  while (unchecked.Next()) {
    problems.push_back("constraint " + unchecked.Text(1) + " of " + unchecked.Text(0) +
                       " was never checked against its rows (NOT VALID)");
  }
  EFASE_RETURN_IF_ERROR(unchecked.status());
  if (problems.empty()) return std::string("ok");
  std::string report;
  for (const std::string& p : problems) report += (report.empty() ? "" : "\n") + p;
  return report;
}

Result<std::optional<devices::MarkerLayout>> SqlStore::LayoutLocked() {
  Query q = db_->Prepare("SELECT idx, name, role FROM database_layout ORDER BY idx");
  Result<devices::MarkerLayout> layout = ReadMarkers(q, db_->path() + ": database layout");
  if (!layout.ok()) return layout.status();
  if (layout->names.empty()) return std::optional<devices::MarkerLayout>();
  return std::optional<devices::MarkerLayout>(std::move(*layout));
}

Result<std::optional<devices::MarkerLayout>> SqlStore::Layout() {
  std::lock_guard lock(mutex_);
  return LayoutLocked();
}

namespace {

std::string DescribeMarker(const devices::MarkerLayout& layout, int i) {
  return "\"" + layout.names[i] + "\" (" + std::string(devices::MarkerRoleName(layout.role(i))) +
         ")";
}

// Ok when `given` is `stored`; otherwise names the first marker where they differ. Roles
// compare through MarkerLayout::role, so "no roles" equals "all unknown".
Status CompareLayouts(const devices::MarkerLayout& stored, const devices::MarkerLayout& given) {
  const int common = std::min(stored.size(), given.size());
  for (int i = 0; i < common; ++i) {
    if (stored.names[i] != given.names[i] || stored.role(i) != given.role(i)) {
      return Status::Error("the database layout differs at marker " + std::to_string(i) + ": " +
                           DescribeMarker(stored, i) + " in the database, " +
                           DescribeMarker(given, i) + " given");
    }
  }
  if (stored.size() == given.size()) return Status::Ok();
  const std::string sizes = "the database layout has " + std::to_string(stored.size()) +
                            " markers, the given one " + std::to_string(given.size());
  if (given.size() > stored.size()) {
    return Status::Error(sizes + ": marker " + std::to_string(common) + " " +
                         DescribeMarker(given, common) + " is extra");
  }
  return Status::Error(sizes + ": marker " + std::to_string(common) + " " +
                       DescribeMarker(stored, common) + " is missing");
}

}  // namespace

Status SqlStore::SetLayout(const devices::MarkerLayout& layout) {
  if (layout.names.empty()) return Status::Error("the database layout needs at least one marker");
  EFASE_RETURN_IF_ERROR(CheckLayout(layout, "database layout"));
  std::lock_guard lock(mutex_);
  Transaction txn(*db_);
  EFASE_RETURN_IF_ERROR(txn.Begin(Transaction::Mode::kWrite));
  const Result<std::optional<devices::MarkerLayout>> stored = LayoutLocked();
  if (!stored.ok()) return stored.status();
  if (stored->has_value()) return CompareLayouts(**stored, layout);
  EFASE_RETURN_IF_ERROR(
      InsertMarkers(*db_, layout, "database_layout (idx, name, role)", 0, [](BatchInsert&) {}));
  return txn.Commit();
}

Result<std::optional<std::string>> SqlStore::GetSetting(const std::string& key) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("SELECT value FROM settings WHERE key = ?1");
  q.BindText(1, key);
  if (q.Next()) return std::optional<std::string>(q.Text(0));
  EFASE_RETURN_IF_ERROR(q.status());
  return std::optional<std::string>();
}

Status SqlStore::PutSetting(const std::string& key, const std::string& value) {
  if (key.empty()) return Status::Error("a setting needs a key");
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(
      "INSERT INTO settings (key, value) VALUES (?1, ?2) "
      "ON CONFLICT (key) DO UPDATE SET value = excluded.value");
  q.BindText(1, key).BindText(2, value);
  return q.Run().WithContext("setting \"" + key + "\"");
}

Result<std::optional<std::string>> SqlStore::FindByHashLocked(const std::string& content_hash) {
  if (content_hash.empty()) return std::optional<std::string>();
  Query q = db_->Prepare("SELECT id FROM takes WHERE content_hash = ?1");
  q.BindText(1, content_hash);
  if (q.Next()) return std::optional<std::string>(q.Text(0));
  EFASE_RETURN_IF_ERROR(q.status());
  return std::optional<std::string>();
}

Result<std::optional<std::string>> SqlStore::FindByHash(const std::string& content_hash) {
  std::lock_guard lock(mutex_);
  return FindByHashLocked(content_hash);
}

Result<bool> SqlStore::HasTakeLocked(const std::string& id) {
  Query q = db_->Prepare("SELECT 1 FROM takes WHERE id = ?1");
  q.BindText(1, id);
  if (q.Next()) return true;
  EFASE_RETURN_IF_ERROR(q.status());
  return false;
}

Status SqlStore::RequireTakeLocked(const std::string& id) {
  const Result<bool> exists = HasTakeLocked(id);
  if (!exists.ok()) return exists.status();
  return *exists ? Status::Ok() : NoSuchTake(id);
}

Result<bool> SqlStore::HasTake(const std::string& id) {
  std::lock_guard lock(mutex_);
  return HasTakeLocked(id);
}

}  // namespace efase::store::internal
