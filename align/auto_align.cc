#include "align/auto_align.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>

#include "align/acoustic_scores.h"
#include "align/features.h"
#include "align/viterbi.h"

namespace efase::align {
namespace {

constexpr int kRate = 16000;
constexpr double kSilenceDbfs = -50;       // nothing louder than this: silence only
constexpr double kClipLevel = 0.999;       // a sample this close to full scale is clipped
constexpr double kClipWarnShare = 0.001;   // warn when this share of samples is clipped
constexpr double kLoudBelowSpeechDb = 10;  // "sound" in a pause: this close to the speech level
constexpr double kUncoveredSoundS = 0.4;   // that much sound in one pause: words not in the text
constexpr int kMaxPhones = 4000;           // a text longer than this is not one take's

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since).count();
}

std::string Seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", s);
  return buf;
}

// The sequence to align: a pause that may be left out at both ends and between words, and the
// words' phones, with the Festival label and word of each slot.
struct Sequence {
  std::vector<PhoneSlot> slots;
  std::vector<std::string> labels;  // Festival phone, "pau" for pauses
};

Result<Sequence> MakeSequence(const Pronunciation& pronunciation,
                              const AcousticModel& model,
                              const AutoAlignOptions& options) {
  Sequence seq;
  auto pause = [&] {
    seq.slots.push_back({{model.silence()}, true, -1, WordPosition::kInternal});
    seq.labels.push_back("pau");
  };
  pause();
  const auto& words = pronunciation.words;
  for (size_t w = 0; w < words.size(); ++w) {
    const auto& phones = words[w].phones;
    for (size_t j = 0; j < phones.size(); ++j) {
      PhoneSlot slot;
      for (const std::string& name : ModelPhonesFor(phones[j])) {
        const int id = model.PhoneId(name);
        if (id >= 0) slot.phones.push_back(id);
      }
      if (slot.phones.empty()) {
        return Status::Error("the acoustic model has no phone for Festival's '" + phones[j] + "'");
      }
      slot.word = static_cast<int>(w);
      slot.position = phones.size() == 1       ? WordPosition::kSingle
                      : j == 0                 ? WordPosition::kBegin
                      : j + 1 == phones.size() ? WordPosition::kEnd
                                               : WordPosition::kInternal;
      seq.slots.push_back(slot);
      seq.labels.push_back(phones[j]);
    }
    if (w + 1 == words.size() || options.pauses_between_words || words[w].phrase_break) pause();
  }
  return seq;
}

// The path's slots as they were taken: absent pauses dropped, alternatives decided.
Sequence Taken(const Sequence& seq, const ViterbiPath& path) {
  Sequence out;
  for (size_t i = 0; i < seq.slots.size(); ++i) {
    if (!path.slots[i].present) continue;
    PhoneSlot slot = seq.slots[i];
    slot.phones = {path.slots[i].phone};
    slot.optional = false;
    out.slots.push_back(slot);
    out.labels.push_back(seq.labels[i]);
  }
  return out;
}

// Loudness of each 10 ms of `mono`, dBFS (RMS).
std::vector<double> LevelsDb(const std::vector<float>& mono) {
  constexpr size_t kWindow = kRate / 100;
  std::vector<double> out;
  for (size_t start = 0; start + kWindow <= mono.size(); start += kWindow) {
    double sum = 0;
    for (size_t i = start; i < start + kWindow; ++i) sum += double{mono[i]} * mono[i];
    out.push_back(10 * std::log10(std::max(sum / kWindow, 1e-12)));
  }
  return out;
}

// A stretch of sound as loud as the speech inside one of the pauses.
Status CheckPausesAreQuiet(const Alignment& alignment, const std::vector<double>& levels) {
  std::vector<double> speech;
  auto frames_of = [&](const Interval& p, auto&& f) {
    const size_t a = static_cast<size_t>(p.start * 100), b = static_cast<size_t>(p.end * 100);
    for (size_t k = a; k < std::min(b, levels.size()); ++k) f(k);
  };
  for (const Interval& p : alignment.phones) {
    if (p.label != "pau") frames_of(p, [&](size_t k) { speech.push_back(levels[k]); });
  }
  if (speech.empty()) return Status::Ok();
  std::nth_element(speech.begin(), speech.begin() + speech.size() / 2, speech.end());
  const double loud = speech[speech.size() / 2] - kLoudBelowSpeechDb;
  for (const Interval& p : alignment.phones) {
    if (p.label != "pau") continue;
    // The longest stretch of loud frames, quiet gaps of up to kJoinGapFrames inside it (a stop's
    // closure in an uncovered word); scattered breaths and clicks do not add up.
    constexpr size_t kJoinGapFrames = 5;
    double first = -1, last = -1, run_first = -1;
    size_t previous = 0;
    bool any = false;
    frames_of(p, [&](size_t k) {
      if (levels[k] < loud) return;
      if (!any || k - previous > kJoinGapFrames + 1) run_first = k / 100.0;
      any = true;
      previous = k;
      if ((k + 1) / 100.0 - run_first > last - first) {
        first = run_first;
        last = (k + 1) / 100.0;
      }
    });
    if (last - first >= kUncoveredSoundS) {
      return Status::Error(
          "there is sound as loud as the speech from " + Seconds(first) + " to " + Seconds(last) +
          " s that the alignment can only call silence: does the text leave out words spoken "
          "there, is the audio longer than the take, or is it noise?");
    }
  }
  return Status::Ok();
}

