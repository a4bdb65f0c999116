// The folder watcher's ledger in the SQLite store.

#include <string>
#include <utility>
#include <vector>

#include "store/sqlite_connection.h"
#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store::internal {
namespace {

constexpr const char* kFileColumns =
    "path, folder, size, mtime_ns, outcome, take_id, message, seen";
constexpr const char* kFolderColumns = "folder, host, pid, started, heartbeat, stopped";

Result<WatchedFile> ReadFile(Query& q) {
  WatchedFile f;
  f.path = q.Text(0);
  f.folder = q.Text(1);
  f.size = q.Int(2);
  f.mtime_ns = q.Int(3);
  const Result<WatchOutcome> outcome = ParseWatchOutcome(q.Text(4));
  if (!outcome.ok()) return outcome.status().WithContext("watched file " + f.path);
  f.outcome = *outcome;
  f.take = q.Text(5);
  f.message = q.Text(6);
  f.seen = q.Text(7);
  return f;
}

}  // namespace

Result<std::optional<WatchedFile>> SqlStore::FindWatchedFile(const std::string& path) {
  std::lock_guard lock(mutex_);
  Query q =
      db_->Prepare(std::string("SELECT ") + kFileColumns + " FROM watched_files WHERE path = ?1");
  q.BindText(1, path);
  if (q.Next()) {
    Result<WatchedFile> file = ReadFile(q);
    if (!file.ok()) return file.status();
    return std::optional<WatchedFile>(std::move(*file));
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return std::optional<WatchedFile>();
}

Status SqlStore::RecordWatchedFile(const WatchedFile& file) {
  if (file.path.empty() || file.folder.empty()) {
    return Status::Error("a watched file needs its path and folder");
  }
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(UpsertSql("watched_files", kFileColumns, "path"));
  q.BindText(1, file.path)
      .BindText(2, file.folder)
      .BindInt(3, file.size)
      .BindInt(4, file.mtime_ns)
      .BindText(5, std::string(WatchOutcomeName(file.outcome)))
      .BindText(6, file.take)
      .BindText(7, file.message)
      .BindText(8, NowUtc());
  return q.Run().WithContext("recording watched file " + file.path);
}

Result<std::vector<WatchedFile>> SqlStore::ListWatchedFiles(const std::string& folder) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(std::string("SELECT ") + kFileColumns +
                         " FROM watched_files WHERE ?1 = '' OR folder = ?1 ORDER BY path");
  q.BindText(1, folder);
  std::vector<WatchedFile> files;
  while (q.Next()) {
    Result<WatchedFile> file = ReadFile(q);
    if (!file.ok()) return file.status();
    files.push_back(std::move(*file));
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return files;
}

Status SqlStore::RecordWatchFolder(const WatchFolderRecord& folder) {
  if (folder.folder.empty()) return Status::Error("a watch folder needs its path");
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(UpsertSql("watch_folders", kFolderColumns, "folder"));
  q.BindText(1, folder.folder)
      .BindText(2, folder.host)
      .BindInt(3, folder.pid)
      .BindText(4, folder.started)
      .BindText(5, NowUtc())
      .BindText(6, folder.stopped);
  return q.Run().WithContext("recording watch folder " + folder.folder);
}

Result<std::vector<WatchFolderRecord>> SqlStore::ListWatchFolders() {
  std::lock_guard lock(mutex_);
  Query q =
      db_->Prepare(std::string("SELECT ") + kFolderColumns + " FROM watch_folders ORDER BY folder");
  std::vector<WatchFolderRecord> folders;
  while (q.Next()) {
    WatchFolderRecord& f = folders.emplace_back();
    f.folder = q.Text(0);
    f.host = q.Text(1);
    f.pid = q.Int(2);
    f.started = q.Text(3);
    f.heartbeat = q.Text(4);
    f.stopped = q.Text(5);
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return folders;
}

}  // namespace efase::store::internal
