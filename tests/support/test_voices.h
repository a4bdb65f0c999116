#pragma once

// Synthetic voices with their own true phone times, for measuring the automatic aligner on
// speech it was not built on: Festival's kal_diphone (the simulated stage's voice) and HTS voice
// cmu_us_slt_arctic_hts (Debian's festvox-us-slt-hts), and flite's rms, slt and awb voices
// (Debian's flite, its -psdur segment times). Each writes a WAV and returns the segments the
// synthesizer placed, phones as the synthesizer names them ("pau" for silence).

#include <optional>
#include <string>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::testing {

enum class TestVoice { kKalDiphone, kSltHts, kFliteRms, kFliteSlt, kFliteAwb, kKedDiphone };

// The voices the aligner is measured on. Festival's ked_diphone (Debian's festvox-kdlpc16k) is
// left out: it is the voice the aligner's own settings are chosen on, so it measures nothing.

const std::vector<TestVoice>& AllTestVoices();
std::string VoiceName(TestVoice voice);  // "kal_diphone", "slt_hts", "flite_rms", ...
// The voice of that name, or none.
std::optional<TestVoice> VoiceNamed(const std::string& name);

struct VoiceSample {
  std::string text;
  std::string wav_path;
  std::vector<align::Interval> truth;  // contiguous from 0
};

// Speaks every text with `voice` into `dir` (<dir>/<voice>_<index>.wav). Errors: the
// synthesizer missing or failing, its segments unreadable.
Result<std::vector<VoiceSample>> SpeakWith(TestVoice voice,
                                           const std::vector<std::string>& texts,
                                           const std::string& dir);

}  // namespace efase::testing
