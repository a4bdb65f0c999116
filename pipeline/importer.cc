#include "pipeline/importer.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "align/formats.h"
#include "align/pronounce.h"
#include "base/sha256.h"
#include "base/text.h"
#include "devices/motion_file.h"

#include "pipeline/auto_alignments.h"
#include "pipeline/take_steps.h"

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;
using internal::AlignForIngest;
using internal::ApplyTags;
using internal::AutoAligning;
using internal::CheckAgainstModel;
using internal::ChooseModel;
using internal::FrameSample;
using internal::IngestAlignerOptions;
using internal::MakeRecord;
using internal::NeedsAutoAlignment;
using internal::NonSpeechAlignment;
using internal::Now;
using internal::PronounceForIngest;
using internal::ReadTake;
using internal::SaveModel;
using internal::StageAlignment;
using internal::Stamp;

// A name for one ingest, written into each take's import log entry: after an insert whose answer
// was an error, a take with the same id and content is this ingest's own (the commit went through)
// only when its log names this run; otherwise another ingest wrote it meanwhile.
std::string IngestRunId() {
  std::random_device device;
  const uint64_t bits =
      (static_cast<uint64_t>(device()) << 32) ^ device() ^
      static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  char buf[24];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(bits));
  return buf;
}

bool WrittenByRun(store::Store& store, const std::string& take, const std::string& run) {
  const Result<std::vector<store::LogEntry>> log = store.TakeLog(take);
  if (!log.ok()) return false;
  for (const store::LogEntry& e : *log) {
    if (e.step == "import" && e.message.find("; ingest " + run + ")") != std::string::npos) {
      return true;
    }
  }
  return false;
}

// What the check pass learned of the items, for the passes after it.
struct CheckedItems {
  std::vector<std::string> ids;     // each item's take id (its tags applied)
  std::vector<std::string> hashes;  // SHA-256 of each motion file as read
  std::vector<std::pair<uintmax_t, fs::file_time_type>> stamps;
  std::vector<devices::MarkerLayout> layouts;
  std::vector<std::string> texts;  // of the takes the aligner will align; empty otherwise
  std::map<std::string, FrameSample> samples;  // by actor
  ingest::MarkerCounter counter;
};

// Check pass: every file read and checked before anything is written. Errors name the file and
// say that nothing was written.
Result<CheckedItems> CheckItems(const std::vector<ImportItem>& items, const ImportOptions& o) {
  CheckedItems c;
  const size_t n = items.size();
  c.ids.resize(n);
  c.hashes.resize(n);
  c.stamps.resize(n);
  c.layouts.resize(n);
  c.texts.resize(n);
  std::set<std::string> ids;
  for (size_t i = 0; i < n; ++i) {
    const ImportItem& item = items[i];
    Result<devices::Take> take = ReadTake(item.motion_path);
    if (!take.ok()) return Status::Error(take.message() + "; nothing was written");
    ApplyTags(item, o, *take);
    for (Status st : {devices::CheckIdentifier("take id", take->meta.id),
                      take->meta.sentence_id.empty()
                          ? Status::Ok()
                          : devices::CheckIdentifier("sentence id", take->meta.sentence_id)}) {
      if (!st.ok())
        return Status::Error(item.motion_path + ": " + st.message() + "; nothing was written");
    }
    c.ids[i] = take->meta.id;
    if (NeedsAutoAlignment(item, o)) c.texts[i] = take->meta.text;
    if (!ids.insert(take->meta.id).second) {
      return Status::Error(item.motion_path + ": take id \"" + take->meta.id +
                           "\" is given twice; nothing was written");
    }
    c.layouts[i] = take->layout;
    for (const std::string& extra : {item.audio_path, item.alignment_path}) {
      std::error_code ec;
      if (!extra.empty() && !fs::is_regular_file(extra, ec)) {
        return Status::Error(extra + ": no such file; nothing was written");
      }
    }
    Result<std::string> hash = Sha256OfFile(item.motion_path);
    if (!hash.ok()) return hash.status();
    c.hashes[i] = *hash;
    c.stamps[i] = Stamp(item.motion_path);
    c.samples[take->meta.actor].Add(*take);
    c.counter.Add(*take);
  }
  return c;
}

