#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"
#include "sim/stage.h"

namespace efase::sim {

struct SessionOptions {
  std::string out_dir;  // created when missing
  int sentences = 4;    // each spoken `repetitions` times in every emotion by every actor
  // Times each sentence is spoken in each emotion, each time a little differently (pace,
  // amplitude, targets): 1..20. Above 1, take ids end in _r1, _r2, ...
  int repetitions = 1;
  // Actors, each with a face, a speaking style and a resting expression of their own
  // (sim/actors.h): 1..10. Above 1, take ids start with a1_, a2_, ...
  int actors = 1;
  // Every actor also performs without words, each `repetitions` times, neutral: a smile, a sigh,
  // a yawn and listening (sim/nonspeech.h), takes ns_smile, ns_sigh, ns_yawn, ns_listening
  // tagged "nonspeech" in session.json, with their sound and no text.
  bool nonspeech = false;
  // Generated sentences a take speaks, joined by a space into one paragraph: 1..100 (24 make
  // a take of about a minute).
  int sentences_per_take = 1;
  std::vector<devices::Emotion> emotions = {devices::Emotion::kNeutral,
                                            devices::Emotion::kHappy,
                                            devices::Emotion::kAngry,
                                            devices::Emotion::kSad};
  uint64_t seed = 1;
  double rate_hz = 120;
  StageFaults faults;
  // Also write the stage's own "automatic" alignment (takes/<id>.lab, "lab" in session.json):
  // the true segment times with jitter, for tests that need motion nodes that do not depend on
  // the aligner. Off, the stage delivers what a real one does: markers, speech and text.
  bool stage_alignment = false;

  Status Check() const;
};

struct SessionSummary {
  int takes = 0;
  int64_t frames = 0;
  int swaps = 0;
  double festival_s = 0;  // wall time spent in Festival
  double total_s = 0;
};

// Generates a simulated capture session into options.out_dir (docs/cli.md, `efase sim session`):
// session.json (each take with its sentence, text, emotion, actor and repetition);
// takes/<id>.c3d (102 markers, raw: head motion, noise, gaps, swaps), .wav (16 kHz)
// and, with stage_alignment, .lab (truth with jitter); truth/<id>.c3d (clean, head-motion-free),
// .pose.csv (frame, qw, qx, qy, qz, tx, ty, tz: world_from_head), .lab (Festival's own segment
// times). takes/EXPECTED.json holds what the generator wrote into each raw take (counts, labels and
// three frames' samples), in the format of shared/data's EXPECTED.json, for the C3D checks.
// Festival runs once for the whole session. The same options give the same bytes. `progress`
// is called after each take with (done, total). Errors: options, Festival, file writes.
Result<SessionSummary> GenerateSession(const SessionOptions& options,
                                       const std::function<void(int, int)>& progress = {});

// What the simulated stage streams live when no take is given: one simulated sentence (the
// seed's session's first) spoken in the four emotions one after another, as one raw take (the
// stage's markers, head motion and faults of a capture included), and its speech on the same
// clock (the stage's microphone). Generated in a temporary folder that is removed. Errors:
// Festival, file writes.
struct LiveStage {
  devices::Take take;
  std::vector<float> audio;  // mono, -1..1; frame i of the take is at sample i / rate · audio_rate
  int audio_rate_hz = 0;
};
Result<LiveStage> LiveStageTake(uint64_t seed);

}  // namespace efase::sim
