// The change log: what every write transaction adds for other processes, and the waiting for it
// (a PostgreSQL notification, or a look at an SQLite file every 100 ms).

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

#include "base/clock.h"

#include "store/store_impl.h"
#include "store/store_rows.h"

namespace efase::store {

std::string Store::Origin() {
  // A random part tells apart two processes of one host name and pid (containers, say).
  static const std::string origin = [] {
    std::random_device random;
    char token[16];
    std::snprintf(token, sizeof token, "%08x", static_cast<unsigned>(random()));
    return HostName() + " process " + std::to_string(::getpid()) + " (" + token + ")";
  }();
  return origin;
}

namespace internal {
namespace {

constexpr const char* kChannel = "efase_changes";
constexpr int64_t kKeptChanges = 10000;
constexpr int64_t kPruneEvery = 100;
constexpr double kPollSeconds = 0.1;

}  // namespace

Status SqlStore::RecordChangeLocked(ChangeKind kind,
                                    const std::string& subject,
                                    const std::string& detail) {
  EFASE_CHECK(!db_->AutoCommit()) << "a change outside a write transaction";
  int64_t id = 0;
  {
    Query q = db_->Prepare(
        "INSERT INTO changes (kind, subject, detail, origin, time) VALUES (?1, ?2, ?3, ?4, ?5) "
        "RETURNING id");
    q.BindText(1, std::string(ChangeKindName(kind)))
        .BindText(2, subject)
        .BindText(3, detail.empty() ? "{}" : detail)
        .BindText(4, Store::Origin())
        .BindText(5, NowUtc());
    if (!q.Next()) {
      EFASE_RETURN_IF_ERROR(q.status().WithContext("the change log"));
      return Status::Error(db_->path() + ": a change got no id");
    }
    id = q.Int(0);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext("the change log"));
  }
  if (id % kPruneEvery == 0) {
    Query q = db_->Prepare("DELETE FROM changes WHERE id <= ?1");
    q.BindInt(1, id - kKeptChanges);
    EFASE_RETURN_IF_ERROR(q.Run().WithContext("pruning the change log"));
  }
  return db_->Notify(kChannel);
}

Result<int64_t> SqlStore::LastChange() {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare("SELECT max(id) FROM changes");
  if (!q.Next()) return q.status().ok() ? int64_t{0} : Result<int64_t>(q.status());
  return q.IsNull(0) ? int64_t{0} : q.Int(0);
}

Result<std::vector<StoreChange>> SqlStore::ChangesSince(int64_t after, int limit) {
  std::lock_guard lock(mutex_);
  Query q = db_->Prepare(
      "SELECT id, kind, subject, detail, origin, time FROM changes WHERE id > ?1 ORDER BY id "
      "LIMIT ?2");
  q.BindInt(1, after).BindInt(2, std::max(limit, 1));
  std::vector<StoreChange> changes;
  while (q.Next()) {
    StoreChange c;
    c.id = q.Int(0);
    const Result<ChangeKind> kind = ParseChangeKind(q.Text(1));
    if (!kind.ok()) continue;  // written by a newer efase: nothing this one shows
    c.kind = *kind;
    c.subject = q.Text(2);
    c.detail = q.Text(3);
    c.origin = q.Text(4);
    c.time = q.Text(5);
    changes.push_back(std::move(c));
  }
  EFASE_RETURN_IF_ERROR(q.status());
  return changes;
}

Result<bool> SqlStore::WaitForChange(int64_t after, double timeout_s) {
  using Clock = std::chrono::steady_clock;
  std::lock_guard wait(wait_mutex_);
  const Clock::time_point end =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(
                         std::chrono::duration<double>(std::max(0.0, timeout_s)));
  if (!listener_) {
    // Listening starts before the first look, so a commit in between is not missed. (SQLite
    // has no listener: the loop looks every kPollSeconds.) Connecting needs only the URL, not
    // the store's connection: other calls go on meanwhile.
    Result<std::unique_ptr<Connection>> listener = db_->OpenListener(kChannel);
    if (!listener.ok()) return listener.status();
    listener_ = std::move(*listener);
  }
  while (true) {
    const Result<int64_t> last = LastChange();
    if (!last.ok()) return last.status();
    if (*last > after) return true;
    const double left = std::chrono::duration<double>(end - Clock::now()).count();
    if (left <= 0) return false;
    if (listener_) {
      const Result<bool> told = listener_->WaitForNotification(left);
      if (!told.ok()) {
        listener_.reset();  // opened again by the next wait
        return told.status();
      }
    } else {
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left, kPollSeconds)));
    }
  }
}

}  // namespace internal
}  // namespace efase::store
