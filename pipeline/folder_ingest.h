#pragma once

// Ingesting takes while a capture program writes them into a folder: a FolderWatcher
// (devices/watch_folder.h) reports each motion file once it is complete, with the files beside
// it of the same stem (<stem>.wav the audio, <stem>.lab or <stem>.TextGrid the stage's alignment,
// <stem>.tags.json the take's tags), and it is ingested like `efase ingest FILE`. The store's
// ledger keeps what was done with each version of each file, so a watcher started again does
// not ingest a file twice, and a file that failed is not tried again until it changes. A file
// that fails is reported and left where it is; the others go on.
//
// <stem>.tags.json: {"id", "sentence", "text", "emotion", "actor", "session"}, each optional;
// it wins over the tags given to every take. Without an id the take's id is the stem, prefixed
// by its subfolders below the watched folder ("Session 1/Trial01.c3d" -> "Session_1_Trial01").

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/watch_folder.h"

#include "pipeline/importer.h"
#include "store/store.h"

namespace efase::pipeline {

struct FolderIngestOptions {
  devices::WatchFolderOptions folder;
  ImportOptions import;
  devices::TakeMetadata tags;  // for every take: sentence, text, emotion, actor, session
  double heartbeat_s = 5;      // how often the folder's row in the store is renewed
};

// What came of one complete file.
struct FolderIngestEvent {
  ImportOutcome outcome;                // what, path, id, message (one line), cleaning stats
  std::vector<std::string> companions;  // the files that came with it
  double seconds = 0;                   // reading, cleaning and storing it
};

struct FolderIngestCounts {
  int64_t ingested = 0, skipped = 0, failed = 0;
  int64_t done_before = 0;    // files the ledger had, unchanged: left alone
  int64_t failed_before = 0;  // of those, ones that had failed
};

class FolderIngest {
 public:
  // Starts watching `options.folder.dir` and records the folder in the store (host, process).
  // Errors: the watcher's (not a folder, inotify limits), the store's.
  static Result<std::unique_ptr<FolderIngest>> Start(store::Store& store,
                                                     const FolderIngestOptions& options);
  // Marks the folder as no longer watched.
  ~FolderIngest();
  FolderIngest(const FolderIngest&) = delete;
  FolderIngest& operator=(const FolderIngest&) = delete;

  // Waits up to `timeout_s` for the next complete file not done before and ingests it; nullopt
  // when none came. Errors: the folder went away, the store failing to keep the ledger.
  Result<std::optional<FolderIngestEvent>> Next(double timeout_s);

  const std::string& folder() const;  // absolute
  FolderIngestCounts counts() const;
  devices::WatchStatus watch_status() const;

 private:
  struct State;
  explicit FolderIngest(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace efase::pipeline
