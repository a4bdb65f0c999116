#pragma once

// Takes aligned by the automatic aligner (align/auto_align.h): a take's speech (its "audio"
// attachment) and its text made into an alignment revision, written by "efase align auto" with
// its confidences; at ingest (pipeline/importer.h) as the take's first revision, later on request
// (`efase align auto --db`, the editor's "align again").

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "align/auto_align.h"
#include "align/pronounce.h"
#include "base/status.h"

#include "store/store.h"

namespace efase::pipeline {

// The author of every revision the automatic aligner writes.
inline constexpr const char* kAutoAlignAuthor = "efase align auto";

// One take's speech aligned, ready to be saved as a revision.
struct TakeAutoAlignment {
  align::Alignment alignment;  // confidences included; ends within the take's duration
  std::string json;            // the alignment as its revision holds it
  std::string description;     // one line: "automatic alignment: 34 phones, mean confidence ..."
  std::vector<std::string> warnings;  // the aligner's (clipping, say)
  double align_ms = 0;
};

// Aligns `wav` (a WAV file's bytes) to `pronunciation` and fits the result to the take's
// `duration_s` (its frames over its rate): audio running past the take's end is cut there when
// only silence lies beyond. Errors: audio that cannot be read, the aligner's errors, speech after
// the take's end.
Result<TakeAutoAlignment> AlignTakeSpeech(const std::vector<uint8_t>& wav,
                                          const align::Pronunciation& pronunciation,
                                          double duration_s,
                                          const align::AutoAlignOptions& options = {});

// Takes a person corrected after the aligner (fewer: no corrections are learned).
inline constexpr int kMinCorrectedTakes = 3;

// Boundary corrections (align/boundary_corrections.h) learned from every take whose history has
// a revision by someone else than the aligner saved after one of the aligner's: the last such
// pair of each take, the aligner's boundaries against the person's. Empty when fewer than
// kMinCorrectedTakes takes have one. Errors: the store's, a revision that does not parse.
Result<align::BoundaryCorrections> LearnBoundaryCorrections(store::Store& store);

struct AutoAlignTakesOptions {
  // Also align takes whose latest revision is by someone or something else than the aligner
  // (a linguist's correction, an imported file); their history keeps every revision.
  bool force = false;
  // Say this instead of the take's own text (one take only).
  std::string text;
  // Learn boundary corrections from the takes a person corrected (LearnBoundaryCorrections) and
  // align with them, unless `aligner` brings its own.
  bool learn_corrections = true;
  align::AutoAlignOptions aligner;
};

struct AutoAlignOutcome {
  enum class What { kAligned, kLeft, kFailed };
  What what = What::kAligned;
  std::string take;
  int64_t revision = 0;  // kAligned: the revision written
  std::string message;   // kAligned: the revision's description; otherwise why, one line
};

struct AutoAlignReport {
  std::vector<AutoAlignOutcome> takes;
  int aligned = 0, left = 0, failed = 0;
  double pronounce_s = 0, align_s = 0, total_s = 0;
  // The boundary corrections aligned with (their Describe()), or why none were.
  std::string corrections;
};

// Progress: (takes done, takes in all, the last outcome).
using AutoAlignProgress = std::function<void(int, int, const AutoAlignOutcome&)>;

// Aligns each take in `takes` and saves the result as its next revision by kAutoAlignAuthor.
// A take is left (not an error) when it has no speech or no text, or when its latest revision
// is not the aligner's and `force` is off; it fails (reported, the others go on) when the
// aligner refuses its speech. Errors: an unknown take, `text` with several takes, Festival
// missing.
Result<AutoAlignReport> AutoAlignTakes(store::Store& store,
                                       const std::vector<std::string>& takes,
                                       const AutoAlignTakesOptions& options,
                                       const AutoAlignProgress& progress = {});

// A take for the linguists to look at, by the aligner's confidence in its latest revision.
struct ReviewEntry {
  std::string take;
  int64_t revision = 0;  // the latest
  std::string author;
  std::string phone;  // the least confident phone, its start (s) and confidence
  double start_s = 0;
  double confidence = 0;
  double mean_confidence = 0;
  int phones = 0;
};

// The takes whose latest revision carries confidences (the aligner's, or a correction saved on
// top of it), least confident phone first. Errors: the store's, a revision that does not parse.
Result<std::vector<ReviewEntry>> ReviewOrder(store::Store& store);

}  // namespace efase::pipeline
