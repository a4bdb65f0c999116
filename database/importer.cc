#include "database/importer.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>

#include "align/formats.h"
#include "align/pronounce.h"
#include "base/sha256.h"
#include "base/text.h"
#include "database/auto_alignments.h"
#include "devices/motion_file.h"

namespace efase::database {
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

bool IsMotionFile(const fs::path& p) {
  const std::string ext = Lower(p.extension().string());
  return ext == ".c3d" || ext == ".trc";
}

Result<std::vector<uint8_t>> ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                             std::istreambuf_iterator<char>());
  if (in.bad()) return Status::Error(path + ": read error");
  return bytes;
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
Status ChooseModel(Store& store,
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

Status SaveModel(Store& store, const ImportReport& report) {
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
                    const TakeRecord& take,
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
Result<TakeRecord> MakeRecord(devices::Take take,
                              const std::string& hash,
                              const ImportReport& model,
                              const ImportOptions& o,
                              ingest::CleanScratch& scratch,
                              ingest::CleanStats& stats) {
  Result<ingest::CleanTake> clean =
      ingest::Clean(take, model.layout, model.head_model, o.clean, &scratch);
  if (!clean.ok()) return clean.status();
  TakeRecord r;
  r.meta = take.meta;
  r.content_hash = hash;
  r.state = TakeState::kClean;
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

Result<std::vector<ImportItem>> ItemsFromSession(const std::string& session_json) {
  std::ifstream in(session_json);
  if (!in) return Status::Error(session_json + ": cannot open");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(session_json + ": not valid JSON (" + e.what() + ")");
  }
  const fs::path dir = fs::path(session_json).parent_path();
  std::vector<ImportItem> items;
  std::vector<std::string> missing;
  try {
    const nlohmann::json& takes = j.at("takes");
    if (!takes.is_array()) return Status::Error(session_json + ": \"takes\" is not a list");
    for (const nlohmann::json& t : takes) {
      ImportItem item;
      item.tags.id = t.at("id").get<std::string>();
      item.tags.sentence_id = t.value("sentence", "");
      item.tags.text = t.value("text", "");
      if (t.contains("emotion")) {
        Result<devices::Emotion> e = devices::ParseEmotion(t.at("emotion").get<std::string>());
        if (!e.ok()) return e.status().WithContext(session_json + ": take " + item.tags.id);
        item.tags.emotion = *e;
      }
      auto resolve = [&](const char* key, bool required, std::string& out) {
        if (!t.contains(key)) {
          if (required) missing.push_back(item.tags.id + " has no \"" + key + "\"");
          return;
        }
        const fs::path p = dir / t.at(key).get<std::string>();
        std::error_code ec;
        if (!fs::is_regular_file(p, ec)) missing.push_back(p.string());
        out = p.string();
      };
      resolve("c3d", true, item.motion_path);
      resolve("wav", false, item.audio_path);
      resolve("lab", false, item.alignment_path);
      items.push_back(std::move(item));
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(session_json + ": " + e.what());
  }
  if (!missing.empty()) {
    std::string list = missing[0];
    for (size_t i = 1; i < std::min<size_t>(missing.size(), 5); ++i) list += ", " + missing[i];
    if (missing.size() > 5) list += ", ...";
    return Status::Error(session_json + ": " + std::to_string(missing.size()) +
                         " file(s) it names are missing: " + list);
  }
  if (items.empty()) return Status::Error(session_json + ": the session has no takes");
  return items;
}

Result<std::string> ReadSentenceFile(const std::string& path_name) {
  const fs::path path(path_name);
  Result<std::vector<uint8_t>> bytes = ReadBytes(path.string());
  if (!bytes.ok()) return bytes.status();
  if (bytes->size() > 65536)
    return Status::Error(path.string() + ": over 64 KiB; is it the take's sentence?");
  std::string text;
  bool space = false;
  // A byte-order mark (editors on Windows write one) is not part of the first word.
  const size_t skip =
      bytes->size() >= 3 && (*bytes)[0] == 0xEF && (*bytes)[1] == 0xBB && (*bytes)[2] == 0xBF ? 3
                                                                                              : 0;
  for (uint8_t b :
       std::vector<uint8_t>(bytes->begin() + static_cast<std::ptrdiff_t>(skip), bytes->end())) {
    if (b == 0) return Status::Error(path.string() + ": not a text file (a zero byte)");
    if (std::isspace(b)) {
      space = !text.empty();
      continue;
    }
    if (space) text += ' ';
    space = false;
    text += static_cast<char>(b);
  }
  return text;
}

Result<std::vector<ImportItem>> ItemsFromFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return Status::Error(dir + ": not a folder");
  if (fs::is_regular_file(fs::path(dir) / "session.json", ec)) {
    return ItemsFromSession((fs::path(dir) / "session.json").string());
  }
  std::vector<fs::path> files;
  fs::directory_iterator it(dir, ec);
  for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
    std::error_code type_ec;
    if (it->is_regular_file(type_ec) && IsMotionFile(it->path())) files.push_back(it->path());
  }
  if (ec) return Status::Error(dir + ": " + ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty()) return Status::Error(dir + ": no .c3d or .trc files in the folder");
  std::vector<ImportItem> items;
  for (const fs::path& p : files) {
    ImportItem item;
    item.motion_path = p.string();
    fs::path wav = p, lab = p, txt = p;
    wav.replace_extension(".wav");
    lab.replace_extension(".lab");
    txt.replace_extension(".txt");
    if (fs::is_regular_file(wav, ec)) item.audio_path = wav.string();
    if (fs::is_regular_file(lab, ec)) item.alignment_path = lab.string();
    if (fs::is_regular_file(txt, ec)) {
      Result<std::string> text = ReadSentenceFile(txt.string());
      if (!text.ok()) return text.status();
      item.tags.text = *text;
    }
    items.push_back(std::move(item));
  }
  return items;
}

Result<std::vector<ImportItem>> ItemsFromPaths(const std::vector<std::string>& paths,
                                               const devices::TakeMetadata& tags,
                                               const std::string& audio_path,
                                               const std::string& alignment_path) {
  if (paths.empty())
    return Status::Error("nothing to ingest: give a session.json, a folder or files");
  std::vector<ImportItem> items;
  int singles = 0;
  for (const std::string& p : paths) {
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      Result<std::vector<ImportItem>> more = ItemsFromFolder(p);
      if (!more.ok()) return more.status();
      items.insert(items.end(), more->begin(), more->end());
    } else if (Lower(fs::path(p).extension().string()) == ".json") {
      Result<std::vector<ImportItem>> more = ItemsFromSession(p);
      if (!more.ok()) return more.status();
      items.insert(items.end(), more->begin(), more->end());
    } else {
      if (!fs::is_regular_file(p, ec)) return Status::Error(p + ": no such file");
      ImportItem item;
      item.motion_path = p;
      item.tags = tags;
      item.audio_path = audio_path;
      item.alignment_path = alignment_path;
      items.push_back(std::move(item));
      ++singles;
    }
  }
  if (singles > 1 && (!tags.id.empty() || !audio_path.empty() || !alignment_path.empty())) {
    return Status::Error("--id, --audio and --alignment name one take; " + std::to_string(singles) +
                         " files were given");
  }
  if (singles == 0 && (!audio_path.empty() || !alignment_path.empty())) {
    return Status::Error("--audio and --alignment go with a single motion file");
  }
  for (const std::string& extra : {audio_path, alignment_path}) {
    std::error_code ec;
    if (!extra.empty() && !fs::is_regular_file(extra, ec)) {
      return Status::Error(extra + ": no such file");
    }
  }
  return items;
}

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
align::AutoAlignOptions IngestAlignerOptions(Store& store, ImportReport& report) {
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
                    const TakeRecord& take,
                    std::string& json,
                    std::string& author,
                    std::string& description,
                    std::string& note) {
  const Attachment* audio = nullptr;
  for (const Attachment& a : take.attachments) {
    if (a.kind == "audio" && audio == nullptr) audio = &a;  // the first, as AutoAlignTakes takes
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

bool WrittenByRun(Store& store, const std::string& take, const std::string& run) {
  const Result<std::vector<LogEntry>> log = store.TakeLog(take);
  if (!log.ok()) return false;
  for (const LogEntry& e : *log) {
    if (e.step == "import" && e.message.find("; ingest " + run + ")") != std::string::npos) {
      return true;
    }
  }
  return false;
}

}  // namespace

Result<ImportReport> ImportTakes(Store& store,
                                 const std::vector<ImportItem>& items,
                                 const ImportOptions& o,
                                 const ImportProgress& progress) {
  EFASE_RETURN_IF_ERROR(o.clean.Check());
  ImportReport report;
  const std::string run = IngestRunId();
  const double start = Now();
  if (items.empty()) return Status::Error("nothing to ingest");
  // Check pass: every file read and checked before anything is written.
  std::vector<std::string> hashes(items.size());
  std::vector<std::pair<uintmax_t, fs::file_time_type>> stamps(items.size());
  FrameSample sample;
  ingest::MarkerCounter counter;
  std::set<std::string> ids;
  std::vector<std::string> ids_in_order(items.size());
  std::vector<devices::MarkerLayout> layouts(items.size());
  std::vector<std::string> texts(items.size());  // of the takes the aligner will align
  for (size_t i = 0; i < items.size(); ++i) {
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
    ids_in_order[i] = take->meta.id;
    if (NeedsAutoAlignment(item, o)) texts[i] = take->meta.text;
    if (!ids.insert(take->meta.id).second) {
      return Status::Error(item.motion_path + ": take id \"" + take->meta.id +
                           "\" is given twice; nothing was written");
    }
    layouts[i] = take->layout;
    for (const std::string& extra : {item.audio_path, item.alignment_path}) {
      std::error_code ec;
      if (!extra.empty() && !fs::is_regular_file(extra, ec)) {
        return Status::Error(extra + ": no such file; nothing was written");
      }
    }
    Result<std::string> hash = Sha256OfFile(item.motion_path);
    if (!hash.ok()) return hash.status();
    hashes[i] = *hash;
    stamps[i] = Stamp(item.motion_path);
    sample.Add(*take);
    counter.Add(*take);
  }
  report.check_s = Now() - start;
  std::vector<const devices::Take*> sample_ptrs = {&sample.take()};
  bool save_model = false;
  {
    const Status s = ChooseModel(store, sample_ptrs, counter, o, report, save_model);
    if (!s.ok()) return s.WithContext("choosing the database layout");
  }
  for (size_t i = 0; i < items.size(); ++i) {
    const Status fits = CheckAgainstModel(layouts[i], report.layout, report.head_model);
    if (!fits.ok()) {
      return Status::Error(items[i].motion_path + ": " + fits.message() +
                           " (the database's layout); nothing was written");
    }
  }
  if (save_model) EFASE_RETURN_IF_ERROR(SaveModel(store, report));
  // What happens to each item: content or ids already in the store are settled now.
  std::vector<std::optional<ImportOutcome>> settled(items.size());
  std::map<std::string, std::string> batch_hashes;  // hash -> id, within this import
  for (size_t i = 0; i < items.size(); ++i) {
    ImportOutcome o2;
    o2.path = items[i].motion_path;
    o2.id = ids_in_order[i];
    Result<std::optional<std::string>> same = store.FindByHash(hashes[i]);
    if (!same.ok()) return same.status();
    const auto twin = batch_hashes.find(hashes[i]);
    if (same->has_value() || twin != batch_hashes.end()) {
      o2.what = ImportOutcome::What::kSkipped;
      o2.message = "same content as take \"" + (same->has_value() ? **same : twin->second) + "\"" +
                   (same->has_value() ? " already in the database" : " in this ingest") +
                   "; skipped";
      settled[i] = o2;
      continue;
    }
    Result<bool> used = store.HasTake(o2.id);
    if (!used.ok()) return used.status();
    if (*used) {
      o2.what = ImportOutcome::What::kFailed;
      o2.message = "take id \"" + o2.id + "\" is already in the database with other content";
      settled[i] = o2;
      continue;
    }
    batch_hashes[hashes[i]] = o2.id;
  }
  AutoAligning aligning = PronounceForIngest(texts, o, report);
  if (o.auto_align) aligning.options = IngestAlignerOptions(store, report);
  // Write pass, two stages: a worker reads and cleans the takes (and reads their attachments,
  // aligning their speech when they came without an alignment) while this thread writes the
  // previous ones, each in its own transaction.
  struct Prepared {
    size_t index = 0;
    Result<TakeRecord> record = Status::Error("not prepared");
    ingest::CleanStats stats;
    double read_s = 0, clean_s = 0, align_s = 0;
    std::string alignment;       // the stage's alignment as JSON, when it reads and validates
    std::string alignment_note;  // why it did not, for the take's log
    std::string alignment_author = "ingest";
    std::string alignment_description;  // the first revision's; empty: the stage's file
  };
  std::mutex mu;
  std::condition_variable cv;
  std::deque<Prepared> ready;
  bool cancelled = false;
  constexpr size_t kQueue = 3;
  // However this function ends, the worker is told to stop and joined.
  std::thread worker;
  struct JoinWorker {
    std::mutex& mu;
    std::condition_variable& cv;
    bool& cancelled;
    std::thread& worker;
    ~JoinWorker() {
      {
        std::lock_guard<std::mutex> lock(mu);
        cancelled = true;
        cv.notify_all();
      }
      if (worker.joinable()) worker.join();
    }
  } join_worker{mu, cv, cancelled, worker};
  worker = std::thread([&] {
    ingest::CleanScratch scratch;
    for (size_t i = 0; i < items.size(); ++i) {
      if (settled[i]) continue;
      const ImportItem& item = items[i];
      Prepared p;
      p.index = i;
      try {
        const double t0 = Now();
        Result<devices::Take> take = ReadTake(item.motion_path);
        if (take.ok() && Stamp(item.motion_path) != stamps[i]) {
          // The hash is of what the check pass read: a file rewritten since is not that.
          take = Status::Error(item.motion_path +
                               ": the file changed during the ingest; ingest it again");
        }
        const double t1 = Now();
        p.read_s = t1 - t0;
        if (!take.ok()) {
          p.record = take.status();
        } else {
          ApplyTags(item, o, *take);
          p.record = MakeRecord(std::move(*take), hashes[i], report, o, scratch, p.stats);
          if (!p.record.ok()) p.record = p.record.status().WithContext(item.motion_path);
        }
        p.clean_s = Now() - t1;
        if (p.record.ok()) {
          p.record->log.insert(
              p.record->log.begin(),
              {"",
               "import",
               "from " + item.motion_path + " (sha256 " + hashes[i] + "; ingest " + run + ")"});
          for (const auto& [kind, path] :
               {std::pair<std::string, std::string>{"audio", item.audio_path},
                std::pair<std::string, std::string>{"alignment", item.alignment_path}}) {
            if (path.empty()) continue;
            Result<std::vector<uint8_t>> bytes = ReadBytes(path);
            if (!bytes.ok()) {
              p.record = bytes.status();
              break;
            }
            if (kind == "alignment")
              StageAlignment(*bytes, path, *p.record, p.alignment, p.alignment_note);
            p.record->attachments.push_back(
                {kind, fs::path(path).filename().string(), std::move(*bytes)});
          }
        }
        if (p.record.ok() && aligning.pronunciations[i]) {
          const double t2 = Now();
          AlignForIngest(*aligning.pronunciations[i],
                         aligning.options,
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
      std::unique_lock<std::mutex> lock(mu);
      cv.wait(lock, [&] { return ready.size() < kQueue || cancelled; });
      if (cancelled) return;
      ready.push_back(std::move(p));
      cv.notify_all();
    }
  });
  for (size_t i = 0; i < items.size(); ++i) {
    ImportOutcome outcome;
    if (settled[i]) {
      outcome = *settled[i];
    } else {
      Prepared p;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return !ready.empty(); });
        p = std::move(ready.front());
        ready.pop_front();
        cv.notify_all();
      }
      EFASE_CHECK(p.index == i) << "prepared take " << p.index << " out of order at " << i;
      report.read_s += p.read_s;
      report.clean_s += p.clean_s;
      report.align_s += p.align_s;
      outcome.path = items[i].motion_path;
      outcome.id = ids_in_order[i];
      outcome.stats = p.stats;
      if (!p.record.ok()) {
        outcome.what = ImportOutcome::What::kFailed;
        outcome.message = p.record.message();
      } else {
        const double t = Now();
        const int64_t frames = p.record->frames();
        // The stage's alignment becomes the take's first revision for the linguists, written
        // with the take.
        if (!p.alignment.empty()) {
          // (The file's name as one printable line: a description is one line.)
          p.record->first_alignment = TakeRecord::FirstAlignment{
              p.alignment_author,
              !p.alignment_description.empty()
                  ? p.alignment_description
                  : "the stage's automatic alignment (" +
                        Printable(fs::path(items[i].alignment_path).filename().string(), 200) + ")",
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
        } else if (const auto twin = store.FindByHash(hashes[i]);
                   twin.ok() && twin->has_value() && **twin == p.record->meta.id &&
                   WrittenByRun(store, **twin, run)) {
          // The commit went through but its answer was lost (a dropped connection).
          outcome.what = ImportOutcome::What::kIngested;
          report.frames += frames;
        } else if (twin.ok() && twin->has_value()) {
          // Another ingest (another stage, say) wrote the same content since the check pass.
          outcome.what = ImportOutcome::What::kSkipped;
          outcome.message = "same content as take \"" + **twin +
                            "\", written meanwhile by another ingest; skipped";
        } else {
          outcome.what = ImportOutcome::What::kFailed;
          outcome.message = written.message();
        }
      }
    }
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
    report.takes.push_back(outcome);
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(items.size()), outcome);
  }
  report.total_s = Now() - start;
  return report;
}

Result<ImportOutcome> ImportRecording(Store& store,
                                      int64_t recording,
                                      const ImportOptions& o,
                                      std::vector<Attachment> attachments) {
  std::vector<RecordingGap> gaps;
  Result<devices::Take> take = store.LoadRecording(recording, &gaps);
  if (!take.ok()) return take.status();
  Result<std::vector<RecordingSummary>> list = store.ListRecordings();
  if (!list.ok()) return list.status();
  for (const RecordingSummary& r : *list) {
    if (r.id == recording && r.state == "ingested") {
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
    EFASE_RETURN_IF_ERROR(store.SetRecordingState(recording, "ingested"));
    outcome.what = ImportOutcome::What::kSkipped;
    outcome.id = **same;
    outcome.message = "same content as take \"" + **same + "\" already in the database; skipped";
    return outcome;
  }
  ingest::CleanScratch scratch;
  Result<TakeRecord> record = MakeRecord(std::move(*take), hash, model, o, scratch, outcome.stats);
  if (!record.ok()) return record.status();
  std::string gap_text = std::to_string(gaps.size()) + " gap(s)";
  for (const RecordingGap& g : gaps) {
    gap_text += "; frames " + std::to_string(g.first) + ".." +
                std::to_string(g.first + g.frames - 1) + " missing: " + g.reason;
  }
  record->log.insert(
      record->log.begin(),
      {"", "record", "recorded live (recording " + std::to_string(recording) + "), " + gap_text});
  for (Attachment& a : attachments) record->attachments.push_back(std::move(a));
  // The stage's speech and the text the technician typed: the aligner's revision 1.
  const bool has_audio = std::any_of(record->attachments.begin(),
                                     record->attachments.end(),
                                     [](const Attachment& a) { return a.kind == "audio"; });
  if (o.auto_align && has_audio && !record->meta.text.empty()) {
    std::string json, author, description, note;
    ImportReport unused;
    AlignForIngest(align::Pronounce(record->meta.text),
                   IngestAlignerOptions(store, unused),
                   *record,
                   json,
                   author,
                   description,
                   note);
    if (!json.empty())
      record->first_alignment = TakeRecord::FirstAlignment{author, description, json};
    if (!note.empty()) record->log.push_back({"", "alignment", note});
    outcome.alignment = note;
  }
  EFASE_RETURN_IF_ERROR(store.InsertTake(*record));
  EFASE_RETURN_IF_ERROR(store.SetRecordingState(recording, "ingested"));
  outcome.what = ImportOutcome::What::kIngested;
  return outcome;
}

Result<devices::Take> ExportTake(Store& store, const std::string& id, bool clean) {
  LoadParts parts;
  parts.raw = !clean;
  parts.clean = clean;
  parts.poses = false;
  parts.attachments = false;
  Result<TakeRecord> r = store.LoadTake(id, parts);
  if (!r.ok()) return r.status();
  devices::Take take;
  take.meta = r->meta;
  take.units = "mm";
  take.first_frame = r->first_frame;
  if (clean) {
    if (r->state != TakeState::kClean || r->clean.empty()) {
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

}  // namespace efase::database
