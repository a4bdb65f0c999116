// The automatic aligner (align/auto_align.h): its accuracy on voices the acoustic model was not
// built on, each with its own true phone times, and its speed.
//
//   build/tests/bench/align_bench [--sentences N] [--taught N] [--grids G] [--reuse]
//                                 [--voices a,b] [--no-silence-edges] [--rise R] [--fall F]
//                                 [--contrast DB] [--boundaries FILE.csv] [benchmark flags]
// --reuse: align the voices' samples of an earlier run of the same sentences again (in
// $TMPDIR/efase-align-bench) instead of speaking them anew; --taught N (default 20; 0: none):
// also align the test sentences with boundary corrections learned from N other sentences of the
// same voice, their truth standing for a linguist's corrections (--shrink S: the corrections'
// CorrectionOptions.shrink); --no-silence-edges: the frames' own boundaries next to pauses,
// --rise/--fall/--contrast: align/silence_edges.h's settings; --boundaries: every matched
// boundary (voice, taught, wav, left, right, reference_s, found_s) as CSV, for a closer look.
//
// First prints, per voice, the share of boundaries within 10/20/25/50 ms of the truth and the
// mean error, in all and split into boundaries between two phones and next to silence (as the
// aligner comes, then taught by the voice's corrected takes); then the
// hand-labelled recording in shared/data/speech (word and phone tiers), when it is there; then
// times whole takes with Google Benchmark.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <benchmark/benchmark.h>

#include "align/auto_align.h"
#include "align/boundary_accuracy.h"
#include "align/boundary_corrections.h"
#include "align/formats.h"
#include "base/text.h"
#include "sim/sentences.h"

#include "tests/support/test_voices.h"