// The database layout and head model for the items (the stored ones, or chosen from them and
// stored), and every item checked against them.
Status FitModel(store::Store& store,
                const std::vector<ImportItem>& items,
                const CheckedItems& checked,
                const ImportOptions& o,
                ImportReport& report) {
  std::vector<const devices::Take*> sample;  // one sample of frames per actor
  for (const auto& [actor, frames] : checked.samples) sample.push_back(&frames.take());
  bool save_model = false;
  {
    const Status s = ChooseModel(store, sample, checked.counter, o, report, save_model);
    if (!s.ok()) return s.WithContext("choosing the database layout");
  }
  for (size_t i = 0; i < items.size(); ++i) {
    const Status fits = CheckAgainstModel(checked.layouts[i], report.layout, report.head_model);
    if (!fits.ok()) {
      return Status::Error(items[i].motion_path + ": " + fits.message() +
                           " (the database's layout); nothing was written");
    }
  }
  if (save_model) EFASE_RETURN_IF_ERROR(SaveModel(store, report));
  return Status::Ok();
}

// What happens to the items whose content or id is in the store already (or whose content came
// earlier in this ingest): settled before anything is written; nullopt for the others.
Result<std::vector<std::optional<ImportOutcome>>> SettleKnown(store::Store& store,
                                                              const std::vector<ImportItem>& items,
                                                              const CheckedItems& checked) {
  std::vector<std::optional<ImportOutcome>> settled(items.size());
  std::map<std::string, std::string> batch_hashes;  // hash -> id, within this import
  for (size_t i = 0; i < items.size(); ++i) {
    ImportOutcome outcome;
    outcome.path = items[i].motion_path;
    outcome.id = checked.ids[i];
    Result<std::optional<std::string>> same = store.FindByHash(checked.hashes[i]);
    if (!same.ok()) return same.status();
    const auto twin = batch_hashes.find(checked.hashes[i]);
    if (same->has_value() || twin != batch_hashes.end()) {
      outcome.what = ImportOutcome::What::kSkipped;
      outcome.message =
          "same content as take \"" + (same->has_value() ? **same : twin->second) + "\"" +
          (same->has_value() ? " already in the database" : " in this ingest") + "; skipped";
      settled[i] = outcome;
      continue;
    }
    Result<bool> used = store.HasTake(outcome.id);
    if (!used.ok()) return used.status();
    if (*used) {
      outcome.what = ImportOutcome::What::kFailed;
      outcome.message =
          "take id \"" + outcome.id + "\" is already in the database with other content";
      settled[i] = outcome;
      continue;
    }
    batch_hashes[checked.hashes[i]] = outcome.id;
  }
  return settled;
}

// A take read, cleaned, with its attachments (and aligned), ready to be written.
struct Prepared {
  size_t index = 0;
  Result<store::TakeRecord> record = Status::Error("not prepared");
  ingest::CleanStats stats;
  double read_s = 0, clean_s = 0, align_s = 0;
  std::string alignment;       // the stage's alignment as JSON, when it reads and validates
  std::string alignment_note;  // why it did not, for the take's log
  std::string alignment_author = "ingest";
  std::string alignment_description;  // the first revision's; empty: the stage's file
  std::vector<std::string> notes;     // what reading the file tolerated or changed
};

// What every take of one ingest is prepared with.
struct PrepareContext {
  const ImportOptions& options;
  const ImportReport& model;  // the layout and head model
  const CheckedItems& checked;
  const AutoAligning& aligning;
  const std::string& run;
};

