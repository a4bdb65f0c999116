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

namespace efase::pipeline {
namespace {

namespace fs = std::filesystem;
using ingest::HeadModel;

constexpr const char* kHeadModelKey = "head_model";
// Frames kept from the check pass to choose the layout and the head model: enough for both,
// from every take (so every emotion's expressions are in), without holding a session in memory.
constexpr int64_t kModelFrames = 8000;

// Every `stride`-th frame of all takes seen, in the first take's layout (a marker a take lacks
// is missing there); when it holds 2 × kModelFrames, every other frame goes and the stride
// doubles, so it stays an even sample of everything added.
class FrameSample {
 public:
  void Add(const devices::Take& take) {
    if (sample_.layout.names.empty()) {
      sample_.layout = take.layout;
      sample_.meta.rate_hz = take.meta.rate_hz;
    }
    const int m = sample_.layout.size();
    std::vector<int> where(static_cast<size_t>(m), -1);
    for (int i = 0; i < m; ++i) {
      const std::optional<int> at = take.layout.Find(sample_.layout.names[static_cast<size_t>(i)]);
      if (at) where[static_cast<size_t>(i)] = *at;
    }
    for (int64_t f = 0; f < take.frames(); ++f, ++seen_) {
      if (seen_ % stride_ != 0) continue;
      const float* row = take.frame(f);
      for (int i = 0; i < m; ++i) {
        const int at = where[static_cast<size_t>(i)];
        for (int k = 0; k < 3; ++k) {
          sample_.xyz.push_back(at < 0 ? std::numeric_limits<float>::quiet_NaN() : row[3 * at + k]);
        }
      }
      if (sample_.frames() >= 2 * kModelFrames) Halve();
    }
  }
  const devices::Take& take() const { return sample_; }

 private:
  void Halve() {
    const size_t per = static_cast<size_t>(sample_.markers()) * 3;
    const int64_t n = sample_.frames();
    for (int64_t f = 0; 2 * f < n; ++f) {
      std::copy_n(sample_.xyz.begin() + static_cast<std::ptrdiff_t>(2 * f * per),
                  per,
                  sample_.xyz.begin() + static_cast<std::ptrdiff_t>(f * per));
    }
    sample_.xyz.resize(static_cast<size_t>((n + 1) / 2) * per);
    stride_ *= 2;
  }

