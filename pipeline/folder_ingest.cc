#include "pipeline/folder_ingest.h"

#include <cctype>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "base/clock.h"
#include "base/text.h"
#include "devices/take.h"

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A take id from the path below the watched folder: its folders and stem joined by '_', every
// character but letters, digits, '-', '_' and '.' made '_' (ids end up in URLs and file names).
std::string IdFromRelative(const std::string& relative) {
  fs::path p(relative);
  std::string id;
  for (const fs::path& part : p.parent_path()) {
    if (!part.empty()) id += part.string() + "_";
  }
  id += p.stem().string();
  return devices::IdentifierFrom(id);
}

bool EndsWithLower(const std::string& path, const std::string& ending) {
  const std::string lower = Lower(fs::path(path).filename().string());
  return lower.size() >= ending.size() &&
         lower.compare(lower.size() - ending.size(), ending.size(), ending) == 0;
}

}  // namespace

struct FolderIngest::State {
  store::Store* store = nullptr;
  FolderIngestOptions options;
  std::unique_ptr<devices::FolderWatcher> watcher;
  store::WatchFolderRecord record;
  FolderIngestCounts counts;
  double next_heartbeat = 0;

  // The item for a complete file: its companions and tags.
  Result<ImportItem> Item(const devices::ReadyFile& ready) const {
    ImportItem item;
    item.motion_path = ready.path;
    item.tags = options.tags;
    std::string lab, textgrid;
    for (const std::string& c : ready.companions) {
      if (EndsWithLower(c, ".wav")) {
        item.audio_path = c;
      } else if (EndsWithLower(c, ".lab")) {
        lab = c;
      } else if (EndsWithLower(c, ".textgrid")) {
        textgrid = c;
      } else if (EndsWithLower(c, ".txt")) {
        Result<std::string> text = ReadSentenceFile(c);
        if (!text.ok()) return text.status();
        if (item.tags.text.empty()) item.tags.text = *text;
      } else if (EndsWithLower(c, ".tags.json")) {
        Result<devices::TakeMetadata> tags = ReadTagsFile(c, &item.nonspeech);
        if (!tags.ok()) return tags.status();
        const devices::TakeMetadata& t = *tags;
        if (!t.id.empty()) item.tags.id = t.id;
        if (!t.sentence_id.empty()) item.tags.sentence_id = t.sentence_id;
        if (!t.text.empty()) item.tags.text = t.text;
        if (t.emotion) item.tags.emotion = t.emotion;
        if (!t.actor.empty()) item.tags.actor = t.actor;
        if (!t.session.empty()) item.tags.session = t.session;
      }
    }
    item.alignment_path = !lab.empty() ? lab : textgrid;
    if (item.tags.id.empty()) item.tags.id = IdFromRelative(ready.relative);
    return item;
  }

  Status Heartbeat(bool force) {
    const double now = Now();
    if (!force && now < next_heartbeat) return Status::Ok();
    next_heartbeat = now + options.heartbeat_s;
    return store->RecordWatchFolder(record);
  }
};

FolderIngest::FolderIngest(std::unique_ptr<State> state) : state_(std::move(state)) {}

FolderIngest::~FolderIngest() {
  state_->record.stopped = UtcNow();
  (void)state_->store->RecordWatchFolder(state_->record);
}

Result<std::unique_ptr<FolderIngest>> FolderIngest::Start(store::Store& store,
                                                          const FolderIngestOptions& options) {
  if (!(options.heartbeat_s > 0)) return Status::Error("the heartbeat interval must be > 0 s");
  auto state = std::make_unique<State>();
  state->store = &store;
  state->options = options;
  std::error_code ec;
  const fs::path absolute = fs::absolute(options.folder.dir, ec);
  if (ec) return Status::Error(options.folder.dir + ": " + ec.message());
  std::string dir = absolute.lexically_normal().string();
  while (dir.size() > 1 && dir.back() == '/') dir.pop_back();
  state->options.folder.dir = dir;
  Result<std::unique_ptr<devices::FolderWatcher>> watcher =
      devices::FolderWatcher::Open(state->options.folder);
  if (!watcher.ok()) return watcher.status();
  state->watcher = std::move(watcher).value();
  state->record.folder = dir;
  state->record.host = HostName();
  state->record.pid = getpid();
  state->record.started = UtcNow();
  EFASE_RETURN_IF_ERROR(state->Heartbeat(true));
  return std::unique_ptr<FolderIngest>(new FolderIngest(std::move(state)));
}

