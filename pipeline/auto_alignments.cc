#include "pipeline/auto_alignments.h"

#include <algorithm>
#include <chrono>
#include <map>
#include <optional>

#include "align/audio.h"
#include "align/formats.h"
#include "align/json_alignment.h"
#include "base/text.h"

namespace efase::pipeline {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// Cuts the alignment at `duration_s`, which must leave only silence behind.
Status FitToTake(align::Alignment& a, double duration_s) {
  constexpr double kTolerance = 1e-6;
  if (a.phones.empty() || a.phones.back().end <= duration_s + kTolerance) return Status::Ok();
  std::vector<align::Interval> kept;
  for (const align::Interval& p : a.phones) {
    if (p.start >= duration_s - align::kMinIntervalSeconds) {
      if (p.label != "pau") {
        return Status::Error("the speech goes on after the take's markers end (" +
                             std::to_string(duration_s) + " s): '" + p.label + "' at " +
                             std::to_string(p.start) + " s");
      }
      continue;
    }
    kept.push_back(p);
    if (kept.back().end > duration_s) {
      if (kept.back().label != "pau" && kept.back().end - duration_s > 0.02) {
        return Status::Error("the speech goes on after the take's markers end (" +
                             std::to_string(duration_s) + " s)");
      }
      kept.back().end = duration_s;
    }
  }
  a.phones = std::move(kept);
  for (align::Interval& w : a.words) w.end = std::min(w.end, duration_s);
  return Status::Ok();
}

// The take's audio (its first "audio" attachment, as ingest aligns), read alone.
Result<std::vector<uint8_t>> AudioOf(store::Store& store, const std::string& id) {
  store::LoadParts parts;
  parts.raw = parts.clean = parts.poses = false;
  Result<store::TakeRecord> take = store.LoadTake(id, parts);
  if (!take.ok()) return take.status();
  for (store::Attachment& a : take->attachments) {
    if (a.kind == store::AttachmentKind::kAudio) return std::move(a.bytes);
  }
  return Status::Error("take \"" + id + "\" has no audio");
}

// Saves `a` on top of the take's latest revision, unless that is the aligner's and says the same.
AutoAlignOutcome Save(store::Store& store,
                      const std::string& take,
                      const std::optional<store::AlignmentRevision>& latest,
                      const TakeAutoAlignment& a) {
  const int64_t base = latest ? latest->revision : 0;
  if (latest && latest->author == kAutoAlignAuthor && latest->alignment == a.json) {
    return {
        AutoAlignOutcome::What::kLeft, take, 0, "unchanged since revision " + std::to_string(base)};
  }
  Result<int64_t> saved = store.SaveAlignment(take, base, kAutoAlignAuthor, a.description, a.json);
  if (!saved.ok()) return {AutoAlignOutcome::What::kFailed, take, 0, saved.message()};
  AutoAlignOutcome out{AutoAlignOutcome::What::kAligned, take, *saved, a.description};
  for (const std::string& w : a.warnings) out.message += "; " + w;
  const Status logged = store.AppendLog(
      take, {"", "alignment", "revision " + std::to_string(*saved) + ": " + out.message});
  if (!logged.ok()) out.message += " (not logged: " + logged.message() + ")";
  return out;
}

Result<align::Alignment> ParseRevision(const store::AlignmentRevision& r, const std::string& take) {
  std::vector<align::Problem> problems;
  Result<align::Alignment> a = align::ParseJsonAlignment(r.alignment, problems);
  if (!a.ok()) {
    return a.status().WithContext("take \"" + take + "\" revision " + std::to_string(r.revision));
  }
  return a;
}

}  // namespace

Result<align::BoundaryCorrections> LearnBoundaryCorrections(store::Store& store) {
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::vector<align::BoundaryExample> examples;
  int corrected = 0;
  for (const store::TakeSummary& t : *takes) {
    if (t.alignment_revision < 2) continue;
    Result<std::vector<store::AlignmentRevision>> history = store.AlignmentHistory(t.meta.id);
    if (!history.ok()) return history.status();
    // The last revision by a person that follows one of the aligner's, and that one.
    const store::AlignmentRevision *automatic = nullptr, *person = nullptr,
                                   *last_automatic = nullptr;
    for (const store::AlignmentRevision& r : *history) {
      if (r.author == kAutoAlignAuthor) {
        last_automatic = &r;
      } else if (last_automatic != nullptr) {
        automatic = last_automatic;
        person = &r;
      }
    }
    if (person == nullptr) continue;
    Result<align::Alignment> a = ParseRevision(*automatic, t.meta.id);
    if (!a.ok()) return a.status();
    // A revision that corrections moved, made before the aligner kept its search's starts,
    // would teach only what those corrections left over.
    if (!align::KeptSearchStarts(a->phones) &&
        align::BoundaryCorrections::Described(automatic->description)) {
      continue;
    }
    Result<align::Alignment> p = ParseRevision(*person, t.meta.id);
    if (!p.ok()) return p.status();
    align::BoundaryCorrections::AddExamples(a->phones, p->phones, examples);
    ++corrected;
  }
  if (corrected < kMinCorrectedTakes) return align::BoundaryCorrections();
  return align::BoundaryCorrections::Learn(examples, corrected);
}

