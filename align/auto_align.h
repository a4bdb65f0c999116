#pragma once

// Automatic phoneme alignment: a take's speech and the sentence read in, its phones and words
// out, each phone with a confidence. Pronunciations come from Festival's front end
// (align/pronounce.h); the acoustic model is pocketsphinx-en-us (align/acoustic_model.h) scored
// by our own HMM search (align/viterbi.h): every word's phones in order, an optional pause
// between words and at both ends. Boundaries lie between two frames' window centres; the search
// may also run on several frame grids a fraction of a frame apart and average their boundaries
// (AutoAlignOptions.grids).
//
// A phone's confidence compares its frames' likelihood on the forced path with the free phone
// loop's (any phone after any other) on the same frames: near 1 where the text's phone explains
// the sound as well as any phone would, towards 0 where another phone explains it far better.
// The same comparison over the whole take tells a text that does not match the speech.

#include <memory>
#include <string>
#include <vector>

#include "align/acoustic_model.h"
#include "align/alignment.h"
#include "align/audio.h"
#include "align/boundary_corrections.h"
#include "align/pronounce.h"
#include "align/silence_edges.h"
#include "base/status.h"

namespace efase::align {

struct AutoAlignOptions {
  // Frame grids decoded, each 10 ms / grids later than the one before; ≥ 1. Their boundaries
  // are averaged.
  int grids = 1;
  // A pause may follow every word (false: only where Festival predicts a phrase break).
  bool pauses_between_words = true;
  // Longer audio is refused (memory grows with audio × text); seconds, > 0.
  double max_audio_s = 120;
  // The per-frame log-likelihood of the forced path may fall at most this far (natural log) below
  // the free phone loop's before the text is declared not to match the speech; > 0.
  double mismatch_per_frame = 2.0;
  // A phone whose frames fall this far a frame below the loop's gets confidence e^-1; > 0.
  double confidence_scale = 2.0;
  // The phone loop's cost of entering a phone (natural log, ≤ 0).
  double loop_insertion_penalty = -4.0;
  // Boundaries next to pauses placed on the signal's loudness (align/silence_edges.h), unless
  // the corrections teach them (BoundaryCorrections::TeachesPauses).
  bool refine_silence_edges = true;
  SilenceEdgeOptions silence_edges;
  // Boundary corrections learned for this speaker (align/boundary_corrections.h), applied to
  // the boundaries the search found, those next to pauses too when the corrections teach them
  // (a person's corrections of a speaker place them better than the loudness: on five synthetic
  // voices, taught by 20 takes, 0–2.2 points more within 20 ms); none when null or empty.
  // Either way every phone keeps the search's start in Interval::frames_start.
  std::shared_ptr<const BoundaryCorrections> corrections;

  // An error naming the field and the constraint it violates.
  Status Check() const;
};

struct AutoAlignTimings {
  double resample_ms = 0, features_ms = 0, scores_ms = 0, search_ms = 0, total_ms = 0;
};

struct AutoAlignment {
  // Festival phones ("pau" for silence) contiguous from 0 to the audio's end, each with its
  // confidence; words as written in the text (its tokens: "Jeff's", "42").
  Alignment alignment;
  // Per-frame log-likelihood of the forced path minus the free phone loop's (≤ 0 mostly;
  // below −mismatch_per_frame the alignment is refused).
  double match_per_frame = 0;
  // Things a person should know that did not stop the alignment (clipping, say), one line each.
  std::vector<std::string> warnings;
  double audio_s = 0;
  AutoAlignTimings timings;
};

// Aligns `audio` (any rate and channel count; brought to 16 kHz mono) to the words of
// `pronunciation`. Errors, each one line: options failing Check(); audio longer than
// max_audio_s; silence only (no sound above −50 dBFS); audio too short for the text; speech that
// does not match the text (the forced path far below the free phone loop); speech the text does
// not cover (a long stretch of sound aligned to silence).
Result<AutoAlignment> AutoAlign(const Audio& audio,
                                const Pronunciation& pronunciation,
                                const AcousticModel& model,
                                const AutoAlignOptions& options = {});

// Pronounces `text` with Festival and aligns it with the default acoustic model
// (AcousticModel::Default()). Errors: Pronounce's, the model's, AutoAlign's.
Result<AutoAlignment> AutoAlignText(const Audio& audio,
                                    const std::string& text,
                                    const AutoAlignOptions& options = {});

// The index of the phone with the lowest confidence, or -1 when no phone has one.
int LeastConfidentPhone(const Alignment& alignment);

// One line on an automatic alignment for a take's log and the command line: "34 phones, mean
// confidence 0.87, least confident 'ih' at 1.20 s (0.31)"; "" when no phone has a confidence.
std::string DescribeConfidence(const Alignment& alignment);

// The acoustic model's phones for a Festival phone: itself upper-cased, or as mapped (ax→AH,
// axr→ER, ix→IH, hv→HH, nx→N, dx→T or D, el→L, em→M, en→N, pau→SIL). Empty for a phone the
// model lacks.
std::vector<std::string> ModelPhonesFor(const std::string& festival_phone);

}  // namespace efase::align