Result<std::optional<FolderIngestEvent>> FolderIngest::Next(double timeout_s) {
  State& s = *state_;
  const double deadline = Now() + timeout_s;
  for (;;) {
    EFASE_RETURN_IF_ERROR(s.Heartbeat(false));
    const double left = deadline - Now();
    Result<std::optional<devices::ReadyFile>> ready =
        s.watcher->Next(std::min(std::max(0.0, left), s.options.heartbeat_s));
    if (!ready.ok()) return ready.status();
    if (!ready->has_value()) {
      if (Now() >= deadline) return std::optional<FolderIngestEvent>();
      continue;
    }
    const devices::ReadyFile& file = **ready;
    Result<std::optional<store::WatchedFile>> before = s.store->FindWatchedFile(file.path);
    if (!before.ok()) return before.status();
    if (*before && (*before)->size == file.size && (*before)->mtime_ns == file.mtime_ns) {
      ++s.counts.done_before;
      if ((*before)->outcome == store::WatchOutcome::kFailed) ++s.counts.failed_before;
      continue;
    }
    const double start = Now();
    FolderIngestEvent event;
    event.companions = file.companions;
    ImportOutcome& outcome = event.outcome;
    outcome.path = file.path;
    Result<ImportItem> item = s.Item(file);
    if (!item.ok()) {
      outcome.what = ImportOutcome::What::kFailed;
      outcome.message = item.message();
    } else {
      outcome.id = item->tags.id;
      Result<ImportReport> report = ImportTakes(*s.store, {*item}, s.options.import);
      if (!report.ok()) {
        outcome.what = ImportOutcome::What::kFailed;
        std::string message = report.message();
        // One file: "nothing was written" is all of it, and its name is in the message.
        const std::string tail = "; nothing was written";
        if (message.size() > tail.size() &&
            message.compare(message.size() - tail.size(), tail.size(), tail) == 0) {
          message.resize(message.size() - tail.size());
        }
        outcome.message = message;
      } else {
        outcome = report->takes.at(0);
      }
    }
    if (const size_t nl = outcome.message.find('\n'); nl != std::string::npos) {
      outcome.message.resize(nl);
    }
    // The reader and the import both name the file: once is enough.
    const std::string twice = file.path + ": " + file.path;
    while (outcome.message.rfind(twice, 0) == 0) outcome.message.erase(0, file.path.size() + 2);
    event.seconds = Now() - start;
    store::WatchedFile ledger;
    ledger.path = file.path;
    ledger.folder = s.record.folder;
    ledger.size = file.size;
    ledger.mtime_ns = file.mtime_ns;
    ledger.take = outcome.what == ImportOutcome::What::kFailed ? "" : outcome.id;
    ledger.message = outcome.message;
    switch (outcome.what) {
      case ImportOutcome::What::kIngested:
        ledger.outcome = store::WatchOutcome::kIngested;
        ++s.counts.ingested;
        break;
      case ImportOutcome::What::kSkipped:
        ledger.outcome = store::WatchOutcome::kSkipped;
        ++s.counts.skipped;
        break;
      case ImportOutcome::What::kFailed:
        ledger.outcome = store::WatchOutcome::kFailed;
        ++s.counts.failed;
        break;
    }
    EFASE_RETURN_IF_ERROR(s.store->RecordWatchedFile(ledger));
    return std::optional<FolderIngestEvent>(std::move(event));
  }
}

const std::string& FolderIngest::folder() const { return state_->record.folder; }
FolderIngestCounts FolderIngest::counts() const { return state_->counts; }
devices::WatchStatus FolderIngest::watch_status() const { return state_->watcher->status(); }

}  // namespace efase::pipeline
