#include "synth/input.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "align/audio.h"
#include "align/auto_align.h"
#include "align/emotion_modifiers.h"
#include "align/formats.h"
#include "align/phone_set.h"
#include "align/speech.h"
#include "base/text.h"

namespace efase::synth {
namespace {

constexpr double kTolerance = 0.5 / 120.0;  // half a frame at the paper's rate

Result<std::string> ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open");
  std::ostringstream s;
  s << in.rdbuf();
  if (s.str().size() > (size_t{16} << 20)) return Status::Error(path + ": larger than 16 MiB");
  return s.str();
}

std::string Seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", s);
  return buf;
}

// The first problem of a file, and how many more there are, on one line.
Status FirstProblem(const std::string& path, const std::vector<align::Problem>& problems) {
  std::string message = align::FormatProblems(path, {problems.front()});
  if (problems.size() > 1) {
    message += " (and " + std::to_string(problems.size() - 1) + " more problem" +
               (problems.size() > 2 ? "s" : "") + ")";
  }
  return Status::Error(message);
}

}  // namespace

namespace {

Result<std::vector<align::Interval>> PhonesOf(Result<align::ReadResult> read,
                                              const std::string& name) {
  if (!read.ok()) return read.status();
  if (!read.value().problems.empty()) return FirstProblem(name, read.value().problems);
  if (read.value().alignment.phones.empty()) return Status::Error(name + ": no phones");
  return read.value().alignment.phones;
}

}  // namespace

Result<std::vector<align::Interval>> ReadPhonemeFile(const std::string& path) {
  return PhonesOf(align::ReadAlignmentFile(path), path);
}

Result<std::vector<align::Interval>> ParsePhonemes(std::string_view text, const std::string& name) {
  return PhonesOf(align::ReadAlignment(text, name), name);
}

Result<std::vector<align::Interval>> ParseEmotions(std::string_view text, const std::string& name) {
  std::vector<align::Problem> problems;
  std::vector<align::Interval> intervals = align::ParseEmotionModifiers(text, problems);
  if (!problems.empty()) return FirstProblem(name, problems);
  return intervals;
}

Result<std::vector<align::Interval>> ReadEmotionFile(const std::string& path) {
  Result<std::string> text = ReadText(path);
  if (!text.ok()) return text.status();
  return ParseEmotions(text.value(), path);
}

Result<std::map<int, int64_t>> ParseConstraints(std::string_view text, const std::string& name) {
  std::map<int, int64_t> constraints;
  int number = 0;
  for (std::string_view line : SplitFields(text, '\n')) {
    ++number;
    const size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    line = Trim(line);
    if (line.empty()) continue;
    const std::string where = name + ":" + std::to_string(number);
    const std::vector<std::string_view> f = SplitWhitespace(line);
    const std::optional<long long> index = f.size() == 2 ? ParseInt(f[0]) : std::nullopt;
    const std::optional<long long> node = f.size() == 2 ? ParseInt(f[1]) : std::nullopt;
    if (!index || !node || *index < 0 || *index > 1000000 || *node < 1) {
      return Status::Error(where +
                           ": expected 'phone_index node_id' (two whole numbers, the "
                           "index from 0, the node id from 1), found '" +
                           Printable(line) + "'");
    }
    if (!constraints.emplace(static_cast<int>(*index), static_cast<int64_t>(*node)).second) {
      return Status::Error(where + ": phone " + std::string(f[0]) + " is constrained twice");
    }
  }
  return constraints;
}

Result<std::map<int, int64_t>> ReadConstraintFile(const std::string& path) {
  Result<std::string> text = ReadText(path);
  if (!text.ok()) return text.status();
  return ParseConstraints(text.value(), path);
}

namespace {

// An error unless `emotion` is one of the four.
Status CheckEmotion(const std::string& emotion) {
  const auto& names = align::EmotionNames();
  if (std::find(names.begin(), names.end(), emotion) == names.end()) {
    return Status::Error("emotion \"" + Printable(emotion) +
                         "\": expected neutral, happy, angry or sad");
  }
  return Status::Ok();
}

}  // namespace

Result<SynthesisInput> InputFromText(const std::string& text,
                                     const std::string& emotion,
                                     const std::string& wav_path) {
  EFASE_RETURN_IF_ERROR(CheckEmotion(emotion));
  Result<align::Speech> speech = align::Speak(text, wav_path);
  if (!speech.ok()) return speech.status();
  SynthesisInput input;
  input.text = text;
  input.audio_path = wav_path;
  input.phones = speech.value().phones;
  const double end = input.phones.empty() ? speech.value().duration_s : input.phones.back().end;
  input.emotions.push_back({emotion, 0.0, std::max(end, speech.value().duration_s)});
  return input;
}