std::string ClippingWarning(const Audio& audio) {
  size_t clipped = 0;
  for (float x : audio.samples) clipped += std::fabs(x) >= kClipLevel ? 1 : 0;
  const double share =
      audio.samples.empty() ? 0 : static_cast<double>(clipped) / audio.samples.size();
  if (share < kClipWarnShare) return "";
  char buf[160];
  std::snprintf(
      buf,
      sizeof buf,
      "the audio is clipped: %.2f %% of its samples are at full scale; boundaries next to "
      "its loudest sounds may be off",
      100 * share);
  return buf;
}

// One grid's decoding: the path and the boundary times of its slots.
struct Decoded {
  ViterbiPath path;
  SenoneScores scores;
  std::vector<double> starts;  // per slot (present ones), seconds
};

Result<Decoded> Decode(const AcousticModel& model,
                       const std::vector<float>& mono,
                       const std::vector<PhoneSlot>& slots,
                       double offset_s,
                       bool with_base_senones,
                       AutoAlignTimings& timings) {
  Clock::time_point t0 = Clock::now();
  Result<Features> features = ComputeFeatures(model, mono, {.offset_s = offset_s, .seed = 1});
  if (!features.ok()) return features.status();
  timings.features_ms += Ms(t0);
  t0 = Clock::now();
  std::vector<int> senones = NetworkSenones(model, slots);
  if (with_base_senones) {
    const std::vector<int> base = BaseSenones(model);
    senones.insert(senones.end(), base.begin(), base.end());
    std::sort(senones.begin(), senones.end());
    senones.erase(std::unique(senones.begin(), senones.end()), senones.end());
  }
  Decoded d;
  d.scores = ScoreSenones(model, *features, senones);
  timings.scores_ms += Ms(t0);
  t0 = Clock::now();
  Result<ViterbiPath> path = ForcedAlign(model, slots, d.scores);
  timings.search_ms += Ms(t0);
  if (!path.ok()) return path.status();
  d.path = std::move(*path);
  for (const AlignedSlot& s : d.path.slots) {
    d.starts.push_back(
        s.present ? features->first_center_s + (s.first_frame - 0.5) * features->shift_s : -1);
  }
  return d;
}

Status CheckAudio(const Audio& audio,
                  const std::vector<float>& mono,
                  const AutoAlignOptions& options) {
  if (audio.seconds() > options.max_audio_s) {
    return Status::Error("the audio is " + Seconds(audio.seconds()) +
                         " s long; the aligner takes at most " + Seconds(options.max_audio_s) +
                         " s at a time (one take or line): cut it at its pauses");
  }
  const std::vector<double> levels = LevelsDb(mono);
  const double loudest = levels.empty() ? -120 : *std::max_element(levels.begin(), levels.end());
  if (loudest < kSilenceDbfs) {
    return Status::Error("the audio is silent (its loudest 10 ms is at " + Seconds(loudest) +
                         " dBFS): nothing to align");
  }
  return Status::Ok();
}

}  // namespace

Status AutoAlignOptions::Check() const {
  if (grids < 1 || grids > 10) return Status::Error("AutoAlignOptions.grids must be in 1..10");
  if (!(max_audio_s > 0)) return Status::Error("AutoAlignOptions.max_audio_s must be > 0");
  if (!(mismatch_per_frame > 0))
    return Status::Error("AutoAlignOptions.mismatch_per_frame must be > 0");
  if (!(confidence_scale > 0))
    return Status::Error("AutoAlignOptions.confidence_scale must be > 0");
  if (!(loop_insertion_penalty <= 0)) {
    return Status::Error("AutoAlignOptions.loop_insertion_penalty must be <= 0");
  }
  return Status::Ok();
}

