#include "devices/watch_folder.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <system_error>

#include <poll.h>
#include <sys/inotify.h>
#include <sys/stat.h>
#include <unistd.h>

#include "base/text.h"

namespace efase::devices {
namespace {

namespace fs = std::filesystem;

constexpr uint32_t kDirEvents = IN_CREATE | IN_MODIFY | IN_CLOSE_WRITE | IN_MOVED_TO |
                                IN_MOVED_FROM | IN_DELETE | IN_DELETE_SELF | IN_MOVE_SELF |
                                IN_ATTRIB | IN_ONLYDIR | IN_EXCL_UNLINK;
constexpr double kInfinity = std::numeric_limits<double>::infinity();

double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

double WallSeconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string LowerExtension(const std::string& name) {
  return Lower(fs::path(name).extension().string());
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// What stat says of a regular file; nullopt when it is gone or not a regular file.
struct Stamp {
  int64_t size = 0;
  int64_t mtime_ns = 0;
  bool operator==(const Stamp&) const = default;
};
std::optional<Stamp> StatFile(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  return Stamp{static_cast<int64_t>(st.st_size),
               static_cast<int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec};
}

// A file seen in the folder that has not been reported in its current version.
struct Candidate {
  Stamp stamp;
  double last_change = 0;  // monotonic seconds of the last event or stamp change
  bool closed = false;     // no writer since the last change (closed, renamed in, or found)
  double not_before = 0;   // waiting for a companion: not looked at again before this
};

}  // namespace

bool IsTemporaryName(const std::string& name) {
  if (name.empty() || name[0] == '.' || name[0] == '~' || name.back() == '~') return true;
  const std::string lower = Lower(name);
  for (const char* suffix : {".tmp", ".temp", ".part", ".partial", ".swp", ".crdownload"}) {
    if (EndsWith(lower, suffix)) return true;
  }
  return false;
}

Status WatchFolderOptions::Check() const {
  if (dir.empty()) return Status::Error("watch folder: give a folder");
  if (!(settle_s >= 0 && settle_s <= 3600)) {
    return Status::Error("watch folder: the settling time must be 0 to 3600 s, not " +
                         std::to_string(settle_s));
  }
  if (extensions.empty()) return Status::Error("watch folder: no file extensions to report");
  for (const std::vector<std::string>* list : {&extensions, &companions}) {
    for (const std::string& e : *list) {
      if (e.size() < 2 || e[0] != '.' || e != Lower(e)) {
        return Status::Error("watch folder: '" + e +
                             "' is not a lower-case extension with its dot");
      }
    }
  }
  return Status::Ok();
}

struct FolderWatcher::State {
  WatchFolderOptions options;
  std::string root;  // options.dir without a trailing '/'
  int fd = -1;
  int root_wd = -1;
  std::map<int, std::string> dirs;  // watch descriptor -> folder path
  std::map<std::string, Candidate> candidates;
  std::map<std::string, Stamp> reported;  // the versions reported, by path
  std::optional<Status> gone;             // the root folder was removed or moved
  int64_t reported_count = 0;
  int64_t overflows = 0;
  std::vector<char> buffer = std::vector<char>(64 * 1024);

  ~State() {
    if (fd >= 0) close(fd);
  }

  bool IsMotion(const std::string& name) const {
    if (IsTemporaryName(name)) return false;
    const std::string ext = LowerExtension(name);
    return std::find(options.extensions.begin(), options.extensions.end(), ext) !=
           options.extensions.end();
  }
  // The companion ending `name` has ("" when none).
  std::string CompanionEnding(const std::string& name) const {
    if (IsTemporaryName(name)) return "";
    const std::string lower = Lower(name);
    for (const std::string& ending : options.companions) {
      if (lower.size() > ending.size() && EndsWith(lower, ending)) return ending;
    }
    return "";
  }
  bool IsCompanion(const std::string& name) const { return !CompanionEnding(name).empty(); }
  bool Tracked(const std::string& name) const { return IsMotion(name) || IsCompanion(name); }

  Status AddWatch(const std::string& dir, bool is_root) {
    const int wd = inotify_add_watch(fd, dir.c_str(), kDirEvents | (is_root ? 0 : IN_DONT_FOLLOW));
    if (wd < 0) {
      const int e = errno;
      if (e == ENOSPC) {
        return Status::Error(dir +
                             ": cannot watch it, the inotify watch limit is reached (raise "
                             "fs.inotify.max_user_watches with sysctl)");
      }
      return Status::Error(dir + ": cannot watch it: " + std::strerror(e));
    }
    dirs[wd] = dir;
    if (is_root) root_wd = wd;
    return Status::Ok();
  }