Result<SynthesisInput> InputFromRecording(const std::string& text,
                                          const std::string& emotion,
                                          const std::string& wav_path) {
  EFASE_RETURN_IF_ERROR(CheckEmotion(emotion));
  Result<align::Audio> audio = align::ReadWav(wav_path);
  if (!audio.ok()) return audio.status();
  Result<align::AutoAlignment> aligned = align::AutoAlignText(*audio, text);
  if (!aligned.ok()) return aligned.status().WithContext(wav_path);
  SynthesisInput input;
  input.text = text;
  input.audio_path = wav_path;
  input.phones = std::move(aligned->alignment.phones);
  input.emotions.push_back({emotion, 0.0, aligned->audio_s});
  return input;
}

Result<std::vector<std::string>> PhoneEmotions(const SynthesisInput& input) {
  std::vector<std::string> out(input.phones.size(), "neutral");
  if (input.emotions.empty()) return out;
  double previous = 0;
  for (const align::Interval& e : input.emotions) {
    EFASE_RETURN_IF_ERROR(CheckEmotion(e.label));
    if (std::abs(e.start - previous) > kTolerance || !(e.end > e.start)) {
      return Status::Error(
          "the emotion intervals must follow one another from 0 s without a gap "
          "(one starts at " +
          Seconds(e.start) + " s)");
    }
    previous = e.end;
  }
  double spoken_end = 0;
  int last_spoken = -1;
  for (size_t i = 0; i < input.phones.size(); ++i) {
    if (input.phones[i].label != "pau") {
      spoken_end = input.phones[i].end;
      last_spoken = static_cast<int>(i);
    }
  }
  if (last_spoken >= 0 && previous + kTolerance < spoken_end) {
    return Status::Error("the emotion intervals end at " + Seconds(previous) +
                         " s, but the phrase speaks until " + Seconds(spoken_end) + " s (phone " +
                         std::to_string(last_spoken) + " /" + input.phones[last_spoken].label +
                         "/): extend the last interval");
  }
  size_t k = 0;
  for (size_t i = 0; i < input.phones.size(); ++i) {
    const double middle = 0.5 * (input.phones[i].start + input.phones[i].end);
    while (k + 1 < input.emotions.size() && input.emotions[k].end <= middle) ++k;
    out[i] = input.emotions[k].label;
  }
  return out;
}

Result<PlanInput> ToPlanInput(const SynthesisInput& input, bool pause_nodes) {
  if (input.phones.empty()) return Status::Error("the input has no phones");
  for (size_t i = 0; i < input.phones.size(); ++i) {
    const align::Interval& p = input.phones[i];
    const std::string where = "phone " + std::to_string(i) + " /" + Printable(p.label) + "/";
    if (!align::IsPhoneLabel(p.label)) {
      return Status::Error(where +
                           ": not a phone of Festival's US English set, nor a non-speech "
                           "label (ns_smile, say)");
    }
    if (!(p.end > p.start) || (i > 0 && p.start + 1e-9 < input.phones[i - 1].end)) {
      return Status::Error(where + ": its interval " + Seconds(p.start) + "–" + Seconds(p.end) +
                           " s is empty or overlaps the one before");
    }
  }
  Result<std::vector<std::string>> emotions = PhoneEmotions(input);
  if (!emotions.ok()) return emotions.status();
  PlanInput plan;
  plan.input_phones = static_cast<int>(input.phones.size());
  plan.constraints = input.constraints;
  bool after_pause = true;
  for (size_t i = 0; i < input.phones.size(); ++i) {
    const align::Interval& p = input.phones[i];
    if (p.label == "pau" && !pause_nodes) {
      after_pause = true;
      continue;
    }
    Utterance u;
    u.phone = p.label;
    u.prev = i > 0 ? input.phones[i - 1].label : "pau";
    u.next = i + 1 < input.phones.size() ? input.phones[i + 1].label : "pau";
    if (p.label == "pau") {  // a pause's context: the nearest phones, past other pauses
      u.prev = u.next = "pau";
      for (size_t j = i; j-- > 0;) {
        if (input.phones[j].label != "pau") {
          u.prev = input.phones[j].label;
          break;
        }
      }
      for (size_t j = i + 1; j < input.phones.size(); ++j) {
        if (input.phones[j].label != "pau") {
          u.next = input.phones[j].label;
          break;
        }
      }
    }
    u.start_s = p.start;
    u.end_s = p.end;
    u.emotion = emotions.value()[i];
    plan.utterances.push_back(std::move(u));
    plan.indices.push_back(static_cast<int>(i));
    plan.after_pause.push_back(after_pause);
    after_pause = false;
  }
  const bool spoken = std::any_of(plan.utterances.begin(),
                                  plan.utterances.end(),
                                  [](const Utterance& u) { return u.phone != "pau"; });
  if (!spoken) return Status::Error("the input has only pauses, no phone to speak");
  return plan;
}

}  // namespace efase::synth