Result<TakeAutoAlignment> AlignTakeSpeech(const std::vector<uint8_t>& wav,
                                          const align::Pronunciation& pronunciation,
                                          double duration_s,
                                          const align::AutoAlignOptions& options) {
  Result<align::Audio> audio = align::ReadWavBytes(wav);
  if (!audio.ok()) return audio.status();
  Result<std::shared_ptr<const align::AcousticModel>> model = align::AcousticModel::Default();
  if (!model.ok()) return model.status();
  Result<align::AutoAlignment> aligned = align::AutoAlign(*audio, pronunciation, **model, options);
  if (!aligned.ok()) return aligned.status();
  TakeAutoAlignment out;
  out.alignment = std::move(aligned->alignment);
  if (duration_s > 0) EFASE_RETURN_IF_ERROR(FitToTake(out.alignment, duration_s));
  out.json = align::WriteAlignment(out.alignment, align::AlignFormat::kJson);
  out.description = "automatic alignment: " + align::DescribeConfidence(out.alignment);
  if (options.corrections != nullptr && !options.corrections->empty()) {
    out.description += "; " + options.corrections->Describe();
  }
  out.warnings = std::move(aligned->warnings);
  out.align_ms = aligned->timings.total_ms;
  return out;
}

namespace {

// The aligner's options with the boundary corrections the store's corrected takes teach (unless
// given, or not asked for), and a line saying which.
Result<align::AutoAlignOptions> AlignerWithCorrections(store::Store& store,
                                                       const AutoAlignTakesOptions& options,
                                                       std::string& said) {
  align::AutoAlignOptions aligner = options.aligner;
  if (aligner.corrections == nullptr && options.learn_corrections) {
    Result<align::BoundaryCorrections> learned = LearnBoundaryCorrections(store);
    if (!learned.ok()) return learned.status();
    if (!learned->empty()) {
      aligner.corrections = std::make_shared<const align::BoundaryCorrections>(std::move(*learned));
    }
  }
  said = aligner.corrections != nullptr && !aligner.corrections->empty()
             ? aligner.corrections->Describe()
         : options.learn_corrections
             ? "no boundary corrections: fewer than " + std::to_string(kMinCorrectedTakes) +
                   " takes were corrected by a person after the aligner"
             : "no boundary corrections (not asked for)";
  return aligner;
}

// Aligns one take (or says why it is left, or failed) and saves a revision when it changed.
Result<AutoAlignOutcome> AlignOne(store::Store& store,
                                  const store::TakeSummary& take,
                                  const std::string& text,
                                  const Result<align::Pronunciation>& pronounced,
                                  const align::AutoAlignOptions& aligner,
                                  bool force,
                                  double& align_s) {
  AutoAlignOutcome outcome;
  outcome.take = take.meta.id;
  outcome.what = AutoAlignOutcome::What::kLeft;
  Result<std::optional<store::AlignmentRevision>> latest = store.LoadAlignment(take.meta.id);
  if (!latest.ok()) return latest.status();
  const bool has_audio =
      std::find(take.attachments.begin(), take.attachments.end(), store::AttachmentKind::kAudio) !=
      take.attachments.end();
  const int64_t base = latest->has_value() ? (*latest)->revision : 0;
  if (!has_audio) {
    outcome.message = "no speech (the take has no audio)";
  } else if (Trim(text).empty()) {
    outcome.message = "no text (the take was recorded without its sentence)";
  } else if (latest->has_value() && (*latest)->author != kAutoAlignAuthor && !force) {
    outcome.message = "left as it is: revision " + std::to_string(base) + " is by " +
                      (*latest)->author + " (--force aligns it again on top)";
  } else if (!pronounced.ok()) {
    outcome.what = AutoAlignOutcome::What::kFailed;
    outcome.message = pronounced.message();
  } else {
    const Clock::time_point t1 = Clock::now();
    const double duration =
        take.meta.rate_hz > 0 ? static_cast<double>(take.frames) / take.meta.rate_hz : -1;
    Result<std::vector<uint8_t>> wav = AudioOf(store, take.meta.id);
    Result<TakeAutoAlignment> a = wav.ok() ? AlignTakeSpeech(*wav, *pronounced, duration, aligner)
                                           : Result<TakeAutoAlignment>(wav.status());
    align_s += Seconds(t1);
    outcome = a.ok()
                  ? Save(store, take.meta.id, *latest, *a)
                  : AutoAlignOutcome{AutoAlignOutcome::What::kFailed, take.meta.id, 0, a.message()};
  }
  return outcome;
}

}  // namespace