// Reads the motion file again (refusing one rewritten since the check pass), cleans it, reads
// its attachments and aligns its speech when it came without an alignment.
Prepared PrepareTake(const ImportItem& item,
                     size_t i,
                     const PrepareContext& c,
                     ingest::CleanScratch& scratch) {
  Prepared p;
  p.index = i;
  try {
    const double t0 = Now();
    Result<devices::Take> take = ReadTake(item.motion_path);
    if (take.ok() && Stamp(item.motion_path) != c.checked.stamps[i]) {
      // The hash is of what the check pass read: a file rewritten since is not that.
      take =
          Status::Error(item.motion_path + ": the file changed during the ingest; ingest it again");
    }
    const double t1 = Now();
    p.read_s = t1 - t0;
    if (!take.ok()) {
      p.record = take.status();
    } else {
      p.notes = take->warnings;
      ApplyTags(item, c.options, *take);
      p.record =
          MakeRecord(std::move(*take), c.checked.hashes[i], c.model, c.options, scratch, p.stats);
      if (!p.record.ok()) p.record = p.record.status().WithContext(item.motion_path);
    }
    p.clean_s = Now() - t1;
    if (p.record.ok()) {
      p.record->log.insert(p.record->log.begin(),
                           {"",
                            "import",
                            "from " + item.motion_path + " (sha256 " + c.checked.hashes[i] +
                                "; ingest " + c.run + ")"});
      for (size_t k = 0; k < p.notes.size(); ++k) {
        p.record->log.insert(p.record->log.begin() + 1 + static_cast<long>(k),
                             {"", "read", p.notes[k]});
      }
      for (const auto& [kind, path] :
           {std::pair<store::AttachmentKind, std::string>{store::AttachmentKind::kAudio,
                                                          item.audio_path},
            std::pair<store::AttachmentKind, std::string>{store::AttachmentKind::kAlignment,
                                                          item.alignment_path}}) {
        if (path.empty()) continue;
        Result<std::vector<uint8_t>> bytes = ReadFileBytes(path);
        if (!bytes.ok()) {
          p.record = bytes.status();
          break;
        }
        if (kind == store::AttachmentKind::kAlignment)
          StageAlignment(*bytes, path, *p.record, p.alignment, p.alignment_note);
        p.record->attachments.push_back(
            {kind, fs::path(path).filename().string(), std::move(*bytes)});
      }
    }
    if (p.record.ok() && p.alignment.empty() && item.alignment_path.empty() &&
        !item.nonspeech.empty()) {
      NonSpeechAlignment(
          item.nonspeech, *p.record, p.alignment, p.alignment_description, p.alignment_note);
    }
    if (p.record.ok() && c.aligning.pronunciations[i]) {
      const double t2 = Now();
      AlignForIngest(*c.aligning.pronunciations[i],
                     c.aligning.options,
                     *p.record,
                     p.alignment,
                     p.alignment_author,
                     p.alignment_description,
                     p.alignment_note);
      p.align_s = Now() - t2;
    }
  } catch (const std::exception& e) {  // out of memory on a huge take, say
    p.record = Status::Error(item.motion_path + ": " + e.what());
  }
  return p;
}

// Writes a prepared take in its own transaction and says what came of it.
ImportOutcome WriteTake(store::Store& store,
                        const ImportItem& item,
                        const std::string& hash,
                        const std::string& run,
                        Prepared& p,
                        ImportReport& report) {
  ImportOutcome outcome;
  outcome.path = item.motion_path;
  outcome.stats = p.stats;
  outcome.notes = p.notes;
  if (!p.record.ok()) {
    outcome.what = ImportOutcome::What::kFailed;
    outcome.message = p.record.message();
    return outcome;
  }
  const double t = Now();
  const int64_t frames = p.record->frames();
  // The stage's alignment becomes the take's first revision for the linguists, written with the
  // take.
  if (!p.alignment.empty()) {
    // (The file's name as one printable line: a description is one line.)
    p.record->first_alignment = store::TakeRecord::FirstAlignment{
        p.alignment_author,
        !p.alignment_description.empty()
            ? p.alignment_description
            : "the stage's automatic alignment (" +
                  Printable(fs::path(item.alignment_path).filename().string(), 200) + ")",
        p.alignment};
  }
  if (!p.alignment_note.empty()) p.record->log.push_back({"", "alignment", p.alignment_note});
  const Status written = store.InsertTake(*p.record);
  report.write_s += Now() - t;
  if (written.ok()) {
    outcome.what = ImportOutcome::What::kIngested;
    report.frames += frames;
    if (p.alignment_author == kAutoAlignAuthor) {
      outcome.alignment = p.alignment_note;
      ++report.auto_aligned;
    } else if (p.alignment_note.rfind("not aligned automatically", 0) == 0) {
      outcome.alignment = p.alignment_note;
      ++report.not_auto_aligned;
    }
  } else if (const auto twin = store.FindByHash(hash); twin.ok() && twin->has_value() &&
                                                       **twin == p.record->meta.id &&
                                                       WrittenByRun(store, **twin, run)) {
    // The commit went through but its answer was lost (a dropped connection).
    outcome.what = ImportOutcome::What::kIngested;
    report.frames += frames;
  } else if (twin.ok() && twin->has_value()) {
    // Another ingest (another stage, say) wrote the same content since the check pass.
    outcome.what = ImportOutcome::What::kSkipped;
    outcome.message =
        "same content as take \"" + **twin + "\", written meanwhile by another ingest; skipped";
  } else {
    outcome.what = ImportOutcome::What::kFailed;
    outcome.message = written.message();
  }
  return outcome;
}

void Count(const ImportOutcome& outcome, ImportReport& report) {
  switch (outcome.what) {
    case ImportOutcome::What::kIngested:
      ++report.ingested;
      break;
    case ImportOutcome::What::kSkipped:
      ++report.skipped;
      break;
    case ImportOutcome::What::kFailed:
      ++report.failed;
      break;
  }
}

