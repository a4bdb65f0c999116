#pragma once

// Watching the folder a capture program (VICON Nexus and the like) writes its takes into. The
// watcher follows the folder with inotify and reports each motion file once it is complete:
// closed after writing (or renamed into the folder, or already there when the watch began) and
// unchanged in size and modification time for a settling time since, with none of its companion
// files (the WAV, the alignment, the tags beside it, same stem) still being written. A file that
// is still open for writing, or written again within the settling time, is never reported, so a
// reader never sees half a file. Temporary names (dot files, "~", ".tmp", ".part") are ignored
// until they are renamed to their final name.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::devices {

struct WatchFolderOptions {
  std::string dir;
  // Subfolders too (a capture program's session folders), also those created while watching.
  bool recursive = true;
  // How long a file must stay unchanged after its last write before it counts as complete, s.
  double settle_s = 1.0;
  // The files reported (lower-case extensions, with the dot; matched case-insensitively).
  std::vector<std::string> extensions = {".c3d", ".trc"};
  // Files beside a reported one, named its stem and one of these endings (lower-case, matched
  // case-insensitively), that come with it: it waits for them while they are being written, and
  // they are listed with it.
  std::vector<std::string> companions = {".wav", ".lab", ".textgrid", ".txt", ".tags.json"};

  Status Check() const;
};

// A complete file.
struct ReadyFile {
  std::string path;                     // dir / the path below it
  std::string relative;                 // below dir, '/' separated ("Session 1/Trial01.c3d")
  int64_t size = 0;                     // bytes
  int64_t mtime_ns = 0;                 // modification time, ns since the epoch
  std::vector<std::string> companions;  // complete companions present, their paths, sorted
};

struct WatchStatus {
  std::string dir;
  int folders = 0;        // folders watched (dir and, when recursive, its subfolders)
  int pending = 0;        // files seen and not complete yet
  int64_t reported = 0;   // files reported so far
  int64_t overflows = 0;  // times the kernel's event queue overflowed (each: a rescan)
};

class FolderWatcher {
 public:
  // Starts watching and takes every file already in the folder as a candidate (complete at once
  // when its modification time is older than the settling time). Errors: not a folder, the
  // inotify limits reached (named, with the sysctl to raise).
  static Result<std::unique_ptr<FolderWatcher>> Open(const WatchFolderOptions& options);
  ~FolderWatcher();
  FolderWatcher(const FolderWatcher&) = delete;
  FolderWatcher& operator=(const FolderWatcher&) = delete;

  // The next complete motion file, oldest change first; nullopt when none is complete within
  // `timeout_s`. Each version of a file is reported once: a file written again later is
  // reported again once it settles. Errors: the folder was removed or moved away.
  Result<std::optional<ReadyFile>> Next(double timeout_s);

  WatchStatus status() const;

 private:
  struct State;
  explicit FolderWatcher(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// Whether `name` (a file name, no folder) is a temporary one a writer renames later.
bool IsTemporaryName(const std::string& name);

}  // namespace efase::devices
