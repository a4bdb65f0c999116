#include "align/auto_align.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <sndfile.h>
#include <unistd.h>

#include "align/acoustic_model.h"
#include "align/audio.h"
#include "align/boundary_accuracy.h"
#include "align/boundary_corrections.h"
#include "align/formats.h"
#include "align/json_alignment.h"
#include "align/phone_set.h"
#include "align/pronounce.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"
#include "tests/support/test_voices.h"

namespace efase::align {
namespace {

namespace fs = std::filesystem;

constexpr const char* kSentence = "The quick brown fox jumps over the lazy dog.";

std::shared_ptr<const AcousticModel> Model() { return AcousticModel::Default().value(); }

// One sentence of flite's rms voice (not a voice the acoustic model was built on) and its truth.
const testing::VoiceSample& RmsSample() {
  static const testing::VoiceSample sample = [] {
    const fs::path dir = testing::ProcessTempDir("auto_align");
    fs::create_directories(dir);
    return testing::SpeakWith(testing::TestVoice::kFliteRms, {kSentence}, dir.string())
        .value()
        .front();
  }();
  return sample;
}

const Pronunciation& SentencePronunciation() {
  static const Pronunciation p = Pronounce(kSentence).value();
  return p;
}

std::vector<std::string> Labels(const std::vector<Interval>& intervals) {
  std::vector<std::string> out;
  for (const Interval& i : intervals) out.push_back(i.label);
  return out;
}

// Writes `audio` with libsndfile in `format` (SF_FORMAT_WAV | SF_FORMAT_PCM_24, say).
void WriteAudio(const fs::path& path, const Audio& audio, int format) {
  SF_INFO info{};
  info.samplerate = audio.rate_hz;
  info.channels = audio.channels;
  info.format = format;
  SNDFILE* file = sf_open(path.c_str(), SFM_WRITE, &info);
  ASSERT_NE(file, nullptr) << sf_strerror(nullptr);
  sf_writef_float(
      file, audio.samples.data(), static_cast<sf_count_t>(audio.samples.size() / audio.channels));
  sf_close(file);
}

Audio Tone(double seconds, int rate, double amplitude) {
  Audio a{rate, 1, {}};
  for (int i = 0; i < static_cast<int>(seconds * rate); ++i) {
    a.samples.push_back(
        static_cast<float>(amplitude * std::sin(2 * std::numbers::pi * 440.0 * i / rate)));
  }
  return a;
}

TEST(AcousticModel, ReadsDebiansUsEnglishModel) {
  Result<std::shared_ptr<const AcousticModel>> loaded =
      AcousticModel::Load(kDefaultAcousticModelDir);
  ASSERT_TRUE(loaded.ok()) << loaded.message();
  const AcousticModel& m = **loaded;
  EXPECT_EQ(m.phone_count(), 42);  // 39 ARPAbet phones, SIL, +NSN+, +SPN+
  EXPECT_EQ(m.senone_count(), 5126);
  EXPECT_EQ(m.densities(), 128);
  EXPECT_EQ(m.phone_name(m.silence()), "SIL");
  EXPECT_TRUE(m.IsFiller(m.PhoneId("+NSN+")));
  EXPECT_EQ(m.PhoneId("ZZ"), -1);
  EXPECT_EQ(m.feature_params().at("cmn"), "batch");
  // A triphone the model has, and its states' senones all mixing its base phone's codebook.
  const int ah = m.PhoneId("AH");
  const PhoneHmm hmm = m.Hmm(ah, m.PhoneId("B"), m.PhoneId("T"), WordPosition::kInternal);
  EXPECT_TRUE(hmm.context_dependent);
  for (int s : hmm.senones) EXPECT_EQ(m.SenoneCodebook(s), ah);
  EXPECT_FALSE(m.BaseHmm(ah).context_dependent);
  // Each senone's stream weights sum to 1; each state's transitions to 1.
  for (int s : {0, 1000, 5125}) {
    double sum = 0;
    for (int k = 0; k < m.densities(); ++k) sum += m.mixture_weights()[s * 3 * m.densities() + k];
    EXPECT_NEAR(sum, 1.0, 1e-4);
  }
  for (int from = 0; from < 3; ++from) {
    double sum = 0;
    for (int to = 0; to < 4; ++to) sum += std::exp(double{m.LogTransition(hmm.tmat, from, to)});
    EXPECT_NEAR(sum, 1.0, 1e-5);
  }
}

TEST(AcousticModel, RefusesAMissingOrTruncatedFile) {
  const fs::path dir = testing::CreateTestDir() / "model";
  fs::create_directories(dir);
  for (const char* f :
       {"mdef", "means", "variances", "sendump", "transition_matrices", "feat.params"}) {
    fs::copy_file(fs::path(kDefaultAcousticModelDir) / f, dir / f);
  }
  const auto expect_refused = [&](const char* says) {
    Result<std::shared_ptr<const AcousticModel>> m = AcousticModel::Load(dir.string());
    ASSERT_FALSE(m.ok()) << says;
    EXPECT_THAT(m.message(), HasSubstr(says)) << m.message();
  };
  const auto restore = [&](const char* f) {
    fs::copy_file(
        fs::path(kDefaultAcousticModelDir) / f, dir / f, fs::copy_options::overwrite_existing);
  };
  ASSERT_TRUE(AcousticModel::Load(dir.string()).ok());
  // Each file cut short, missing, or at odds with the others.
  fs::resize_file(dir / "means", fs::file_size(dir / "means") / 2);
  expect_refused("means: truncated");
  restore("means");
  fs::resize_file(dir / "mdef", fs::file_size(dir / "mdef") - 1000);
  expect_refused("mdef: truncated");
  restore("mdef");
  fs::remove(dir / "sendump");
  expect_refused("sendump: cannot open");
  restore("sendump");
  std::ofstream(dir / "feat.params", std::ios::app) << "-ncep 20\n";
  expect_refused("-ncep 20 is not supported");
  restore("feat.params");
  {
    // A context-tree node that points past the tree: the first triphone node's target.
    std::string bytes;
    {
      std::ifstream in(dir / "mdef", std::ios::binary);
      bytes.assign(std::istreambuf_iterator<char>(in), {});
    }
    const size_t names = bytes.find("ZH", bytes.find("+NSN+")) + 3;
    const size_t tree = (names + 3) / 4 * 4;
    const int32_t far = 0x7fffff00;
    std::memcpy(bytes.data() + tree + 4, &far, 4);  // node 0: ctx, children, then its target
    std::ofstream(dir / "mdef", std::ios::binary | std::ios::trunc) << bytes;
    expect_refused("points outside the tree");
  }
}

TEST(Pronounce, FestivalsFrontEndWithTokensAsWritten) {
  Result<Pronunciation> p = Pronounce("Jeff's father has 42 dogs, really.");
  ASSERT_TRUE(p.ok()) << p.message();
  std::vector<std::string> words;
  for (const PronouncedWord& w : p->words) words.push_back(w.text);
  EXPECT_EQ(words, (std::vector<std::string>{"Jeff's", "father", "has", "42", "dogs", "really"}));
  EXPECT_EQ(p->words[0].phones, (std::vector<std::string>{"jh", "eh", "f", "s"}));
  EXPECT_EQ(p->words[3].phones, (std::vector<std::string>{"f", "ao", "r", "t", "iy", "t", "uw"}));
  EXPECT_TRUE(p->words[4].phrase_break);  // the comma
  EXPECT_FALSE(p->words[2].phrase_break);
}

TEST(Pronounce, RefusesEmptyTextsAndWordsItCannotSay) {
  Result<Pronunciation> empty = Pronounce("  \t");
  ASSERT_FALSE(empty.ok());
  EXPECT_THAT(empty.message(), HasSubstr("empty"));
  Result<Pronunciation> chinese = Pronounce("hello 中文 there");
  ASSERT_FALSE(chinese.ok());
  EXPECT_THAT(chinese.message(), HasSubstr("cannot say '中文'")) << chinese.message();
  Result<std::vector<Pronunciation>> several = PronounceAll({"one", "", "three"});
  ASSERT_FALSE(several.ok());
  EXPECT_THAT(several.message(), HasSubstr("text 1 is empty")) << several.message();
}

TEST(MonoAt, ResamplesWithoutMovingTheSound) {
  // A click at 0.5 s in 48 kHz stereo lands at 0.5 s in 16 kHz mono.
  Audio a{48000, 2, std::vector<float>(48000 * 2, 0.f)};
  a.samples[24000 * 2] = a.samples[24000 * 2 + 1] = 1.f;
  Result<std::vector<float>> mono = MonoAt(a, 16000);
  ASSERT_TRUE(mono.ok()) << mono.message();
  EXPECT_NEAR(static_cast<double>(mono->size()), 16000, 2);
  const size_t peak = std::max_element(mono->begin(), mono->end()) - mono->begin();
  EXPECT_NEAR(static_cast<double>(peak), 8000, 1);
  // A 440 Hz tone keeps its amplitude (a band-limited converter, not dropped samples).
  Result<std::vector<float>> tone = MonoAt(Tone(1, 44100, 0.5), 16000);
  ASSERT_TRUE(tone.ok());
  EXPECT_NEAR(*std::max_element(tone->begin() + 100, tone->end() - 100), 0.5, 0.01);
}

TEST(AutoAlign, Nominal) {
  const testing::VoiceSample& sample = RmsSample();
  const Audio audio = ReadWav(sample.wav_path).value();
  Result<AutoAlignment> a = AutoAlign(audio, SentencePronunciation(), *Model());
  ASSERT_TRUE(a.ok()) << a.message();
  // Contiguous Festival phones from 0 to the audio's end; a valid alignment.
  EXPECT_EQ(a->alignment.phones.front().start, 0);
  EXPECT_DOUBLE_EQ(a->alignment.phones.back().end, audio.seconds());
  EXPECT_TRUE(Validate(a->alignment, {.duration_s = audio.seconds()}).empty());
  EXPECT_EQ(Labels(a->alignment.words),
            (std::vector<std::string>{
                "The", "quick", "brown", "fox", "jumps", "over", "the", "lazy", "dog"}));
  for (const Interval& p : a->alignment.phones) {
    ASSERT_TRUE(p.confidence.has_value()) << p.label;
    EXPECT_GE(*p.confidence, 0);
    EXPECT_LE(*p.confidence, 1);
  }
  EXPECT_THAT(DescribeConfidence(a->alignment), HasSubstr("least confident"));
  // The confidences survive the JSON format (the store keeps revisions as JSON).
  std::vector<Problem> problems;
  const Alignment back = ParseJsonAlignment(WriteJsonAlignment(a->alignment), problems).value();
  EXPECT_TRUE(problems.empty());
  EXPECT_EQ(back.phones[3].confidence, a->alignment.phones[3].confidence);
  EXPECT_GT(a->match_per_frame, -1);
  // Against flite's own segment times: most boundaries within 20 ms.
  BoundaryErrors errors;
  CompareBoundaries(sample.truth, a->alignment.phones, errors);
  std::vector<double> all = errors.between_phones_ms;
  all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
  const AccuracySummary s = Summarize(all);
  EXPECT_GE(s.boundaries, errors.reference_boundaries - 2);
  EXPECT_GE(s.within_20, 0.75) << FormatSummary(s);
  EXPECT_GE(s.within_50, 0.95) << FormatSummary(s);
  EXPECT_LT(s.mean_ms, 20) << FormatSummary(s);
}

TEST(AutoAlign, BoundariesNextToPausesLieWhereTheSoundStartsAndStops) {
  // Against flite's segment times, the boundaries next to the sentence's pauses: placed on the
  // loudness, nearer than where the frames put them.
  const testing::VoiceSample& sample = RmsSample();
  const Audio audio = ReadWav(sample.wav_path).value();
  AutoAlignOptions frames_only;
  frames_only.refine_silence_edges = false;
  auto silence_error = [&](const AutoAlignOptions& options) {
    const AutoAlignment a = AutoAlign(audio, SentencePronunciation(), *Model(), options).value();
    BoundaryErrors errors;
    CompareBoundaries(sample.truth, a.alignment.phones, errors);
    EXPECT_GE(errors.next_to_silence_ms.size(), 2u);
    return Summarize(errors.next_to_silence_ms).mean_ms;
  };
  const double refined = silence_error({}), framed = silence_error(frames_only);
  EXPECT_LT(refined, framed);
  EXPECT_LT(refined, 10) << "frames alone: " << framed << " ms";
}

TEST(AutoAlign, KeepsTheSearchsStartOfEveryPhoneAndIsTaughtAgainstIt) {
  const testing::VoiceSample& sample = RmsSample();
  const Audio audio = ReadWav(sample.wav_path).value();
  AutoAlignOptions frames_only;
  frames_only.refine_silence_edges = false;
  const Alignment frames =
      AutoAlign(audio, SentencePronunciation(), *Model(), frames_only).value().alignment;
  const Alignment refined = AutoAlign(audio, SentencePronunciation(), *Model()).value().alignment;
  ASSERT_EQ(refined.phones.size(), frames.phones.size());
  int moved = 0;
  for (size_t i = 0; i < frames.phones.size(); ++i) {
    ASSERT_TRUE(frames.phones[i].frames_start.has_value()) << i;
    ASSERT_TRUE(refined.phones[i].frames_start.has_value()) << i;
    EXPECT_EQ(*frames.phones[i].frames_start, frames.phones[i].start) << i;
    EXPECT_EQ(*refined.phones[i].frames_start, frames.phones[i].start) << i;
    moved += refined.phones[i].start != frames.phones[i].start;
  }
  EXPECT_GE(moved, 2);  // the sentence's first phone and its last pause, on the loudness
  // The search's starts survive the JSON format (the store keeps revisions as JSON).
  std::vector<Problem> problems;
  const Alignment back = ParseJsonAlignment(WriteJsonAlignment(refined), problems).value();
  EXPECT_TRUE(problems.empty());
  for (size_t i = 0; i < back.phones.size(); ++i)
    EXPECT_EQ(back.phones[i].frames_start, refined.phones[i].frames_start) << i;

  // What a person corrects teaches against the search: the refined revision left as it was
  // teaches exactly the moves the loudness made.
  std::vector<BoundaryExample> examples;
  BoundaryCorrections::AddExamples(refined.phones, refined.phones, examples);
  int taught_moves = 0;
  for (const BoundaryExample& e : examples) taught_moves += e.corrected_s != e.automatic_s;
  EXPECT_EQ(taught_moves, moved);
  // Corrections that say "15 ms later than the search" (as from two takes): every boundary is
  // the search's moved by them, pauses too, and never placed on the loudness first.
  std::vector<BoundaryExample> later;
  for (int take = 0; take < 2; ++take)
    BoundaryCorrections::AddExamples(refined.phones, frames.phones, later);
  for (BoundaryExample& e : later) e.corrected_s += 0.015;
  auto taught_by = [&](const std::vector<BoundaryExample>& lessons, const Alignment& moved_from) {
    const auto c =
        std::make_shared<const BoundaryCorrections>(BoundaryCorrections::Learn(lessons, 2).value());
    Alignment expected = moved_from;
    c->Apply(expected);
    AutoAlignOptions taught;
    taught.corrections = c;
    const Alignment a =
        AutoAlign(audio, SentencePronunciation(), *Model(), taught).value().alignment;
    ASSERT_EQ(a.phones.size(), expected.phones.size());
    int shifted = 0;
    for (size_t i = 0; i < a.phones.size(); ++i) {
      EXPECT_DOUBLE_EQ(a.phones[i].start, expected.phones[i].start) << i;
      EXPECT_EQ(a.phones[i].frames_start, frames.phones[i].start) << i;
      shifted += a.phones[i].start > moved_from.phones[i].start + 0.005;
    }
    EXPECT_GT(shifted, static_cast<int>(a.phones.size()) / 2);
  };
  ASSERT_TRUE(BoundaryCorrections::Learn(later, 2)->TeachesPauses());
  taught_by(later, frames);
  // A revision that kept no search's starts (made before the aligner kept them) teaches nothing
  // about pauses, so pauses are placed on the loudness first, then moved by the corrections.
  Alignment old_revision = refined;
  for (Interval& p : old_revision.phones) p.frames_start.reset();
  std::vector<BoundaryExample> old;
  for (int take = 0; take < 2; ++take)
    BoundaryCorrections::AddExamples(old_revision.phones, frames.phones, old);
  for (const BoundaryExample& e : old) EXPECT_TRUE(e.left != "SIL" && e.right != "SIL");
  for (BoundaryExample& e : old) e.corrected_s += 0.015;
  ASSERT_FALSE(BoundaryCorrections::Learn(old, 2)->TeachesPauses());
  taught_by(old, refined);
}

TEST(AutoAlign, AnyRateChannelsAndSampleFormatGiveTheSameBoundaries) {
  const testing::VoiceSample& sample = RmsSample();
  const Audio audio = ReadWav(sample.wav_path).value();
  const AutoAlignment reference = AutoAlign(audio, SentencePronunciation(), *Model()).value();
  const fs::path dir = testing::CreateTestDir();
  // The same speech at 48 kHz stereo 24-bit and at 44.1 kHz float.
  struct Variant {
    int rate, channels, format;
  };
  for (const Variant v : {Variant{48000, 2, SF_FORMAT_WAV | SF_FORMAT_PCM_24},
                          Variant{44100, 1, SF_FORMAT_WAV | SF_FORMAT_FLOAT},
                          Variant{8000, 1, SF_FORMAT_WAV | SF_FORMAT_PCM_16}}) {
    Audio up{v.rate, 1, MonoAt(audio, v.rate).value()};
    if (v.channels == 2) {
      std::vector<float> stereo;
      for (float x : up.samples) stereo.insert(stereo.end(), {x, x});
      up.samples = stereo;
      up.channels = 2;
    }
    const fs::path path = dir / ("v" + std::to_string(v.rate) + ".wav");
    WriteAudio(path, up, v.format);
    const Audio back = ReadWav(path.string()).value();
    Result<AutoAlignment> a = AutoAlign(back, SentencePronunciation(), *Model());
    ASSERT_TRUE(a.ok()) << v.rate << ": " << a.message();
    BoundaryErrors errors;
    CompareBoundaries(reference.alignment.phones, a->alignment.phones, errors);
    std::vector<double> all = errors.between_phones_ms;
    all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
    const AccuracySummary s = Summarize(all);
    EXPECT_GE(s.boundaries, errors.reference_boundaries - 2) << v.rate;
    // 8 kHz telephone speech loses the top half of the spectrum the model hears.
    EXPECT_GE(s.within_20, v.rate == 8000 ? 0.7 : 0.95) << v.rate << ": " << FormatSummary(s);
  }
}

TEST(AutoAlign, RecordedSpeechInSharedData) {
  const std::optional<fs::path> shared = testing::SharedDataDirIfPresent();
  if (!shared) GTEST_SKIP() << "../shared/data is not here (a clone of the repository on its own)";
  const fs::path dir = *shared / "speech";
  const Audio audio = ReadWav((dir / "mary.wav").string()).value();  // 48 kHz, a real speaker
  Result<AutoAlignment> a = AutoAlignText(audio, "Mary rolled the barrel");
  ASSERT_TRUE(a.ok()) << a.message();
  ReadOptions words_tier;
  words_tier.tier = "word";
  const ReadResult hand = ReadAlignmentFile((dir / "mary.TextGrid").string(), words_tier).value();
  std::vector<Interval> hand_words;
  for (const Interval& w : hand.alignment.phones) {
    if (w.label != "pau") hand_words.push_back(w);
  }
  ASSERT_EQ(a->alignment.words.size(), hand_words.size());
  for (size_t i = 0; i < hand_words.size(); ++i) {
    EXPECT_NEAR(a->alignment.words[i].start, hand_words[i].start, 0.05) << hand_words[i].label;
    EXPECT_NEAR(a->alignment.words[i].end, hand_words[i].end, 0.05) << hand_words[i].label;
  }
}

TEST(AutoAlign, RefusesSpeechThatDoesNotMatchTheText) {
  const Audio audio = ReadWav(RmsSample().wav_path).value();
  Result<AutoAlignment> a =
      AutoAlignText(audio, "Please call Stella and ask her to bring these things.");
  ASSERT_FALSE(a.ok());
  EXPECT_THAT(a.message(), HasSubstr("does not match the text")) << a.message();
}

TEST(AutoAlign, RefusesSilenceAndNoise) {
  Audio silence{16000, 1, std::vector<float>(32000, 0.f)};
  Result<AutoAlignment> quiet = AutoAlign(silence, SentencePronunciation(), *Model());
  ASSERT_FALSE(quiet.ok());
  EXPECT_THAT(quiet.message(), HasSubstr("silent")) << quiet.message();
  Audio noise{16000, 1, {}};
  uint32_t state = 12345;
  for (int i = 0; i < 48000; ++i) {
    state = state * 1664525u + 1013904223u;
    noise.samples.push_back(static_cast<float>(static_cast<int32_t>(state) / 2147483648.0 * 0.3));
  }
  Result<AutoAlignment> hiss = AutoAlign(noise, SentencePronunciation(), *Model());
  ASSERT_FALSE(hiss.ok()) << "noise was aligned";
  EXPECT_TRUE(hiss.message().find("does not match the text") != std::string::npos ||
              hiss.message().find("or is it noise?") != std::string::npos)
      << hiss.message();
}

TEST(AutoAlign, WarnsOfClippingAndStillAligns) {
  Audio loud = ReadWav(RmsSample().wav_path).value();
  for (float& x : loud.samples) x = std::clamp(x * 8.f, -1.f, 1.f);
  Result<AutoAlignment> a = AutoAlign(loud, SentencePronunciation(), *Model());
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_EQ(a->warnings.size(), 1u);
  EXPECT_THAT(a->warnings[0], HasSubstr("clipped")) << a->warnings[0];
}

TEST(AutoAlign, RefusesAudioTooShortOrTooLongForTheText) {
  const Audio audio = ReadWav(RmsSample().wav_path).value();
  Audio cut = audio;
  cut.samples.resize(audio.rate_hz / 4);  // 0.25 s for 9 words
  Result<AutoAlignment> short_audio = AutoAlign(cut, SentencePronunciation(), *Model());
  ASSERT_FALSE(short_audio.ok());
  EXPECT_THAT(short_audio.message(), HasSubstr("too short")) << short_audio.message();
  // The take's speech said twice, with the text once: refused, as sound the text leaves out or
  // as speech that does not match it.
  Audio twice = audio;
  twice.samples.insert(twice.samples.end(), audio.samples.begin(), audio.samples.end());
  Result<AutoAlignment> extra = AutoAlign(twice, SentencePronunciation(), *Model());
  ASSERT_FALSE(extra.ok());
  EXPECT_TRUE(extra.message().find("sound as loud as the speech") != std::string::npos ||
              extra.message().find("does not match the text") != std::string::npos)
      << extra.message();
  // Long quiet before and after the speech is no problem: it is silence.
  Audio padded = audio;
  padded.samples.insert(padded.samples.begin(), audio.rate_hz * 3, 0.f);
  padded.samples.insert(padded.samples.end(), audio.rate_hz * 3, 0.f);
  Result<AutoAlignment> quiet = AutoAlign(padded, SentencePronunciation(), *Model());
  ASSERT_TRUE(quiet.ok()) << quiet.message();
  EXPECT_EQ(quiet->alignment.phones.front().label, "pau");
  EXPECT_GT(quiet->alignment.phones.front().end, 2.9);
}

TEST(AutoAlign, RefusesAudioLongerThanItsLimit) {
  // Ten minutes: refused before anything is computed.
  Audio ten_minutes{8000, 1, std::vector<float>(8000 * 600, 0.1f)};
  Result<AutoAlignment> a = AutoAlign(ten_minutes, SentencePronunciation(), *Model());
  ASSERT_FALSE(a.ok());
  EXPECT_THAT(a.message(), HasSubstr("600.00 s long; the aligner takes at most 120.00 s"))
      << a.message();
}

TEST(AutoAlign, SeveralGridsAndPausesOnlyAtPhraseBreaks) {
  const Audio audio = ReadWav(RmsSample().wav_path).value();
  const AutoAlignment one = AutoAlign(audio, SentencePronunciation(), *Model()).value();
  // Two grids 5 ms apart, averaged: the same phones, each boundary within a frame of one grid's.
  AutoAlignOptions two;
  two.grids = 2;
  const AutoAlignment averaged = AutoAlign(audio, SentencePronunciation(), *Model(), two).value();
  ASSERT_EQ(Labels(averaged.alignment.phones), Labels(one.alignment.phones));
  for (size_t i = 1; i < one.alignment.phones.size(); ++i) {
    EXPECT_NEAR(averaged.alignment.phones[i].start, one.alignment.phones[i].start, 0.0101) << i;
  }
  // Without a pause allowed between words (no phrase break in this sentence), silence only at
  // the ends.
  AutoAlignOptions ends;
  ends.pauses_between_words = false;
  const AutoAlignment closed = AutoAlign(audio, SentencePronunciation(), *Model(), ends).value();
  const std::vector<std::string> labels = Labels(closed.alignment.phones);
  EXPECT_EQ(std::count(labels.begin() + 1, labels.end() - 1, "pau"), 0) << labels.size();
}

TEST(AutoAlignOptions, CheckNamesTheField) {
  AutoAlignOptions o;
  o.grids = 0;
  EXPECT_THAT(o.Check().message(), HasSubstr("grids"));
  o = {};
  o.mismatch_per_frame = -1;
  EXPECT_THAT(o.Check().message(), HasSubstr("mismatch_per_frame"));
  EXPECT_TRUE(AutoAlignOptions{}.Check().ok());
}

TEST(ModelPhonesFor, MapsFestivalsPhonesOntoTheModels) {
  EXPECT_EQ(ModelPhonesFor("ax"), (std::vector<std::string>{"AH"}));
  EXPECT_EQ(ModelPhonesFor("dx"), (std::vector<std::string>{"T", "D"}));
  EXPECT_EQ(ModelPhonesFor("pau"), (std::vector<std::string>{"SIL"}));
  EXPECT_EQ(ModelPhonesFor("zh"), (std::vector<std::string>{"ZH"}));
  // Every Festival phone has a phone in the model.
  const auto model = Model();
  for (const std::string& p : FestivalPhones()) {
    for (const std::string& m : ModelPhonesFor(p)) EXPECT_GE(model->PhoneId(m), 0) << p;
  }
}

TEST(CompareBoundaries, MatchesSequencesAndSplitsSilence) {
  const std::vector<Interval> truth = {{"pau", 0, 0.2},
                                       {"hh", 0.2, 0.3},
                                       {"ax", 0.3, 0.4},
                                       {"l", 0.4, 0.5},
                                       {"ow", 0.5, 0.7},
                                       {"pau", 0.7, 1.0}};
  // An aligner that said "ah" for "ax" (one model phone) and dropped the "l".
  const std::vector<Interval> found = {{"pau", 0, 0.21},
                                       {"HH", 0.21, 0.3},
                                       {"AH0", 0.3, 0.45},
                                       {"ow", 0.45, 0.72},
                                       {"pau", 0.72, 1.0}};
  BoundaryErrors e;
  CompareBoundaries(truth, found, e);
  EXPECT_EQ(e.reference_boundaries, 5);
  ASSERT_EQ(e.between_phones_ms.size(), 1u);  // hh|ax; ax|l and l|ow are not in both
  EXPECT_NEAR(e.between_phones_ms[0], 0, 1e-9);
  ASSERT_EQ(e.next_to_silence_ms.size(), 2u);
  EXPECT_NEAR(e.next_to_silence_ms[0], 10, 1e-9);
  EXPECT_NEAR(e.next_to_silence_ms[1], 20, 1e-9);
  const AccuracySummary s = Summarize({5, 15, 22, 60});
  EXPECT_DOUBLE_EQ(s.within_10, 0.25);
  EXPECT_DOUBLE_EQ(s.within_20, 0.5);
  EXPECT_DOUBLE_EQ(s.within_25, 0.75);
  EXPECT_DOUBLE_EQ(s.mean_ms, 25.5);
}

}  // namespace
}  // namespace efase::align