namespace efase {
namespace {

int g_sentences = 30;
std::string g_dir;
FILE* g_boundaries = nullptr;  // --boundaries FILE: every matched boundary as CSV

align::AutoAlignOptions g_options;

// The voice's samples of `texts`, spoken now into `dir`, or read back from an earlier run of the
// same texts (--reuse): <dir>/<voice>.samples holds each text's line, WAV and truth.
Result<std::vector<testing::VoiceSample>> Samples(testing::TestVoice voice,
                                                  const std::vector<std::string>& texts,
                                                  const std::string& dir,
                                                  bool reuse) {
  const std::string index = dir + "/" + testing::VoiceName(voice) + ".samples";
  if (reuse) {
    std::ifstream in(index);
    std::vector<testing::VoiceSample> out;
    std::string text, wav, line;
    while (std::getline(in, text) && std::getline(in, wav) && std::getline(in, line)) {
      testing::VoiceSample s{text, wav, {}};
      std::istringstream fields(line);
      std::string label;
      double end = 0;
      while (fields >> label >> end)
        s.truth.push_back({label, s.truth.empty() ? 0 : s.truth.back().end, end, 0});
      out.push_back(std::move(s));
    }
    if (out.size() == texts.size()) {
      bool same = true;
      for (size_t i = 0; i < texts.size(); ++i) same = same && out[i].text == texts[i];
      if (same) return out;
    }
  }
  Result<std::vector<testing::VoiceSample>> spoken = testing::SpeakWith(voice, texts, dir);
  if (!spoken.ok()) return spoken;
  std::ofstream out(index);
  for (const testing::VoiceSample& s : *spoken) {
    out << s.text << "\n" << s.wav_path << "\n";
    for (const align::Interval& i : s.truth) out << i.label << " " << i.end << " ";
    out << "\n";
  }
  return spoken;
}

bool g_reuse = false;
// --voices a,b: the voices measured (default the test voices; ked_diphone is the development
// voice the aligner's settings are chosen on).
std::vector<testing::TestVoice> g_voices = testing::AllTestVoices();
int g_taught = 20;  // --taught N: corrected takes a voice's corrections are learned from
align::CorrectionOptions g_correction_options;  // --shrink S

// Aligns every sample with `options` and prints how far its boundaries lie from the truth.
void Evaluate(testing::TestVoice voice,
              const std::string& heading,
              const std::vector<testing::VoiceSample>& samples,
              const align::AutoAlignOptions& options) {
  align::BoundaryErrors errors;
  double audio_s = 0, align_ms = 0;
  int failed = 0;
  for (const testing::VoiceSample& s : samples) {
    Result<align::Audio> audio = align::ReadWav(s.wav_path);
    Result<align::AutoAlignment> a = audio.ok() ? align::AutoAlignText(*audio, s.text, options)
                                                : Result<align::AutoAlignment>(audio.status());
    if (!a.ok()) {
      std::printf("  %s: %s\n", s.text.c_str(), a.message().c_str());
      ++failed;
      continue;
    }
    audio_s += a->audio_s;
    align_ms += a->timings.total_ms;
    const size_t before = errors.matched.size();
    align::CompareBoundaries(s.truth, a->alignment.phones, errors);
    for (size_t k = before; g_boundaries != nullptr && k < errors.matched.size(); ++k) {
      const align::MatchedBoundary& m = errors.matched[k];
      std::fprintf(g_boundaries,
                   "%s,%d,%s,%s,%s,%.5f,%.5f\n",
                   testing::VoiceName(voice).c_str(),
                   options.corrections != nullptr ? 1 : 0,
                   s.wav_path.c_str(),
                   m.left.c_str(),
                   m.right.c_str(),
                   m.reference_s,
                   m.found_s);
    }
  }
  std::vector<double> all = errors.between_phones_ms;
  all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
  std::printf("%-12s %s: %d takes, %.1f s of audio, %d failed, %.0fx real time (acoustics only)\n",
              testing::VoiceName(voice).c_str(),
              heading.c_str(),
              static_cast<int>(samples.size()),
              audio_s,
              failed,
              align_ms > 0 ? audio_s * 1000 / align_ms : 0.0);
  std::printf("  all         %s\n", align::FormatSummary(align::Summarize(all)).c_str());
  std::printf("  phones      %s\n",
              align::FormatSummary(align::Summarize(errors.between_phones_ms)).c_str());
  std::printf("  silence     %s\n",
              align::FormatSummary(align::Summarize(errors.next_to_silence_ms)).c_str());
  std::printf("  (of %d true boundaries, %zu matched)\n", errors.reference_boundaries, all.size());
}

void PrintVoice(testing::TestVoice voice) {
  const std::vector<std::string> texts = sim::MakeSentences(g_sentences, 7);
  Result<std::vector<testing::VoiceSample>> samples = Samples(voice, texts, g_dir, g_reuse);
  if (!samples.ok()) {
    std::printf(
        "%-12s skipped: %s\n", testing::VoiceName(voice).c_str(), samples.message().c_str());
    return;
  }
  Evaluate(voice, "as it comes", *samples, g_options);
  if (g_taught <= 0) return;

  // Other sentences of the same voice stand for the takes a linguist corrected: their truth
  // against the aligner's boundaries teaches the corrections, which the test sentences then get.
  std::vector<std::string> lessons;
  for (const std::string& t : sim::MakeSentences(2 * g_taught, 29)) {
    if (std::find(texts.begin(), texts.end(), t) == texts.end() &&
        static_cast<int>(lessons.size()) < g_taught) {
      lessons.push_back(t);
    }
  }
  Result<std::vector<testing::VoiceSample>> taught =
      Samples(voice, lessons, g_dir + "/taught", g_reuse);
  if (!taught.ok()) {
    std::printf("  taught skipped: %s\n", taught.message().c_str());
    return;
  }
  std::vector<align::BoundaryExample> examples;
  int takes = 0;
  for (const testing::VoiceSample& s : *taught) {
    Result<align::Audio> audio = align::ReadWav(s.wav_path);
    Result<align::AutoAlignment> a = audio.ok() ? align::AutoAlignText(*audio, s.text, g_options)
                                                : Result<align::AutoAlignment>(audio.status());
    if (!a.ok()) continue;
    align::BoundaryCorrections::AddExamples(a->alignment.phones, s.truth, examples);
    ++takes;
  }
  Result<align::BoundaryCorrections> learned =
      align::BoundaryCorrections::Learn(examples, takes, g_correction_options);
  if (!learned.ok()) {
    std::printf("  taught skipped: %s\n", learned.message().c_str());
    return;
  }
  align::AutoAlignOptions options = g_options;
  options.corrections = std::make_shared<const align::BoundaryCorrections>(std::move(*learned));
  Evaluate(voice, "taught by " + std::to_string(takes) + " corrected takes", *samples, options);
}

void PrintMary() {
  const char* shared = std::getenv("EFASE_SHARED_DATA");
  const std::filesystem::path dir =
      std::filesystem::path(shared ? shared : "../shared/data") / "speech";
  if (!std::filesystem::exists(dir / "mary.wav")) {
    std::printf("mary        skipped: %s not found\n", (dir / "mary.wav").c_str());
    return;
  }
  Result<align::Audio> audio = align::ReadWav((dir / "mary.wav").string());
  align::ReadOptions phones_tier, words_tier;
  phones_tier.tier = "phone";
  words_tier.tier = "word";
  Result<align::ReadResult> phones =
      align::ReadAlignmentFile((dir / "mary.TextGrid").string(), phones_tier);
  Result<align::ReadResult> words =
      align::ReadAlignmentFile((dir / "mary.TextGrid").string(), words_tier);
  if (!audio.ok() || !phones.ok() || !words.ok()) {
    std::printf("mary        cannot read: %s%s%s\n",
                audio.message().c_str(),
                phones.message().c_str(),
                words.message().c_str());
    return;
  }
  Result<align::AutoAlignment> a = align::AutoAlignText(*audio, "Mary rolled the barrel");
  if (!a.ok()) {
    std::printf("mary        %s\n", a.message().c_str());
    return;
  }
  align::BoundaryErrors p;
  align::CompareBoundaries(phones->alignment.phones, a->alignment.phones, p);
  std::vector<double> all = p.between_phones_ms;
  all.insert(all.end(), p.next_to_silence_ms.begin(), p.next_to_silence_ms.end());
  std::printf("mary (real speech, hand labels; one sentence: a sanity check)\n");
  std::printf("  phones      %s\n", align::FormatSummary(align::Summarize(all)).c_str());
  std::vector<double> word_errors;
  for (const align::Interval& truth : words->alignment.phones) {
    if (truth.label == "pau") continue;
    for (const align::Interval& w : a->alignment.words) {
      std::string lower = w.label;
      for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      std::string t = truth.label;
      for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (lower == t) {
        word_errors.push_back(1000 * std::fabs(w.start - truth.start));
        word_errors.push_back(1000 * std::fabs(w.end - truth.end));
      }
    }
  }
  std::printf("  word edges  %s\n", align::FormatSummary(align::Summarize(word_errors)).c_str());
}

void BM_AlignTake(benchmark::State& state) {
  const std::vector<std::string> texts = sim::MakeSentences(1, 11);
  Result<std::vector<testing::VoiceSample>> samples =
      testing::SpeakWith(testing::TestVoice::kFliteRms, texts, g_dir + "/take");
  if (!samples.ok()) {
    state.SkipWithError(samples.message().c_str());
    return;
  }
  const align::Audio audio = align::ReadWav(samples->front().wav_path).value();
  const align::Pronunciation pron = align::Pronounce(texts.front()).value();
  const auto model = align::AcousticModel::Default().value();
  for (auto _ : state) {
    Result<align::AutoAlignment> a = align::AutoAlign(audio, pron, *model);
    benchmark::DoNotOptimize(a);
  }
  state.counters["audio_s"] = audio.seconds();
  state.counters["x_real_time"] =
      benchmark::Counter(audio.seconds() * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_AlignTake)->Unit(benchmark::kMillisecond);

void BM_LoadModel(benchmark::State& state) {
  for (auto _ : state) {
    auto model = align::AcousticModel::Load(align::kDefaultAcousticModelDir);
    benchmark::DoNotOptimize(model);
  }
}
BENCHMARK(BM_LoadModel)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace efase

int main(int argc, char** argv) {
  std::vector<char*> rest = {argv[0]};
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--sentences") == 0 && i + 1 < argc) {
      efase::g_sentences = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--reuse") == 0) {
      efase::g_reuse = true;
    } else if (std::strcmp(argv[i], "--grids") == 0 && i + 1 < argc) {
      efase::g_options.grids = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--shrink") == 0 && i + 1 < argc) {
      efase::g_correction_options.shrink = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--taught") == 0 && i + 1 < argc) {
      efase::g_taught = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--no-silence-edges") == 0) {
      efase::g_options.refine_silence_edges = false;
    } else if (std::strcmp(argv[i], "--rise") == 0 && i + 1 < argc) {
      efase::g_options.silence_edges.rise = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--fall") == 0 && i + 1 < argc) {
      efase::g_options.silence_edges.fall = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--contrast") == 0 && i + 1 < argc) {
      efase::g_options.silence_edges.min_contrast_db = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--voices") == 0 && i + 1 < argc) {
      efase::g_voices.clear();
      for (std::string_view name : efase::SplitFields(argv[++i], ',')) {
        std::optional<efase::testing::TestVoice> v = efase::testing::VoiceNamed(std::string(name));
        if (!v) {
          std::fprintf(
              stderr, "align_bench: no voice '%.*s'\n", static_cast<int>(name.size()), name.data());
          return 2;
        }
        efase::g_voices.push_back(*v);
      }
    } else if (std::strcmp(argv[i], "--boundaries") == 0 && i + 1 < argc) {
      efase::g_boundaries = std::fopen(argv[++i], "w");
      if (efase::g_boundaries != nullptr)
        std::fprintf(efase::g_boundaries, "voice,taught,wav,left,right,reference_s,found_s\n");
    } else {
      rest.push_back(argv[i]);
    }
  }
  efase::g_dir = (std::filesystem::temp_directory_path() / "efase-align-bench").string();
  std::filesystem::create_directories(efase::g_dir + "/take");  // the timed take's own folder
  std::filesystem::create_directories(efase::g_dir + "/taught");
  for (efase::testing::TestVoice v : efase::g_voices) efase::PrintVoice(v);
  efase::PrintMary();
  if (efase::g_boundaries != nullptr) std::fclose(efase::g_boundaries);
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