  devices::Take sample_;
  int64_t stride_ = 1;
  int64_t seen_ = 0;
};

double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A file's size and modification time, to notice a file rewritten while it is ingested.
std::pair<uintmax_t, fs::file_time_type> Stamp(const std::string& path) {
  std::error_code ec;
  const uintmax_t size = fs::file_size(path, ec);
  const fs::file_time_type time = fs::last_write_time(path, ec);
  return {size, time};
}

// Reads a motion file into millimetres and checks what the store and cleaning rely on.
Result<devices::Take> ReadTake(const std::string& path) {
  Result<devices::Take> take = devices::ReadMotionFile(path);
  if (!take.ok()) return take.status().WithContext(path);
  EFASE_RETURN_IF_ERROR(devices::ConvertToMillimetres(*take).WithContext(path));
  EFASE_RETURN_IF_ERROR(devices::Validate(*take).WithContext(path));
  if (take->markers() == 0) return Status::Error(path + ": the file has no markers");
  if (take->frames() == 0) return Status::Error(path + ": the take has no frames");
  if (!(take->meta.rate_hz > 0)) return Status::Error(path + ": the file gives no frame rate");
  // A sample with any coordinate not finite is missing as a whole (NaN = missing, in all three).
  for (size_t i = 0; i < take->xyz.size(); i += 3) {
    float* v = take->xyz.data() + i;
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
      v[0] = v[1] = v[2] = std::numeric_limits<float>::quiet_NaN();
    }
  }
  return take;
}

// Tags from the item over what the file says.
void ApplyTags(const ImportItem& item, const ImportOptions& o, devices::Take& take) {
  devices::TakeMetadata& m = take.meta;
  const devices::TakeMetadata& t = item.tags;
  m.id = t.id.empty() ? devices::IdentifierFrom(fs::path(item.motion_path).stem().string()) : t.id;
  if (!t.sentence_id.empty()) m.sentence_id = t.sentence_id;
  if (!t.text.empty()) m.text = t.text;
  if (t.emotion) m.emotion = t.emotion;
  if (!t.actor.empty()) m.actor = t.actor;
  if (!t.session.empty()) m.session = t.session;
  if (m.actor.empty()) m.actor = o.actor;
  if (m.session.empty()) m.session = o.session;
  m.source_path = item.motion_path;
}

std::string CleanSummary(const ingest::CleanStats& s) {
  char line[512];
  std::snprintf(line,
                sizeof line,
                "%lld frames; head pose fitted to rigid markers (RMS %.3f mm, %lld frames "
                "interpolated, %lld rigid samples discounted); %lld swaps repaired; %lld spike "
                "samples removed; %lld samples filled by spline, %lld from neighbours; %lld left "
                "missing",
                static_cast<long long>(s.frames),
                s.pose_rms_mm,
                static_cast<long long>(s.pose_interpolated),
                static_cast<long long>(s.rigid_outliers),
                static_cast<long long>(s.swaps_repaired),
                static_cast<long long>(s.spike_samples),
                static_cast<long long>(s.spline_samples),
                static_cast<long long>(s.neighbour_samples),
                static_cast<long long>(s.excluded_samples));
  return line;
}

// The database layout and head model: the stored ones, or chosen now from `sample` and `counter`
// (in memory: SaveModel stores them once every take is known to fit). A database left with one
// of the two (a process stopped between the two writes) gets the other.
Status ChooseModel(store::Store& store,
                   const std::vector<const devices::Take*>& sample,
                   const ingest::MarkerCounter& counter,
                   const ImportOptions& o,
                   ImportReport& report,
                   bool& save) {
  Result<std::optional<devices::MarkerLayout>> layout = store.Layout();
  if (!layout.ok()) return layout.status();
  Result<std::optional<std::string>> model_json = store.GetSetting(kHeadModelKey);
  if (!model_json.ok()) return model_json.status();
  save = !layout->has_value() || !model_json->has_value();
  if (model_json->has_value()) {
    Result<HeadModel> model = HeadModel::FromJson(**model_json);
    if (!model.ok()) return model.status().WithContext(store.path());
    report.head_model = std::move(*model);
  } else {
    Result<HeadModel> model = ingest::BuildHeadModel(sample, o.head);
    if (!model.ok()) return model.status();
    report.head_model = std::move(*model);
  }
  if (layout->has_value()) {
    report.layout = **layout;
  } else {
    ingest::MarkerSelectionOptions select = o.markers;
    select.always_keep.insert(
        select.always_keep.end(), report.head_model.rigid.begin(), report.head_model.rigid.end());
    Result<ingest::MarkerSelection> chosen = counter.Select(select);
    if (!chosen.ok()) return chosen.status();
    report.created_layout = true;
    report.markers = chosen->markers;
    report.layout = chosen->layout;
  }
  return Status::Ok();
}

Status SaveModel(store::Store& store, const ImportReport& report) {
  EFASE_RETURN_IF_ERROR(store.SetLayout(report.layout));
  return store.PutSetting(kHeadModelKey, report.head_model.ToJson());
}

// Checks that a take with markers `take` can be cleaned into `layout` with `model`.
Status CheckAgainstModel(const devices::MarkerLayout& take,
                         const devices::MarkerLayout& layout,
                         const HeadModel& model) {
  for (const std::string& name : layout.names) {
    if (!take.Find(name)) {
      return Status::Error("marker \"" + name +
                           "\" of the database layout is not in the take (it has " +
                           std::to_string(take.size()) + " markers)");
    }
  }
  for (const std::string& name : model.rigid) {
    if (!take.Find(name)) {
      return Status::Error("rigid marker \"" + name + "\" of the head model is not in the take");
    }
  }
  return Status::Ok();
}

// The stage's alignment file of a take, read and validated against the take's duration: JSON
// text for the first revision, or why not.
void StageAlignment(const std::vector<uint8_t>& bytes,
                    const std::string& path,
                    const store::TakeRecord& take,
                    std::string& json,
                    std::string& note) {
  Result<align::ReadResult> r = align::ReadAlignment(
      std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), path);
  std::vector<align::Problem> problems;
  if (r.ok()) {
    problems = r->problems;
    if (problems.empty() && take.meta.rate_hz > 0) {
      align::ValidateOptions v;
      v.duration_s = static_cast<double>(take.frames()) / take.meta.rate_hz;
      v.tolerance_s = 1.0 / take.meta.rate_hz;
      problems = align::Validate(r->alignment, v);
    }
  }
  if (!r.ok()) {
    note = "the stage's alignment was not read: " + r.message();
  } else if (!problems.empty()) {
    note = "the stage's alignment was not kept as a revision: " +
           align::FormatProblems(path, problems);
    if (const size_t nl = note.find('\n'); nl != std::string::npos) note.resize(nl);
  } else {
    json = align::WriteAlignment(r->alignment, align::AlignFormat::kJson);
  }
}

