// Locks among the processes that use one database: a file lock beside an SQLite file, a session
// advisory lock on PostgreSQL. The holder writes who it is where the next one looks.

#include <cerrno>
#include <cstring>
#include <string>

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include "base/clock.h"

#include "store/sql_connection.h"
#include "store/store_impl.h"

namespace efase::store::internal {
namespace {

// The advisory lock namespace of efase's named locks ("EFAS"); the name's hash is the key.
constexpr int32_t kLockSpace = 0x45464153;

int32_t LockKey(const std::string& name) {
  uint32_t h = 2166136261u;  // FNV-1a
  for (char c : name) h = (h ^ static_cast<uint8_t>(c)) * 16777619u;
  return static_cast<int32_t>(h & 0x7fffffff);
}

std::string Holder() {
  return "efase process " + std::to_string(::getpid()) + " on " + HostName() + ", since " +
         UtcNow("%Y-%m-%dT%H:%M:%SZ");
}

class FileLock final : public StoreLock {
 public:
  explicit FileLock(int fd) : fd_(fd) {}
  ~FileLock() override {
    (void)::ftruncate(fd_, 0);
    ::flock(fd_, LOCK_UN);
    ::close(fd_);
  }

 private:
  int fd_;
};

class AdvisoryLock final : public StoreLock {
 public:
  AdvisoryLock(Connection& db, std::mutex& mutex, int32_t key) : db_(db), mutex_(mutex), key_(key) {
    db_.CountSessionLock(1);
  }
  ~AdvisoryLock() override {
    std::lock_guard lock(mutex_);
    Query q = db_.Prepare("SELECT pg_advisory_unlock(?1, ?2)");
    q.BindInt(1, kLockSpace).BindInt(2, key_);
    (void)q.Run();
    db_.CountSessionLock(-1);
  }

 private:
  Connection& db_;
  std::mutex& mutex_;
  int32_t key_;
};

Status CheckLockName(const std::string& name) {
  if (name.empty() || name.find_first_not_of("abcdefghijklmnopqrstuvwxyz_") != std::string::npos) {
    return Status::Error("lock name \"" + name + "\": lower-case letters and '_'");
  }
  return Status::Ok();
}

}  // namespace

Result<std::unique_ptr<StoreLock>> SqlStore::Lock(const std::string& name, bool wait) {
  EFASE_RETURN_IF_ERROR(CheckLockName(name));
  const std::string what = "the " + name + " lock of " + db_->path();
  if (db_->engine() == Engine::kPostgres) {
    const int32_t key = LockKey(name);
    std::lock_guard lock(mutex_);
    Query q = db_->Prepare(wait ? "SELECT pg_advisory_lock(?1, ?2), true"
                                : "SELECT 0, pg_try_advisory_lock(?1, ?2)");
    q.BindInt(1, kLockSpace).BindInt(2, key);
    if (!q.Next()) return q.status().ok() ? Status::Error(what + ": no answer") : q.status();
    const bool taken = q.Int(1) != 0;
    EFASE_RETURN_IF_ERROR(q.Run());
    if (!taken) {
      // Who holds it: the session's application name says (efase sets it when it connects).
      Query who = db_->Prepare(
          "SELECT a.application_name, a.client_hostname, a.pid, a.backend_start FROM pg_locks l "
          "JOIN pg_stat_activity a ON a.pid = l.pid WHERE l.locktype = 'advisory' AND "
          "l.classid = ?1 AND l.objid = ?2 AND l.granted");
      who.BindInt(1, kLockSpace).BindInt(2, key);
      std::string holder = "another session";
      if (who.Next() && !who.Text(0).empty()) holder = who.Text(0);
      (void)who.Run();
      return Status::Error("another " + name + " of " + db_->path() + " is running (" + holder +
                           "); it must finish first");
    }
    return std::unique_ptr<StoreLock>(new AdvisoryLock(*db_, mutex_, key));
  }
  if (db_->path() == ":memory:") return std::unique_ptr<StoreLock>(new StoreLock());
  const std::string path = db_->path() + "." + name + ".lock";
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return Status::Error(what + ": cannot open " + path + ": " + std::strerror(errno));
  if (::flock(fd, wait ? LOCK_EX : LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    char text[256] = {0};
    const ssize_t n = ::pread(fd, text, sizeof text - 1, 0);
    ::close(fd);
    if (error == EWOULDBLOCK) {
      const std::string holder =
          n > 0 ? std::string(text, static_cast<size_t>(n)) : "another process";
      return Status::Error("another " + name + " of " + db_->path() + " is running (" + holder +
                           "); it must finish first");
    }
    return Status::Error(what + ": " + std::strerror(error));
  }
  const std::string holder = Holder();
  // Who holds it, for the next one's message (nothing else depends on it).
  if (::ftruncate(fd, 0) == 0) (void)!::pwrite(fd, holder.data(), holder.size(), 0);
  return std::unique_ptr<StoreLock>(new FileLock(fd));
}

}  // namespace efase::store::internal
