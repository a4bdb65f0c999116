#pragma once

// What an actor's face does when it is not speaking: a smile, a sigh, a yawn, listening. Each
// is one take: a short rest, the performance, a short rest. Its timing is given as segments
// (pau, the performance's name, pau), like a spoken take's phones: the session's truth of when
// the performance happens. (Ingest stores these takes without an alignment, so they give no
// motion nodes yet.)

#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "sim/articulation.h"
#include "sim/face.h"

namespace efase::sim {

enum class NonSpeech { kSmile, kSigh, kYawn, kListening };

// "smile", "sigh", "yawn", "listening".
std::string_view NonSpeechName(NonSpeech kind);
std::optional<NonSpeech> ParseNonSpeech(std::string_view name);
const std::vector<NonSpeech>& AllNonSpeech();

// The take's timing: 0.4 s of rest, the performance (its own length, drawn from `rng`: a smile
// 2.0–2.6 s, a sigh 1.6–2.2 s, a yawn 2.5–3.2 s, listening 3.0–4.0 s), 0.4 s of rest.
std::vector<Segment> NonSpeechSegments(NonSpeech kind, std::mt19937_64& rng);

// Adds the performance to `controls` (frames at `rate_hz`, the rest pose and expression already
// in them): the smile's corners and cheeks, the sigh's breath in and long breath out under raised
// inner brows, the yawn's wide jaw and closing eyes, the listener's closed lips, slight smile and
// brows raised now and then. `event` is the performance's segment.
void AddNonSpeech(NonSpeech kind,
                  const Segment& event,
                  double rate_hz,
                  std::vector<FaceControls>& controls);

// The sound of the take, 16 kHz mono, `seconds` long: the breath of a sigh or a yawn (shaped
// noise), a faint room noise otherwise.
std::vector<float> NonSpeechAudio(NonSpeech kind,
                                  const Segment& event,
                                  double seconds,
                                  std::mt19937_64& rng);

}  // namespace efase::sim
