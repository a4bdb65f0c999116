#pragma once

// Text to speech with Festival: Debian's `festival` (packages festival and festvox-kallpc16k,
// voice kal_diphone) run in batch mode on a Scheme script we write, speaking each text into a
// 16 kHz mono RIFF WAV file and a segment (label) file, and reading the segments back as phones
// of Festival's US English set (align/phone_set.h) with their times.
//
// Each call starts one `festival` process and waits for it; calls are independent and may run
// on several threads at once as long as their files differ.

#include <string>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// One text to speak, and where Festival writes its audio and its segment times.
struct SpeechRequest {
  std::string text;  // what to say; not empty or blank (Festival crashes on those)
  // Festival's Duration_Stretch, set for this request: > 1 speaks slower, 1 keeps the durations
  // of the duration model (kal_diphone itself would use 1.1).
  double duration_stretch = 1.0;
  // Intonation targets, Hz, ≥ 0: the mean and the spread of the pitch. 0: the voice's own
  // (kal_diphone: 105 and 14), each value on its own.
  double f0_mean_hz = 0;
  double f0_std_hz = 0;
  std::string wav_path;  // written: 16 kHz mono RIFF, 16-bit PCM
  std::string lab_path;  // written: Festival's segment file, "end_time 100 phone" lines after "#"
};

// Speaks every request with one Festival process, writing each WAV and segment file (any old
// file at those paths is removed first). `script_path` is where the Scheme script is written
// and kept (for reproducing a run); texts and paths are quoted for Scheme, so quotes and
// backslashes in them are safe. Numbers are written with 6 significant digits.
// Errors: a request with a blank text, a duration_stretch not > 0 or a negative f0 (by its
// index); the script not writable; festival missing or failing, naming the first text not
// spoken and quoting festival's last line of output.
Status SpeakAll(const std::vector<SpeechRequest>& requests, const std::string& script_path);

// How Speak says its text; the fields as in SpeechRequest.
struct SpeechOptions {
  double duration_stretch = 1.0;  // > 0 and finite
  double f0_mean_hz = 0;          // ≥ 0 and finite; 0: the voice's own
  double f0_std_hz = 0;           // ≥ 0 and finite; 0: the voice's own

  // An error naming the field and the constraint it violates.
  Status Check() const;
};

// A spoken text's phones on its WAV's clock.
struct Speech {
  // Festival phone set, "pau" included; contiguous from 0 to duration_s, each start < end.
  std::vector<Interval> phones;
  double duration_s = 0;  // the WAV's duration, seconds
};

// Speaks `text` (one line; any characters) into `wav_path` and returns its phones. The segment
// file and the script are written next to the WAV under unique temporary names and removed
// afterwards. Festival's diphone waveform runs on a little (about 20 ms) past the end of its last
// segment; the final silence is stretched to the WAV's end so that phones cover the whole audio.
// Errors: an empty or blank text, options failing Check(), SpeakAll's errors, a segment file or
// WAV that cannot be read, a label that is not a Festival phone, segments ending more than
// 10 ms after the audio, or no phone but silence.
Result<Speech> Speak(const std::string& text,
                     const std::string& wav_path,
                     const SpeechOptions& options = {});

}  // namespace efase::align
