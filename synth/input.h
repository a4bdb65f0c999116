#pragma once

// What an animator gives synthesis (paper section 6 and Table 1): a phoneme sequence with its
// timing, emotion modifiers over time intervals (neutral when none), motion-node constraints
// (phone index → node id), or plain text, which Festival turns into phones, timing and speech.
//
// File formats (docs/cli.md):
//   phonemes     any alignment file align/formats.h reads: Festival labels ("end_time phone" or
//                "end_time 100 phone" lines, the paper's Table 1 left), HTK, TextGrid, JSON;
//   emotions     "end_time emotion" lines (Table 1 right; align/emotion_modifiers.h);
//   constraints  "phone_index node_id" lines; phone indices count every phone of the phoneme
//                file from 0, pauses included; '#' starts a comment.
//
// Non-speech: a phone may be a non-speech label ("ns_smile", align/phone_set.h), searched among
// the nodes of non-speech takes; and a pause constrained to a non-speech node becomes an
// interval of that node's label, held to it: a smile placed between two lines.

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"
#include "synth/search.h"

namespace efase::synth {

struct SynthesisInput {
  std::vector<align::Interval> phones;    // Festival set, "pau" and non-speech labels included,
                                          // contiguous, in order
  std::vector<align::Interval> emotions;  // label: the emotion; empty: neutral throughout
  std::map<int, int64_t> constraints;     // phone index → node id
  std::string text;                       // the sentence, when known
  std::string audio_path;                 // the speech the phones are timed to, when known
};

Result<std::vector<align::Interval>> ReadPhonemeFile(const std::string& path);
Result<std::vector<align::Interval>> ReadEmotionFile(const std::string& path);
Result<std::map<int, int64_t>> ParseConstraints(std::string_view text, const std::string& name);
// The phoneme and emotion files' contents given as text (`name` for messages), as a request
// carries them.
Result<std::vector<align::Interval>> ParsePhonemes(std::string_view text, const std::string& name);
Result<std::vector<align::Interval>> ParseEmotions(std::string_view text, const std::string& name);
Result<std::map<int, int64_t>> ReadConstraintFile(const std::string& path);

// Festival speaks `text` into `wav_path`; its phones and their timing become the input, with
// `emotion` over the whole phrase. Errors: empty text, an unknown emotion, Festival failing.
Result<SynthesisInput> InputFromText(const std::string& text,
                                     const std::string& emotion,
                                     const std::string& wav_path);

// A recorded line (a voice actor's, say): the speech in `wav_path` aligned to `text` by the
// automatic aligner (align/auto_align.h), `emotion` over the whole line; the recording stays the
// input's speech (audio_path). Errors: an unknown emotion, the audio unreadable, the aligner's
// (a text that does not match the speech, silence, ...), naming the file.
Result<SynthesisInput> InputFromRecording(const std::string& text,
                                          const std::string& emotion,
                                          const std::string& wav_path);

// The emotion of every phone (the modifier interval that holds its middle; the last one for
// what lies past the end). Errors: an unknown emotion, intervals that start after 0 or leave a
// gap, or that end before the last spoken phone does.
Result<std::vector<std::string>> PhoneEmotions(const SynthesisInput& input);

// The search's view of the input: its utterances (the phones that are not pauses, and with
// `pause_nodes` the pauses too, as utterances of "pau" searched like any phone) with their
// context, timing and emotion. Errors: no phones, an unknown phone, overlapping or unordered
// phones, no phone but pauses, the emotion errors above.
Result<PlanInput> ToPlanInput(const SynthesisInput& input, bool pause_nodes = false);

}  // namespace efase::synth
