#include "align/speech.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "align/audio.h"
#include "align/festival_labels.h"
#include "align/festival_process.h"
#include "align/phone_set.h"
#include "base/text.h"

namespace efase::align {
namespace {

using internal::IsBlank;
using internal::LastLine;
using internal::RunFestival;
using internal::SchemeString;
using internal::UniqueSuffix;

// How far Festival's segments may end past the WAV's last sample before Speak refuses them.
constexpr double kEndToleranceS = 0.010;

// Festival's intonation targets are its int_lr_params list. The voice's own list is kept once,
// after the voice is loaded, so that every request starts from it and a 0 of one request means
// the voice's value, not the previous request's.
constexpr const char* kPrelude =
    "(voice_kal_diphone)\n"
    "(define efase_voice_lr_params int_lr_params)\n"
    "(define (efase_lr_params f0mean f0std)\n"
    "  (mapcar\n"
    "   (lambda (p)\n"
    "     (cond ((and (eq? (car p) 'target_f0_mean) (> f0mean 0)) (list (car p) f0mean))\n"
    "           ((and (eq? (car p) 'target_f0_std) (> f0std 0)) (list (car p) f0std))\n"
    "           (t p)))\n"
    "   efase_voice_lr_params))\n"
    ";; Utterance quotes its arguments, so the text goes in through eval.\n"
    "(define (efase_say text stretch f0mean f0std wav lab)\n"
    "  (Parameter.set 'Duration_Stretch stretch)\n"
    "  (set! int_lr_params (efase_lr_params f0mean f0std))\n"
    "  (let ((u (utt.synth (eval (list 'Utterance 'Text text)))))\n"
    "    (utt.save.wave u wav 'riff)\n"
    "    (utt.save.segs u lab)))\n";

// The script. Numbers keep the stream's default 6 significant digits: sim's sessions are
// reproducible from their seed down to these scripts' bytes.
std::string Script(const std::vector<SpeechRequest>& requests) {
  std::ostringstream s;
  s.imbue(std::locale::classic());
  s << kPrelude;
  for (const SpeechRequest& r : requests) {
    s << "(efase_say " << SchemeString(r.text) << " " << r.duration_stretch << " " << r.f0_mean_hz
      << " " << r.f0_std_hz << " " << SchemeString(r.wav_path) << " " << SchemeString(r.lab_path)
      << ")\n";
  }
  return s.str();
}

Status CheckRequest(const SpeechRequest& r, size_t index) {
  const std::string where = "speech request " + std::to_string(index) + ": ";
  if (IsBlank(r.text)) return Status::Error(where + "the text is empty; nothing to speak");
  if (!(std::isfinite(r.duration_stretch) && r.duration_stretch > 0)) {
    return Status::Error(where + "duration_stretch must be > 0, found " +
                         std::to_string(r.duration_stretch));
  }
  if (!(std::isfinite(r.f0_mean_hz) && r.f0_mean_hz >= 0) ||
      !(std::isfinite(r.f0_std_hz) && r.f0_std_hz >= 0)) {
    return Status::Error(where + "f0_mean_hz and f0_std_hz must be >= 0 (0: the voice's own)");
  }
  if (r.wav_path.empty() || r.lab_path.empty()) {
    return Status::Error(where + "wav_path and lab_path must be given");
  }
  return Status::Ok();
}

Result<std::string> ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Festival's segments as Festival phones. `name` is for messages.
Result<std::vector<Interval>> ParsePhones(const std::string& text, const std::string& name) {
  std::vector<Problem> problems;
  Result<std::vector<Interval>> intervals = ParseFestivalLabels(text, problems);
  if (!intervals.ok()) return intervals.status().WithContext(name);
  if (!problems.empty()) return Status::Error(FormatProblems(name, problems));
  for (Interval& interval : *intervals) {
    Result<std::string> phone = MapPhone(interval.label);
    if (!phone.ok()) {
      return phone.status().WithContext(name + ": line " + std::to_string(interval.line));
    }
    interval.label = *phone;
    interval.line = 0;  // the segment file is temporary: its lines mean nothing to a caller
  }
  return intervals;
}

// Makes the phones end exactly at the WAV's end (see Speak in the header for why they differ).
Status FitToAudio(std::vector<Interval>& phones, double duration_s, const std::string& name) {
  Interval& last = phones.back();
  if (last.end > duration_s + kEndToleranceS || last.start >= duration_s) {
    return Status::Error(name + ": segments end at " + std::to_string(last.end) +
                         " s, after the audio's " + std::to_string(duration_s) +
                         " s; is the WAV truncated?");
  }
  if (last.end >= duration_s || last.label == "pau") {
    last.end = duration_s;
  } else {
    phones.push_back({"pau", last.end, duration_s, 0});
  }
  return Status::Ok();
}

// The phones and the duration of what Festival wrote to `lab_path` and `wav_path`. Messages
// name the WAV: the segment file is gone when the caller reads them.
Result<Speech> ReadSpeech(const std::string& lab_path, const std::string& wav_path) {
  Result<std::string> text = ReadText(lab_path);
  if (!text.ok()) return text.status();
  const std::string name = "festival's segments for " + wav_path;
  Result<std::vector<Interval>> phones = ParsePhones(*text, name);
  if (!phones.ok()) return phones.status();
  Result<Audio> audio = ReadWav(wav_path);
  if (!audio.ok()) return audio.status();
  Speech speech;
  speech.duration_s = audio->seconds();
  EFASE_RETURN_IF_ERROR(FitToAudio(*phones, speech.duration_s, name));
  Alignment alignment;
  alignment.phones = std::move(*phones);
  Alignment fixed;
  const std::vector<Problem> problems =
      Validate(alignment, {.duration_s = speech.duration_s}, &fixed);
  if (!problems.empty()) return Status::Error(FormatProblems(name, problems));
  speech.phones = std::move(fixed.phones);
  return speech;
}

}  // namespace

Status SpeakAll(const std::vector<SpeechRequest>& requests, const std::string& script_path) {
  for (size_t i = 0; i < requests.size(); ++i) EFASE_RETURN_IF_ERROR(CheckRequest(requests[i], i));
  {
    std::ofstream script(script_path, std::ios::trunc);
    script << Script(requests);
    if (!script) return Status::Error(script_path + ": cannot write the Festival script");
  }
  // A file left by an earlier run must not pass for one festival failed to write.
  for (const SpeechRequest& r : requests) {
    std::error_code ignored;
    std::filesystem::remove(r.wav_path, ignored);
    std::filesystem::remove(r.lab_path, ignored);
  }
  std::string output;
  Result<int> status = RunFestival(script_path, output);
  if (!status.ok()) return status.status();
  for (const SpeechRequest& r : requests) {
    if (*status != 0 || !std::ifstream(r.wav_path, std::ios::binary).good() ||
        !std::ifstream(r.lab_path).good()) {
      return Status::Error("festival did not speak '" + r.text + "' (" + r.wav_path +
                           "; exit status " + std::to_string(*status) + "): " + LastLine(output) +
                           " (is Debian's festival with festvox-kallpc16k installed?)");
    }
  }
  return Status::Ok();
}

Status SpeechOptions::Check() const {
  if (!(std::isfinite(duration_stretch) && duration_stretch > 0)) {
    return Status::Error("SpeechOptions.duration_stretch must be > 0, found " +
                         std::to_string(duration_stretch));
  }
  if (!(std::isfinite(f0_mean_hz) && f0_mean_hz >= 0)) {
    return Status::Error("SpeechOptions.f0_mean_hz must be >= 0 (0: the voice's own), found " +
                         std::to_string(f0_mean_hz));
  }
  if (!(std::isfinite(f0_std_hz) && f0_std_hz >= 0)) {
    return Status::Error("SpeechOptions.f0_std_hz must be >= 0 (0: the voice's own), found " +
                         std::to_string(f0_std_hz));
  }
  return Status::Ok();
}

Result<Speech> Speak(const std::string& text,
                     const std::string& wav_path,
                     const SpeechOptions& options) {
  if (IsBlank(text)) return Status::Error("cannot speak an empty text (" + wav_path + ")");
  EFASE_RETURN_IF_ERROR(options.Check());
  const std::string stem = wav_path + ".speak-" + UniqueSuffix();
  const SpeechRequest request{text,
                              options.duration_stretch,
                              options.f0_mean_hz,
                              options.f0_std_hz,
                              wav_path,
                              stem + ".lab"};
  const Status spoken = SpeakAll({request}, stem + ".scm");
  Result<Speech> speech =
      spoken.ok() ? ReadSpeech(request.lab_path, wav_path) : Result<Speech>(spoken);
  std::error_code ignored;
  std::filesystem::remove(request.lab_path, ignored);
  std::filesystem::remove(stem + ".scm", ignored);
  return speech;
}

}  // namespace efase::align
