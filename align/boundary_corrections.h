#pragma once

// Boundary corrections learned from a speaker's corrected alignments. An HMM aligner places
// boundaries where its model's training put them, which differs from where a linguist (or a
// synthesizer's own segment times) puts them by amounts that depend on the sounds on both sides
// and on the voice: a nasal-to-vowel boundary a few tens of milliseconds late for one speaker, a
// vowel-to-fricative one a few early for another. Once a linguist has corrected some takes of a
// session, the differences between the aligner's revisions and the corrections teach those
// amounts for that speaker, and the rest of the session is aligned with them.
//
// The model is additive: offset(left, right) = class pair term + left phone term + right phone
// term (phones as the acoustic model names them, "SIL" for silence; classes: vowel, nasal, stop,
// fricative, affricate, liquid or glide, silence). Each term is a shrunken median of what the
// others leave over (a few rounds of backfitting), so a phone seen a few times moves its
// boundaries a little and a phone never seen not at all; offsets are limited to ±max_offset_s.
// Differences larger than max_example_s are gross errors of one take, not the voice's habit, and
// teach nothing.

#include <string>
#include <vector>

#include "align/alignment.h"
#include "base/status.h"

namespace efase::align {

// One boundary in both the automatic and the corrected alignment of a take.
struct BoundaryExample {
  std::string left, right;  // model phones ("AH", "SIL")
  double automatic_s = 0, corrected_s = 0;
};

struct CorrectionOptions {
  double shrink = 3;            // each term is drawn to 0 as by this many examples at 0; ≥ 0
  int rounds = 5;               // rounds of backfitting; ≥ 1
  double max_offset_s = 0.05;   // |offset| at most this; > 0
  double max_example_s = 0.08;  // examples further apart than this are left out; > 0
  double min_phone_s = 0.01;    // a phone keeps at least this long when boundaries move; > 0
  // Fewer examples next to a pause than this teach nothing about pauses (TeachesPauses); ≥ 1.
  int min_pause_examples = 3;

  Status Check() const;
};

class BoundaryCorrections {
 public:
  BoundaryCorrections() = default;

  // The boundaries `automatic` and `corrected` (one take's phones) have in common, matched as
  // align/boundary_accuracy.h matches them, appended to `out`. An automatic phone's start is
  // taken where the frames put it (Interval::frames_start, when it has one), so that what is
  // learned is the same whether the revision a person corrected was placed on the loudness,
  // moved by earlier corrections, or neither. When no phone of `automatic` has one, its
  // boundaries next to pauses are left out (see TeachesPauses).
  static void AddExamples(const std::vector<Interval>& automatic,
                          const std::vector<Interval>& corrected,
                          std::vector<BoundaryExample>& out);

  // The corrections that `examples` teach; `takes` is how many takes they came from (for
  // Describe). Errors: options failing Check().
  static Result<BoundaryCorrections> Learn(const std::vector<BoundaryExample>& examples,
                                           int takes,
                                           const CorrectionOptions& options = {});

  bool empty() const { return examples_ == 0; }
  int examples() const { return examples_; }
  // Whether the boundaries next to pauses were taught: at least min_pause_examples of the
  // examples lie next to a pause (fewer are left out). An automatic alignment that kept no
  // frames' starts (made before the aligner kept them, its pause boundaries perhaps moved on the
  // loudness) gives no such examples.
  bool TeachesPauses() const { return pause_examples_ > 0; }
  int takes() const { return takes_; }

  // Seconds to add to an automatic boundary between model phones `left` and `right`.
  double Offset(const std::string& left, const std::string& right) const;

  // Moves every boundary between two phones of `alignment` (Festival labels) by its offset,
  // keeping each phone at least min_phone_s long (and the first start and last end where they
  // are); word edges lying on a moved boundary move with it.
  void Apply(Alignment& alignment) const;

  // "boundary corrections learned from 412 boundaries of 20 takes a person corrected"
  std::string Describe() const;
  // Whether `text` (a revision's description, say) names corrections as Describe does.
  static bool Described(const std::string& text);

 private:
  struct Term {
    std::string key;
    double offset = 0;
  };
  std::vector<Term> terms_;  // sorted by key
  double TermOffset(const std::string& key) const;
  int examples_ = 0, pause_examples_ = 0, takes_ = 0;
  CorrectionOptions options_;
};

// Whether any phone of an automatic alignment kept the search's start (Interval::frames_start):
// none for one made before the aligner kept them.
bool KeptSearchStarts(const std::vector<Interval>& automatic);

// The class of a model phone: "vowel", "nasal", "stop", "fricative", "affricate", "approximant",
// "silence" (SIL and the noise phones), "" for a label the model does not have.
std::string BoundaryClass(const std::string& model_phone);

}  // namespace efase::align