std::vector<std::string> ModelPhonesFor(const std::string& festival_phone) {
  static const std::map<std::string, std::vector<std::string>> kMapped = {{"ax", {"AH"}},
                                                                          {"axr", {"ER"}},
                                                                          {"ix", {"IH"}},
                                                                          {"hv", {"HH"}},
                                                                          {"nx", {"N"}},
                                                                          {"dx", {"T", "D"}},
                                                                          {"el", {"L"}},
                                                                          {"em", {"M"}},
                                                                          {"en", {"N"}},
                                                                          {"pau", {"SIL"}}};
  auto it = kMapped.find(festival_phone);
  if (it != kMapped.end()) return it->second;
  std::string upper = festival_phone;
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return {upper};
}

namespace {

// The phones' start times of `first`'s path decoded again on the later grids (shifted by a
// fraction of a frame each), averaged with its own.
std::vector<double> AveragedStarts(const AcousticModel& model,
                                   const std::vector<float>& mono,
                                   const Sequence& seq,
                                   const Decoded& first,
                                   const AutoAlignOptions& options,
                                   AutoAlignTimings& timings) {
  const Sequence taken = Taken(seq, first.path);
  std::vector<double> starts;
  for (const double s : first.starts) {
    if (s >= 0) starts.push_back(s);
  }
  int grids = 1;
  for (int g = 1; g < options.grids; ++g) {
    Result<Decoded> d = Decode(model, mono, taken.slots, 0.01 * g / options.grids, false, timings);
    if (!d.ok()) continue;  // the shifted grid is a frame shorter: it may not fit; the others count
    for (size_t i = 0; i < starts.size(); ++i) starts[i] += d->starts[i];
    ++grids;
  }
  for (double& s : starts) s /= grids;

  return starts;
}

// The path's phones as intervals from `starts` (the first from 0, the last to the audio's end)
// with their confidences against the free phone loop `loop`, and the words they make.
void MakeIntervals(const Sequence& seq,
                   const Decoded& first,
                   const std::vector<double>& starts,
                   const std::vector<double>& loop,
                   const Pronunciation& pronunciation,
                   const AutoAlignOptions& options,
                   AutoAlignment& out) {
  std::vector<int> word_of;
  size_t k = 0;
  for (size_t i = 0; i < seq.slots.size(); ++i) {
    const AlignedSlot& s = first.path.slots[i];
    if (!s.present) continue;
    const double begin = k == 0 ? 0 : starts[k];
    const double end = k + 1 == starts.size() ? out.audio_s : starts[k + 1];
    const int n = s.end_frame - s.first_frame;
    const double per_frame = (s.acoustic - (loop[s.end_frame] - loop[s.first_frame])) / n;
    out.alignment.phones.push_back({seq.labels[i],
                                    begin,
                                    end,
                                    0,
                                    std::exp(std::min(0.0, per_frame) / options.confidence_scale)});
    word_of.push_back(seq.slots[i].word);
    ++k;
  }
  for (size_t i = 0; i < out.alignment.phones.size(); ++i) {
    const int w = word_of[i];
    if (w < 0) continue;
    if (i == 0 || word_of[i - 1] != w) {
      out.alignment.words.push_back(
          {pronunciation.words[w].text, out.alignment.phones[i].start, 0, 0, {}});
    }
    out.alignment.words.back().end = out.alignment.phones[i].end;
  }
}

// Moves the boundaries the search found: those next to pauses onto the loudness, unless the
// corrections teach pauses; then every boundary by the corrections. Every phone keeps the
// search's start in frames_start.
void MoveFramesBoundaries(const std::vector<float>& mono,
                          const AutoAlignOptions& options,
                          Alignment& alignment) {
  for (Interval& p : alignment.phones) p.frames_start = p.start;
  const bool taught = options.corrections != nullptr && !options.corrections->empty();
  if (options.refine_silence_edges && !(taught && options.corrections->TeachesPauses()))
    RefineSilenceEdges(mono, kRate, alignment, options.silence_edges);
  if (taught) options.corrections->Apply(alignment);
}

}  // namespace