  // Watches `dir` (and its subfolders when recursive), then takes the files in it as candidates:
  // `found` ones are complete once their modification time is a settling time old.
  Status AddTree(const std::string& dir, bool is_root, double now) {
    EFASE_RETURN_IF_ERROR(AddWatch(dir, is_root));
    std::error_code ec;
    fs::directory_iterator it(dir, ec);
    if (ec) return is_root ? Status::Error(dir + ": " + ec.message()) : Status::Ok();
    std::vector<std::string> subdirs;
    for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
      const std::string name = it->path().filename().string();
      std::error_code type_ec;
      if (it->is_directory(type_ec) && !it->is_symlink(type_ec)) {
        if (options.recursive && name[0] != '.') subdirs.push_back(it->path().string());
      } else if (Tracked(name)) {
        Found(it->path().string(), now);
      }
    }
    for (const std::string& sub : subdirs) EFASE_RETURN_IF_ERROR(AddTree(sub, false, now));
    return Status::Ok();
  }

  // A file that was there before its events could be seen: complete when old enough.
  void Found(const std::string& path, double now) {
    const std::optional<Stamp> stamp = StatFile(path);
    if (!stamp) return;
    auto done = reported.find(path);
    if (done != reported.end() && done->second == *stamp) return;
    if (candidates.count(path)) return;
    const double age = std::max(0.0, WallSeconds() - static_cast<double>(stamp->mtime_ns) / 1e9);
    candidates[path] = Candidate{*stamp, now - age, true, 0};
  }

  void Changed(const std::string& path, bool closed, double now) {
    Candidate& c = candidates[path];
    if (const std::optional<Stamp> stamp = StatFile(path)) c.stamp = *stamp;
    c.last_change = now;
    c.closed = closed;
  }

  void Forget(const std::string& path) {
    candidates.erase(path);
    reported.erase(path);
  }

  // A folder went away or was moved out: forget what was below it.
  void ForgetTree(const std::string& dir) {
    const std::string prefix = dir + "/";
    for (auto it = dirs.begin(); it != dirs.end();) {
      if (it->second == dir || it->second.rfind(prefix, 0) == 0) {
        inotify_rm_watch(fd, it->first);
        it = dirs.erase(it);
      } else {
        ++it;
      }
    }
    std::erase_if(candidates, [&](const auto& c) { return c.first.rfind(prefix, 0) == 0; });
    std::erase_if(reported, [&](const auto& c) { return c.first.rfind(prefix, 0) == 0; });
  }

  // The kernel's queue overflowed: events were lost. Every candidate waits a settling time
  // again from a fresh look, folders created meanwhile get their watches (and their files are
  // taken), folders gone are forgotten, and files not seen yet become candidates.
  void Rescan(double now) {
    ++overflows;
    std::vector<std::string> known;
    for (const auto& [path, c] : candidates) known.push_back(path);
    for (const std::string& path : known) {
      if (StatFile(path)) {
        Changed(path, true, now);
      } else {
        candidates.erase(path);
      }
    }
    std::error_code ec;
    for (auto it = dirs.begin(); it != dirs.end();) {
      if (it->first != root_wd && !fs::is_directory(it->second, ec)) {
        inotify_rm_watch(fd, it->first);
        it = dirs.erase(it);
      } else {
        ++it;
      }
    }
    ScanTree(root, now);
  }

  // Files of `dir` (and its subfolders when recursive) not known yet become candidates, and
  // subfolders without a watch get one.
  void ScanTree(const std::string& dir, double now) {
    std::error_code ec;
    fs::directory_iterator it(dir, ec);
    for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
      const std::string name = it->path().filename().string();
      const std::string path = it->path().string();
      std::error_code type_ec;
      if (it->is_directory(type_ec) && !it->is_symlink(type_ec)) {
        if (!options.recursive || name[0] == '.') continue;
        bool watched = false;
        for (const auto& [wd, d] : dirs) watched = watched || d == path;
        if (!watched) (void)AddWatch(path, false);
        ScanTree(path, now);
        continue;
      }
      if (!it->is_regular_file(type_ec) || !Tracked(name) || candidates.count(path)) continue;
      const std::optional<Stamp> stamp = StatFile(path);
      if (!stamp) continue;
      auto done = reported.find(path);
      if (done != reported.end() && done->second == *stamp) continue;
      Changed(path, true, now);
    }
  }