Result<AutoAlignReport> AutoAlignTakes(store::Store& store,
                                       const std::vector<std::string>& takes,
                                       const AutoAlignTakesOptions& options,
                                       const AutoAlignProgress& progress) {
  const Clock::time_point start = Clock::now();
  if (!options.text.empty() && takes.size() != 1) {
    return Status::Error("--text goes with one take (--take ID)");
  }
  EFASE_RETURN_IF_ERROR(options.aligner.Check());
  AutoAlignReport report;
  Result<align::AutoAlignOptions> aligner =
      AlignerWithCorrections(store, options, report.corrections);
  if (!aligner.ok()) return aligner.status();
  // Which takes to align, and their texts, all pronounced by one Festival process.
  Result<std::vector<store::TakeSummary>> list = store.ListTakes();
  if (!list.ok()) return list.status();
  // The summaries have what deciding needs (meta, frames, attachment kinds); each take's audio
  // is read when it is aligned, so that a whole database's media are never held at once.
  std::map<std::string, const store::TakeSummary*> by_id;
  for (const store::TakeSummary& t : *list) by_id[t.meta.id] = &t;
  std::vector<const store::TakeSummary*> records;
  std::vector<std::string> texts;
  for (const std::string& id : takes) {
    const auto it = by_id.find(id);
    if (it == by_id.end()) return Status::Error("take \"" + id + "\": no such take");
    records.push_back(it->second);
    texts.push_back(options.text.empty() ? it->second->meta.text : options.text);
  }
  const Clock::time_point t0 = Clock::now();
  Result<std::vector<Result<align::Pronunciation>>> pronounced = align::PronounceEach(texts);
  if (!pronounced.ok()) return pronounced.status();
  report.pronounce_s = Seconds(t0);

  for (size_t i = 0; i < records.size(); ++i) {
    const store::TakeSummary& take = *records[i];
    const Result<AutoAlignOutcome> aligned =
        AlignOne(store, take, texts[i], (*pronounced)[i], *aligner, options.force, report.align_s);
    if (!aligned.ok()) return aligned.status();
    const AutoAlignOutcome& outcome = *aligned;
    switch (outcome.what) {
      case AutoAlignOutcome::What::kAligned:
        ++report.aligned;
        break;
      case AutoAlignOutcome::What::kLeft:
        ++report.left;
        break;
      case AutoAlignOutcome::What::kFailed:
        ++report.failed;
        break;
    }
    report.takes.push_back(outcome);
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(records.size()), outcome);
  }
  report.total_s = Seconds(start);
  return report;
}

Result<std::vector<ReviewEntry>> ReviewOrder(store::Store& store) {
  Result<std::vector<store::TakeSummary>> takes = store.ListTakes();
  if (!takes.ok()) return takes.status();
  std::vector<ReviewEntry> out;
  for (const store::TakeSummary& t : *takes) {
    if (t.alignment_revision == 0) continue;
    Result<std::optional<store::AlignmentRevision>> latest = store.LoadAlignment(t.meta.id);
    if (!latest.ok()) return latest.status();
    if (!latest->has_value()) continue;
    Result<align::Alignment> a = ParseRevision(**latest, t.meta.id);
    if (!a.ok()) return a.status();
    const int worst = align::LeastConfidentPhone(*a);
    if (worst < 0) continue;
    ReviewEntry e;
    e.take = t.meta.id;
    e.revision = (*latest)->revision;
    e.author = (*latest)->author;
    e.phone = a->phones[worst].label;
    e.start_s = a->phones[worst].start;
    e.confidence = *a->phones[worst].confidence;
    double sum = 0;
    for (const align::Interval& p : a->phones) {
      if (p.confidence) sum += *p.confidence, ++e.phones;
    }
    e.mean_confidence = sum / e.phones;
    out.push_back(std::move(e));
  }
  std::stable_sort(out.begin(), out.end(), [](const ReviewEntry& a, const ReviewEntry& b) {
    return a.confidence < b.confidence;
  });
  return out;
}

}  // namespace efase::pipeline