Result<AutoAlignment> AutoAlign(const Audio& audio,
                                const Pronunciation& pronunciation,
                                const AcousticModel& model,
                                const AutoAlignOptions& options) {
  const Clock::time_point start = Clock::now();
  EFASE_RETURN_IF_ERROR(options.Check());
  if (pronunciation.words.empty()) return Status::Error("the text has no words to align");
  AutoAlignment out;
  out.audio_s = audio.seconds();
  if (out.audio_s > options.max_audio_s) return CheckAudio(audio, {}, options);
  Clock::time_point t0 = Clock::now();
  Result<std::vector<float>> mono = MonoAt(audio, kRate);
  if (!mono.ok()) return mono.status();
  out.timings.resample_ms = Ms(t0);
  EFASE_RETURN_IF_ERROR(CheckAudio(audio, *mono, options));
  if (const std::string w = ClippingWarning(audio); !w.empty()) out.warnings.push_back(w);

  Result<Sequence> seq = MakeSequence(pronunciation, model, options);
  if (!seq.ok()) return seq.status();
  int phones_spoken = 0;
  for (const PhoneSlot& s : seq->slots) phones_spoken += s.optional ? 0 : 1;
  if (phones_spoken > kMaxPhones) {
    return Status::Error("the text has " + std::to_string(phones_spoken) +
                         " phones; the aligner takes at most " + std::to_string(kMaxPhones) +
                         " at a time (one take or line)");
  }
  // Every phone takes two 10 ms frames at least: refused before any search is built.
  if (2.0 * phones_spoken * 0.01 > out.audio_s) {
    return Status::Error("the audio (" + Seconds(out.audio_s) +
                         " s) is too short for the text: its " + std::to_string(phones_spoken) +
                         " phones need at least " + Seconds(phones_spoken * 0.03) + " s");
  }
  Result<Decoded> first = Decode(model, *mono, seq->slots, 0, true, out.timings);
  if (!first.ok() && first.message().rfind("the audio is too short", 0) != 0) return first.status();
  if (!first.ok()) {
    return Status::Error("the audio (" + Seconds(out.audio_s) +
                         " s) is too short for the text: its " + std::to_string(phones_spoken) +
                         " phones need at least " + Seconds(phones_spoken * 0.03) + " s");
  }

  // How well the text explains the speech, against any sequence of phones.
  t0 = Clock::now();
  const std::vector<double> loop = PhoneLoop(model, first->scores, options.loop_insertion_penalty);
  out.timings.search_ms += Ms(t0);
  const int frames = first->scores.frames;
  double forced = 0;
  for (const AlignedSlot& s : first->path.slots) forced += s.acoustic;
  out.match_per_frame = (forced - loop[frames]) / frames;
  if (out.match_per_frame < -options.mismatch_per_frame) {
    return Status::Error("the speech does not match the text: aligned to it, the audio scores " +
                         Seconds(-out.match_per_frame) +
                         " a frame below any sequence of phones "
                         "(more than " +
                         Seconds(options.mismatch_per_frame) +
                         " means another text, or no speech); is it the right take?");
  }

  // The same path decoded on the later grids; boundaries averaged.
  const std::vector<double> starts =
      AveragedStarts(model, *mono, *seq, *first, options, out.timings);
  // Intervals, confidences and words.
  MakeIntervals(*seq, *first, starts, loop, pronunciation, options, out);
  MoveFramesBoundaries(*mono, options, out.alignment);
  EFASE_RETURN_IF_ERROR(CheckPausesAreQuiet(out.alignment, LevelsDb(*mono)));
  out.timings.total_ms = Ms(start);
  return out;
}

int LeastConfidentPhone(const Alignment& alignment) {
  int worst = -1;
  for (size_t i = 0; i < alignment.phones.size(); ++i) {
    const std::optional<double>& c = alignment.phones[i].confidence;
    if (c && (worst < 0 || *c < *alignment.phones[worst].confidence)) worst = static_cast<int>(i);
  }
  return worst;
}

std::string DescribeConfidence(const Alignment& alignment) {
  const int worst = LeastConfidentPhone(alignment);
  if (worst < 0) return "";
  double sum = 0;
  int n = 0;
  for (const Interval& p : alignment.phones) {
    if (p.confidence) sum += *p.confidence, ++n;
  }
  const Interval& w = alignment.phones[worst];
  char buf[200];
  std::snprintf(buf,
                sizeof buf,
                "%zu phones, mean confidence %.2f, least confident '%s' at %.2f s (%.2f)",
                alignment.phones.size(),
                sum / n,
                w.label.c_str(),
                w.start,
                *w.confidence);
  return buf;
}

Result<AutoAlignment> AutoAlignText(const Audio& audio,
                                    const std::string& text,
                                    const AutoAlignOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  Result<std::shared_ptr<const AcousticModel>> model = AcousticModel::Default();
  if (!model.ok()) return model.status();
  Result<Pronunciation> pronunciation = Pronounce(text);
  if (!pronunciation.ok()) return pronunciation.status();
  return AutoAlign(audio, *pronunciation, **model, options);
}

}  // namespace efase::align