  // One event: `name` is the file's name in the watched folder `wd`, empty for the folder itself.
  void Handle(int wd, uint32_t mask, const std::string& name, double now) {
    if (mask & IN_Q_OVERFLOW) {
      Rescan(now);
      return;
    }
    auto dir = dirs.find(wd);
    if (dir == dirs.end()) return;
    if (wd == root_wd && (mask & (IN_DELETE_SELF | IN_MOVE_SELF | IN_IGNORED | IN_UNMOUNT))) {
      gone = Status::Error(root + ": the watched folder was removed, moved away or unmounted");
      return;
    }
    if (mask & IN_IGNORED) {
      dirs.erase(dir);
      return;
    }
    if (name.empty()) return;
    const std::string path = dir->second + "/" + name;
    if (mask & IN_ISDIR) {
      if (!options.recursive || name[0] == '.') return;
      if (mask & (IN_CREATE | IN_MOVED_TO)) {
        // Errors (a limit reached) leave that folder unwatched; the rest goes on.
        (void)AddTree(path, false, now);
      } else if (mask & (IN_MOVED_FROM | IN_DELETE)) {
        ForgetTree(path);
      }
      return;
    }
    if (!Tracked(name)) return;
    if (mask & (IN_DELETE | IN_MOVED_FROM)) {
      Forget(path);
    } else if (mask & (IN_CLOSE_WRITE | IN_MOVED_TO)) {
      Changed(path, true, now);
    } else if (mask & (IN_CREATE | IN_MODIFY)) {
      Changed(path, false, now);
    } else if (mask & IN_ATTRIB) {
      auto c = candidates.find(path);
      const std::optional<Stamp> stamp = StatFile(path);
      auto done = reported.find(path);
      const bool same = stamp && done != reported.end() && done->second == *stamp;
      if (!same) Changed(path, c == candidates.end() || c->second.closed, now);
    }
  }

  // Reads what the kernel has queued, without waiting.
  Status Drain() {
    for (;;) {
      const ssize_t n = read(fd, buffer.data(), buffer.size());
      if (n < 0) {
        if (errno == EINTR) continue;
        if (errno == EAGAIN || errno == EWOULDBLOCK) return Status::Ok();
        return Status::Error(root + ": reading inotify events: " + std::strerror(errno));
      }
      if (n == 0) return Status::Ok();
      const double now = MonotonicSeconds();
      for (ssize_t at = 0; at + static_cast<ssize_t>(sizeof(inotify_event)) <= n;) {
        inotify_event e;
        std::memcpy(&e, buffer.data() + at, sizeof e);
        const char* name = buffer.data() + at + sizeof(inotify_event);
        // The name is NUL-padded to e.len bytes.
        Handle(e.wd, e.mask, e.len > 0 ? std::string(name, strnlen(name, e.len)) : "", now);
        at += static_cast<ssize_t>(sizeof(inotify_event) + e.len);
      }
      for (auto& [path, c] : candidates) c.not_before = 0;  // companions may have changed
    }
  }

