#pragma once

// Evaluation (paper section 7, Figs. 10–11): held-out takes are synthesized from their own
// alignment and emotion with a database that leaves out their sentences, and the result is
// measured against the captured motion, marker by marker. Baselines in the same run show what
// each part is worth: greedy search, random nodes, the search without the position-velocity
// cost, and a motionless average face.
//
// The repetition floor: where a held-out take's line was captured again (the same sentence,
// emotion and actor), the other capture, stretched phone by phone onto the take's own phone
// times, is scored against the take like a method ("floor"): the error two performances of one
// line have between them, which no synthesis can be expected to beat; each method's error is
// also given as a multiple of it (floor_ratio). Errors are also split into the frames inside
// pauses and the rest (speech).
//
// A take the database holds is read from it (its latest alignment, its clean frames); a take
// only in the session file is read from there (its stage alignment, its ground-truth clean
// markers, brought into the database's head frame by the rigid fit of their mean shape onto the
// database's mean face).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "base/status.h"
#include "synth/actors.h"
#include "synth/synthesizer.h"

#include "store/store.h"

namespace efase::synth {

struct EvalOptions {
  std::vector<std::string> takes;        // the held-out takes' ids
  std::string session_path;              // session.json (takes not in the database); may be empty
  SynthesisOptions synthesis;            // for the search ("dp"); the baselines derive from it
  std::string cheek_marker = "CHK3a_R";  // the plotted markers (the paper's #48 and #79)
  std::string lip_marker = "LLO_C";
  std::string plot_dir;  // one PNG per take when not empty
  // Whose nodes synthesize (synth/actors.h). In a database of several actors, an empty actor is
  // the held-out takes' own (they must all be one actor's).
  ActorChoice actors;
  // The share of the target actor's other spoken sentences (of takes in the model with a text,
  // sorted by id, the first ones kept) that its own nodes keep, (0, 1]: how a library does as
  // the actor's own data shrinks. The others' nodes keep every sentence but the held-out ones;
  // takes without a text (non-speech) are kept whatever the share.
  double own_share = 1;
};

// How one method did on one take (or on average).
struct MethodScore {
  std::string method;         // "dp", "dp_pauses", "dp_no_pvc", "greedy", "random", "average_face"
  double rmse_mm = 0;         // RMS over markers and frames of the 3-D distance
  double speech_rmse_mm = 0;  // the same over the frames outside pauses
  double pause_rmse_mm = 0;   // and inside them (0 without pauses)
  double lip_rmse_mm = 0;     // the same over the lip markers (ULO*, LLO*, LC*)
  double lip_vertical_correlation = 0;     // of the lip marker's vertical trajectory
  double cheek_vertical_correlation = 0;   // of the cheek marker's
  double cost = 0;                         // the path's cost (0 for the average face)
  double floor_ratio = 0;                  // rmse_mm / the repetition floor's (0: no floor)
  std::vector<double> marker_rmse_mm;      // per database marker
  std::vector<double> marker_correlation;  // per marker: of its 3-D trajectory about its mean
};

struct TakeEval {
  std::string take, sentence, emotion;
  int64_t frames = 0;
  std::string plot;  // the PNG written, if any
  std::vector<MethodScore> methods;
  // The repetition floor ("floor"), scored over the other captures of the line; none when the
  // line was captured once.
  std::optional<MethodScore> floor;
  int floor_captures = 0;  // the other captures it was measured on
};

struct EvalReport {
  std::vector<std::string> markers;
  std::vector<std::string> lip_markers;
  std::vector<std::string> excluded_sentences;
  int64_t library_nodes = 0;        // candidates left after leaving the sentences out
  std::string actor;                // the target actor ("" in a database of one unnamed actor)
  std::vector<std::string> others;  // other actors whose retargeted nodes the library holds
  bool own = true;                  // whether it holds the target's own nodes
  int64_t own_nodes = 0;            // candidates of the target's own
  int own_sentences = 0;            // the target's sentences its own nodes keep
  int own_sentences_total = 0;      // of its sentences that are not held out
  std::vector<TakeEval> takes;
  std::vector<MethodScore> mean;  // per method, over the takes' frames
  // Over the takes that have one: the floor, and each method's error over the same takes as a
  // multiple of it (in mean[m].floor_ratio).
  std::optional<MethodScore> floor;
  int floor_takes = 0;
  double seconds = 0;
};

// Errors: no takes, a take neither in the database nor in the session, markers the database
// lacks, held-out takes of several actors in a database of several actors (with no actor
// chosen), an own_share outside (0, 1], the library's errors (synth/actors.h) and the synthesis
// errors.
Result<EvalReport> Evaluate(store::Store& store, const EvalOptions& options);

// The report as JSON: markers, lip_markers, excluded_sentences, library_nodes, library {actor,
// others, own, own_nodes, own_sentences, own_sentences_total}, takes [{take,
// sentence, emotion, frames, plot, methods {name: {rmse_mm, speech_rmse_mm, pause_rmse_mm,
// lip_rmse_mm, ..., floor_ratio}}, floor {...} or null, floor_captures}], mean {...}, floor
// {...} or null, floor_takes, per_marker [{marker, rmse_mm {method: v}, correlation {method:
// v}}], seconds.
std::string EvalJson(const EvalReport& report);

}  // namespace efase::synth