// Takes prepared by a worker thread, handed over in order: at most a few wait, so the worker
// reads and cleans the next takes while the caller writes the previous ones. However the ingest
// ends, the worker is told to stop and joined.
class PreparedQueue {
 public:
  PreparedQueue() = default;
  PreparedQueue(const PreparedQueue&) = delete;
  PreparedQueue& operator=(const PreparedQueue&) = delete;
  ~PreparedQueue() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      cancelled_ = true;
      cv_.notify_all();
    }
    if (worker_.joinable()) worker_.join();
  }

  // Runs `prepare(i)` on the worker for each i in `indices`, in order.
  void Start(std::vector<size_t> indices, std::function<Prepared(size_t)> prepare) {
    worker_ = std::thread([this, indices = std::move(indices), prepare = std::move(prepare)] {
      for (size_t i : indices) {
        Prepared p = prepare(i);
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [&] { return ready_.size() < kQueue || cancelled_; });
        if (cancelled_) return;
        ready_.push_back(std::move(p));
        cv_.notify_all();
      }
    });
  }

  // The next prepared take (waits for it).
  Prepared Next() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return !ready_.empty(); });
    Prepared p = std::move(ready_.front());
    ready_.pop_front();
    cv_.notify_all();
    return p;
  }

 private:
  static constexpr size_t kQueue = 3;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Prepared> ready_;
  bool cancelled_ = false;
  std::thread worker_;
};

}  // namespace

Result<ImportReport> ImportTakes(store::Store& store,
                                 const std::vector<ImportItem>& items,
                                 const ImportOptions& o,
                                 const ImportProgress& progress) {
  EFASE_RETURN_IF_ERROR(o.clean.Check());
  ImportReport report;
  const std::string run = IngestRunId();
  const double start = Now();
  if (items.empty()) return Status::Error("nothing to ingest");
  Result<CheckedItems> checked = CheckItems(items, o);
  if (!checked.ok()) return checked.status();
  report.check_s = Now() - start;
  EFASE_RETURN_IF_ERROR(FitModel(store, items, *checked, o, report));
  Result<std::vector<std::optional<ImportOutcome>>> settled = SettleKnown(store, items, *checked);
  if (!settled.ok()) return settled.status();
  AutoAligning aligning = PronounceForIngest(checked->texts, o, report);
  if (o.auto_align) aligning.options = IngestAlignerOptions(store, report);
  // Write pass, two stages: a worker reads and cleans the takes (and reads their attachments,
  // aligning their speech when they came without an alignment) while this thread writes the
  // previous ones, each in its own transaction.
  const PrepareContext context{o, report, *checked, aligning, run};
  std::vector<size_t> to_write;
  for (size_t i = 0; i < items.size(); ++i) {
    if (!(*settled)[i]) to_write.push_back(i);
  }
  PreparedQueue queue;
  auto scratch = std::make_shared<ingest::CleanScratch>();
  queue.Start(to_write, [&items, &context, scratch](size_t i) {
    return PrepareTake(items[i], i, context, *scratch);
  });
  for (size_t i = 0; i < items.size(); ++i) {
    ImportOutcome outcome;
    if ((*settled)[i]) {
      outcome = *(*settled)[i];
    } else {
      Prepared p = queue.Next();
      EFASE_CHECK(p.index == i) << "prepared take " << p.index << " out of order at " << i;
      report.read_s += p.read_s;
      report.clean_s += p.clean_s;
      report.align_s += p.align_s;
      outcome = WriteTake(store, items[i], checked->hashes[i], run, p, report);
      outcome.id = checked->ids[i];
    }
    Count(outcome, report);
    report.takes.push_back(outcome);
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(items.size()), outcome);
  }
  report.total_s = Now() - start;
  return report;
}

namespace {

// The log line of a take recorded live: its recording and the gaps it has.
std::string RecordedNote(int64_t recording, const std::vector<store::RecordingGap>& gaps) {
  std::string gap_text = std::to_string(gaps.size()) + " gap(s)";
  for (const store::RecordingGap& g : gaps) {
    gap_text += "; frames " + std::to_string(g.first) + ".." +
                std::to_string(g.first + g.frames - 1) + " missing: " + g.reason;
  }
  return "recorded live (recording " + std::to_string(recording) + "), " + gap_text;
}

// Aligns a recorded take's speech to the text the technician typed, as its revision 1; returns
// the line its log gets.
std::string AlignRecording(store::Store& store, store::TakeRecord& record) {
  std::string json, author, description, note;
  ImportReport unused;
  AlignForIngest(align::Pronounce(record.meta.text),
                 IngestAlignerOptions(store, unused),
                 record,
                 json,
                 author,
                 description,
                 note);
  if (!json.empty())
    record.first_alignment = store::TakeRecord::FirstAlignment{author, description, json};
  if (!note.empty()) record.log.push_back({"", "alignment", note});
  return note;
}

}  // namespace