  // The companions of `path` present in its folder; `blocked_until` > now when one is still
  // being written (infinity: until its writer closes it).
  std::vector<std::string> Companions(const std::string& path, double now, double& blocked_until) {
    blocked_until = 0;
    std::vector<std::string> found;
    if (options.companions.empty()) return found;
    const fs::path p(path);
    const std::string stem = p.stem().string();
    std::error_code ec;
    fs::directory_iterator it(p.parent_path(), ec);
    for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
      const std::string name = it->path().filename().string();
      const std::string ending = CompanionEnding(name);
      if (ending.empty() || name.size() != stem.size() + ending.size() ||
          name.compare(0, stem.size(), stem) != 0) {
        continue;
      }
      std::error_code type_ec;
      if (!it->is_regular_file(type_ec)) continue;
      const std::string companion = it->path().string();
      auto c = candidates.find(companion);
      if (c != candidates.end()) {
        const double settled =
            c->second.closed ? c->second.last_change + options.settle_s : kInfinity;
        if (settled > now) {
          blocked_until = std::max(blocked_until, settled);
          continue;
        }
      }
      found.push_back(companion);
    }
    std::sort(found.begin(), found.end());
    return found;
  }

  // The complete motion file that changed first, if any; settles companions on the way.
  std::optional<ReadyFile> TakeReady(double now) {
    // Settled companions are done: keep them out of the candidates so they are not re-checked.
    for (auto it = candidates.begin(); it != candidates.end();) {
      const std::string name = fs::path(it->first).filename().string();
      const Candidate& c = it->second;
      if (!IsMotion(name) && c.closed && now >= c.last_change + options.settle_s) {
        const std::optional<Stamp> stamp = StatFile(it->first);
        if (!stamp) {
          it = candidates.erase(it);
          continue;
        }
        if (*stamp == c.stamp) {
          reported[it->first] = *stamp;
          it = candidates.erase(it);
          continue;
        }
        it->second.stamp = *stamp;
        it->second.last_change = now;
      }
      ++it;
    }
    std::vector<std::pair<double, std::string>> due;
    for (const auto& [path, c] : candidates) {
      if (c.closed && now >= c.last_change + options.settle_s && now >= c.not_before &&
          IsMotion(fs::path(path).filename().string())) {
        due.emplace_back(c.last_change, path);
      }
    }
    std::sort(due.begin(), due.end());
    for (const auto& [changed, path] : due) {
      Candidate& c = candidates[path];
      const std::optional<Stamp> stamp = StatFile(path);
      if (!stamp) {
        candidates.erase(path);
        continue;
      }
      if (!(*stamp == c.stamp)) {  // written since the last event (by a writer we did not see)
        c.stamp = *stamp;
        c.last_change = now;
        continue;
      }
      if (auto done = reported.find(path); done != reported.end() && done->second == *stamp) {
        candidates.erase(path);  // closed again without a change: that version was reported
        continue;
      }
      double blocked_until = 0;
      std::vector<std::string> companions = Companions(path, now, blocked_until);
      if (blocked_until > now) {
        c.not_before = blocked_until;
        continue;
      }
      ReadyFile ready;
      ready.path = path;
      ready.relative = path.substr(root.size() + 1);
      ready.size = stamp->size;
      ready.mtime_ns = stamp->mtime_ns;
      ready.companions = std::move(companions);
      reported[path] = *stamp;
      candidates.erase(path);
      ++reported_count;
      return ready;
    }
    return std::nullopt;
  }

  // When the next candidate may become complete without another event; infinity if none.
  double NextDue() const {
    double next = kInfinity;
    for (const auto& [path, c] : candidates) {
      if (!c.closed) continue;
      next = std::min(next, std::max(c.last_change + options.settle_s, c.not_before));
    }
    return next;
  }
};

FolderWatcher::FolderWatcher(std::unique_ptr<State> state) : state_(std::move(state)) {}
FolderWatcher::~FolderWatcher() = default;

Result<std::unique_ptr<FolderWatcher>> FolderWatcher::Open(const WatchFolderOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  std::error_code ec;
  if (!fs::is_directory(options.dir, ec)) {
    return Status::Error(options.dir + ": not a folder");
  }
  auto state = std::make_unique<State>();
  state->options = options;
  state->root = options.dir;
  while (state->root.size() > 1 && state->root.back() == '/') state->root.pop_back();
  state->fd = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
  if (state->fd < 0) {
    const int e = errno;
    if (e == EMFILE) {
      return Status::Error(options.dir +
                           ": cannot watch it, the inotify instance limit is reached (raise "
                           "fs.inotify.max_user_instances with sysctl)");
    }
    return Status::Error(options.dir + ": cannot watch it: inotify: " + std::strerror(e));
  }
  EFASE_RETURN_IF_ERROR(state->AddTree(state->root, true, MonotonicSeconds()));
  return std::unique_ptr<FolderWatcher>(new FolderWatcher(std::move(state)));
}

Result<std::optional<ReadyFile>> FolderWatcher::Next(double timeout_s) {
  State& s = *state_;
  const double deadline = MonotonicSeconds() + std::max(0.0, timeout_s);
  for (;;) {
    EFASE_RETURN_IF_ERROR(s.Drain());
    if (s.gone) return *s.gone;
    const double now = MonotonicSeconds();
    if (std::optional<ReadyFile> ready = s.TakeReady(now)) return ready;
    if (now >= deadline) return std::optional<ReadyFile>();
    // Wake for the next event, the next file due, or the deadline; at least a millisecond.
    const double wake = std::min(deadline, s.NextDue());
    const int wait_ms = static_cast<int>(std::clamp(std::ceil((wake - now) * 1000), 1.0, 1e6));
    pollfd p{s.fd, POLLIN, 0};
    const int r = poll(&p, 1, wait_ms);
    if (r < 0 && errno != EINTR) {
      return Status::Error(s.root + ": waiting for inotify events: " + std::strerror(errno));
    }
  }
}

WatchStatus FolderWatcher::status() const {
  WatchStatus st;
  st.dir = state_->root;
  st.folders = static_cast<int>(state_->dirs.size());
  for (const auto& [path, c] : state_->candidates) {
    if (state_->IsMotion(fs::path(path).filename().string())) ++st.pending;
  }
  st.reported = state_->reported_count;
  st.overflows = state_->overflows;
  return st;
}

}  // namespace efase::devices
