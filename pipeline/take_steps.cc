#include "pipeline/take_steps.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "align/formats.h"
#include "align/phone_set.h"
#include "base/text.h"
#include "devices/motion_file.h"

#include "pipeline/auto_alignments.h"

namespace efase::pipeline::internal {

namespace fs = std::filesystem;
using ingest::HeadModel;

namespace {

constexpr const char* kHeadModelKey = "head_model";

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

}  // namespace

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
  // Repeated labels (common in C3D files) get unique names; the take's log says which.
  for (std::string& note : devices::MakeNamesUnique(take->layout.names)) {
    take->warnings.push_back(std::move(note));
  }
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
    // An actor new to a model that keeps each actor's shape gets theirs (a model stored before
    // actors had shapes fits everyone to its one shape, as it always did).
    for (const devices::Take* t : sample) {
      if (report.head_model.actors.empty() || t->meta.actor.empty() ||
          report.head_model.actors.count(t->meta.actor)) {
        continue;
      }
      // One whose frames never show every rigid marker at once keeps to the model's one shape.
      if (ingest::AddActorShape(report.head_model, t->meta.actor, {t}, o.head).ok()) save = true;
    }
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

void NonSpeechAlignment(const std::string& kind,
                        const store::TakeRecord& take,
                        std::string& json,
                        std::string& description,
                        std::string& note) {
  const std::string label = std::string(align::kNonSpeechPrefix) + kind;
  if (!align::IsNonSpeechLabel(label) || !(take.meta.rate_hz > 0) || take.frames() == 0) {
    note = "non-speech take \"" + kind + "\": no alignment (not a non-speech kind, or no frames)";
    return;
  }
  const double end = static_cast<double>(take.frames()) / take.meta.rate_hz;
  align::Alignment a;
  a.phones = {{label, 0, end}};
  a.words = {{"(" + kind + ")", 0, end}};
  json = align::WriteAlignment(a, align::AlignFormat::kJson);
  description = "a non-speech take (" + kind + "): one node over the whole take";
  note = "non-speech take: /" + label + "/ over the whole take (revision 1)";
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

// A take the aligner aligns at ingest: it has speech and no alignment file.
bool NeedsAutoAlignment(const ImportItem& item, const ImportOptions& o) {
  return o.auto_align && item.alignment_path.empty() && !item.audio_path.empty() &&
         item.nonspeech.empty();
}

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

}  // namespace efase::pipeline::internal