Result<ImportOutcome> ImportRecording(store::Store& store,
                                      int64_t recording,
                                      const ImportOptions& o,
                                      std::vector<store::Attachment> attachments) {
  std::vector<store::RecordingGap> gaps;
  Result<devices::Take> take = store.LoadRecording(recording, &gaps);
  if (!take.ok()) return take.status();
  Result<std::vector<store::RecordingSummary>> list = store.ListRecordings();
  if (!list.ok()) return list.status();
  for (const store::RecordingSummary& r : *list) {
    if (r.id == recording && r.state == store::RecordingState::kIngested) {
      return Status::Error("recording " + std::to_string(recording) + " is already ingested");
    }
  }
  if (take->frames() == 0) {
    return Status::Error("recording " + std::to_string(recording) + " has no frames");
  }
  if (take->meta.id.empty()) take->meta.id = "rec" + std::to_string(recording);
  if (take->meta.source_path.empty())
    take->meta.source_path = "recording " + std::to_string(recording);
  ImportReport model;
  EFASE_RETURN_IF_ERROR(devices::Validate(*take));
  if (!(take->meta.rate_hz > 0)) {
    return Status::Error("recording " + std::to_string(recording) + " has no frame rate");
  }
  ingest::MarkerCounter counter;
  counter.Add(*take);
  bool save_model = false;
  EFASE_RETURN_IF_ERROR(ChooseModel(store, {&*take}, counter, o, model, save_model));
  EFASE_RETURN_IF_ERROR(CheckAgainstModel(take->layout, model.layout, model.head_model));
  if (save_model) EFASE_RETURN_IF_ERROR(SaveModel(store, model));
  const std::string hash = Sha256Hex(take->xyz.data(), take->xyz.size() * sizeof(float));
  Result<std::optional<std::string>> same = store.FindByHash(hash);
  if (!same.ok()) return same.status();
  ImportOutcome outcome;
  outcome.id = take->meta.id;
  outcome.path = take->meta.source_path;
  if (same->has_value()) {
    // Already there (an earlier ingest of this recording stopped before marking it).
    EFASE_RETURN_IF_ERROR(store.SetRecordingState(recording, store::RecordingState::kIngested));
    outcome.what = ImportOutcome::What::kSkipped;
    outcome.id = **same;
    outcome.message = "same content as take \"" + **same + "\" already in the database; skipped";
    return outcome;
  }
  ingest::CleanScratch scratch;
  Result<store::TakeRecord> record =
      MakeRecord(std::move(*take), hash, model, o, scratch, outcome.stats);
  if (!record.ok()) return record.status();
  record->log.insert(record->log.begin(), {"", "record", RecordedNote(recording, gaps)});
  for (store::Attachment& a : attachments) record->attachments.push_back(std::move(a));
  // The stage's speech and the text the technician typed: the aligner's revision 1.
  const bool has_audio = std::any_of(
      record->attachments.begin(), record->attachments.end(), [](const store::Attachment& a) {
        return a.kind == store::AttachmentKind::kAudio;
      });
  if (o.auto_align && has_audio && !record->meta.text.empty()) {
    outcome.alignment = AlignRecording(store, *record);
  }
  EFASE_RETURN_IF_ERROR(store.InsertTake(*record));
  EFASE_RETURN_IF_ERROR(store.SetRecordingState(recording, store::RecordingState::kIngested));
  outcome.what = ImportOutcome::What::kIngested;
  return outcome;
}

Result<devices::Take> ExportTake(store::Store& store, const std::string& id, bool clean) {
  store::LoadParts parts;
  parts.raw = !clean;
  parts.clean = clean;
  parts.poses = false;
  parts.attachments = false;
  Result<store::TakeRecord> r = store.LoadTake(id, parts);
  if (!r.ok()) return r.status();
  devices::Take take;
  take.meta = r->meta;
  take.units = "mm";
  take.first_frame = r->first_frame;
  if (clean) {
    if (r->state != store::TakeState::kClean || r->clean.empty()) {
      return Status::Error("take \"" + id + "\" has no clean frames");
    }
    Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
    if (!layout.ok()) return layout.status();
    if (!layout->has_value()) return Status::Error("the database has no layout");
    take.layout = **layout;
    take.xyz = std::move(r->clean);
  } else {
    take.layout = r->raw_layout;
    take.xyz = std::move(r->raw);
  }
  return take;
}

}  // namespace efase::pipeline