// Cleans a take and makes its record.
Result<store::TakeRecord> MakeRecord(devices::Take take,
                                     const std::string& hash,
                                     const ImportReport& model,
                                     const ImportOptions& o,
                                     ingest::CleanScratch& scratch,
                                     ingest::CleanStats& stats) {
  Result<ingest::CleanTake> clean =
      ingest::Clean(take, model.layout, model.head_model, o.clean, &scratch);
  if (!clean.ok()) return clean.status();
  store::TakeRecord r;
  r.meta = take.meta;
  r.content_hash = hash;
  r.state = store::TakeState::kClean;
  r.first_frame = take.first_frame;
  r.raw_layout = take.layout;
  r.raw = std::move(take.xyz);
  r.clean = std::move(clean->clean);
  r.poses = std::move(clean->poses);
  r.edits = std::move(clean->edits);
  stats = clean->stats;
  r.log.push_back({"", "clean", CleanSummary(stats)});
  return r;
}

}  // namespace

namespace {

// A take the aligner aligns at ingest: it has speech and no alignment file.
bool NeedsAutoAlignment(const ImportItem& item, const ImportOptions& o) {
  return o.auto_align && item.alignment_path.empty() && !item.audio_path.empty();
}

// The pronunciations of the takes to align (none for a take without text), all from one
// Festival process; a take Festival cannot pronounce is ingested without an alignment, and so is
// every take when Festival cannot run (the report says so).
struct AutoAligning {
  std::vector<std::optional<Result<align::Pronunciation>>> pronunciations;
  align::AutoAlignOptions options;  // with the corrections the database's linguists taught
};

// The aligner's options for takes ingested into `store`: boundary corrections learned from the
// takes a person corrected there already (a later day of the same actor, say), when there are
// enough; the report says which.
align::AutoAlignOptions IngestAlignerOptions(store::Store& store, ImportReport& report) {
  align::AutoAlignOptions options;
  Result<align::BoundaryCorrections> learned = LearnBoundaryCorrections(store);
  if (learned.ok() && !learned->empty()) {
    report.alignment_corrections = learned->Describe();
    options.corrections = std::make_shared<const align::BoundaryCorrections>(std::move(*learned));
  }
  return options;
}

AutoAligning PronounceForIngest(const std::vector<std::string>& texts,
                                const ImportOptions& o,
                                ImportReport& report) {
  AutoAligning out;
  out.pronunciations.resize(texts.size());
  std::vector<std::string> asked;
  std::vector<size_t> index;
  for (size_t i = 0; i < texts.size(); ++i) {
    if (!o.auto_align || texts[i].empty()) continue;
    asked.push_back(texts[i]);
    index.push_back(i);
  }
  if (asked.empty()) return out;
  const double t = Now();
  Result<std::vector<Result<align::Pronunciation>>> each = align::PronounceEach(asked);
  report.align_s += Now() - t;
  for (size_t k = 0; k < asked.size(); ++k) {
    out.pronunciations[index[k]] =
        each.ok() ? std::move((*each)[k]) : Result<align::Pronunciation>(each.status());
  }
  return out;
}

// Aligns the take's speech (its audio attachment) to `pronunciation`: the alignment, its author
// and description for revision 1, and a line for the take's log; or only that line, saying why
// not.
void AlignForIngest(const Result<align::Pronunciation>& pronunciation,
                    const align::AutoAlignOptions& options,
                    const store::TakeRecord& take,
                    std::string& json,
                    std::string& author,
                    std::string& description,
                    std::string& note) {
  const store::Attachment* audio = nullptr;
  for (const store::Attachment& a : take.attachments) {
    if (a.kind == store::AttachmentKind::kAudio && audio == nullptr)
      audio = &a;  // the first, as AutoAlignTakes takes
  }
  if (audio == nullptr) return;
  if (!pronunciation.ok()) {
    note = "not aligned automatically: " + pronunciation.message();
    return;
  }
  const double duration = take.meta.rate_hz > 0 ? take.frames() / take.meta.rate_hz : -1;
  Result<TakeAutoAlignment> a = AlignTakeSpeech(audio->bytes, *pronunciation, duration, options);
  if (!a.ok()) {
    note = "not aligned automatically: " + a.message();
    return;
  }
  json = a->json;
  author = kAutoAlignAuthor;
  description = a->description;
  note = "aligned automatically (revision 1): " + align::DescribeConfidence(a->alignment);
  for (const std::string& w : a->warnings) note += "; " + w;
}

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
  FrameSample sample;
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
    c.sample.Add(*take);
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
  std::vector<const devices::Take*> sample = {&checked.sample.take()};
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
