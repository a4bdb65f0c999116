#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"

namespace efase::devices {

// The four emotions of the corpus (the paper's neutral, happy, angry, sad).
enum class Emotion { kNeutral, kHappy, kAngry, kSad };

// "neutral", "happy", "angry", "sad".
std::string_view EmotionName(Emotion emotion);
// Parses one of the four names (lower case); an error names the input otherwise.
Result<Emotion> ParseEmotion(std::string_view name);

// Take ids and sentence ids end up in URLs, file names and pages, so every way in (ingest,
// recording, the server's API) holds them to one rule: 1 to 128 letters, digits, '.', '_' or
// '-', not starting with '.' (so never "." or ".."). `kind` names the field in the error ("take
// id").
inline constexpr size_t kMaxIdentifierLength = 128;
Status CheckIdentifier(std::string_view kind, std::string_view id);
// An identifier made from a file's name: every other character becomes '_', a leading '.' too,
// cut to the length limit ("" stays "").
std::string IdentifierFrom(std::string_view name);

// What a marker is for, where the stage knows it.
enum class MarkerRole {
  kUnknown,     // no role given
  kFace,        // moves with the skin; the markers the database is built from
  kRigid,       // moves rigidly with the skull (forehead, nose bridge, temples): head pose
  kUnreliable,  // often occluded or swapped (eyelids, inner lips): dropped by cleaning
};
std::string_view MarkerRoleName(MarkerRole role);

// The markers of a take, in file order.
struct MarkerLayout {
  std::vector<std::string> names;  // one per marker, unique, trimmed of spaces
  std::vector<MarkerRole> roles;   // empty (no roles known) or one per marker

  int size() const { return static_cast<int>(names.size()); }
  // The index of the marker called `name`, or nullopt.
  std::optional<int> Find(std::string_view name) const;
  // The role of marker `index` (kUnknown when no roles are known).
  MarkerRole role(int index) const;
};

// Who, when and what a take is. Every field but rate_hz may be empty when the source does not
// say (a C3D file alone knows none of the tags; the capture technician adds them).
struct TakeMetadata {
  std::string id;           // take id, unique in a database ("s001_happy")
  std::string actor;        // performer
  std::string session;      // capture session
  std::string sentence_id;  // corpus sentence ("s001")
  std::string text;         // the sentence as spoken
  std::optional<Emotion> emotion;
  double rate_hz = 0;       // marker frame rate, Hz
  std::string start_time;   // ISO 8601 UTC, "2026-12-13T10:15:00Z"; empty when unknown
  std::string source_path;  // the file the take was read from, if any
};

// Analog channels recorded beside the markers (force plates, EMG, a microphone).
struct AnalogData {
  std::vector<std::string> labels;  // one per channel
  std::vector<std::string> units;   // one per channel ("V", "N"); may be empty strings
  double rate_hz = 0;               // analog sample rate, Hz (samples_per_frame × marker rate)
  int samples_per_frame = 0;        // analog samples per marker frame
  // (frames · samples_per_frame) × channels, row-major (all channels of one sample together),
  // in physical units (offset removed, scales applied).
  FloatBuffer samples;

  int channels() const { return static_cast<int>(labels.size()); }
  int64_t num_samples() const {
    return labels.empty() ? 0 : static_cast<int64_t>(samples.size()) / channels();
  }
};

// A time-stamped event (a foot strike, a slate clap, a take marker).
struct Event {
  std::string label;    // "Foot Strike"
  std::string context;  // "Left", "Right", "General"; may be empty
  double time_s = 0;    // seconds on the source's clock (C3D: frame number n is at (n-1)/rate)
};

// One take: the markers' motion and what is known about it.
struct Take {
  TakeMetadata meta;
  MarkerLayout layout;
  std::string units = "mm";  // length unit of `xyz` as the source had it ("mm" or "m")
  int64_t first_frame = 1;   // number of the first frame in the source's own count (C3D: 1-based)
  // frames × markers × 3, row-major per frame (x, y, z of marker 0, then marker 1, ...), in
  // `units`, in the capture volume's frame; a missing sample is NaN in all three coordinates.
  FloatBuffer xyz;
  AnalogData analog;
  std::vector<Event> events;
  // What the reader tolerated or changed to read the file (a header field that disagreed, rows
  // fewer than declared, names made unique), one line each, for the user to see.
  std::vector<std::string> warnings;

  int markers() const { return layout.size(); }
  // Frames: from the samples, or from the analog samples when there are no markers (a
  // force-plate or EMG-only recording).
  int64_t frames() const {
    if (!layout.names.empty()) return static_cast<int64_t>(xyz.size()) / (3 * markers());
    return analog.samples_per_frame > 0 ? analog.num_samples() / analog.samples_per_frame : 0;
  }
  // Pointer to frame f's markers × 3 values.
  const float* frame(int64_t f) const { return xyz.data() + f * 3 * markers(); }
  float* frame(int64_t f) { return xyz.data() + f * 3 * markers(); }
};

// Makes repeated marker names unique, as real C3D files have them (two markers labelled "RKNE"):
// the first keeps its name, the next ones get "_2", "_3", ... ("RKNE", "RKNE_2"), skipping a
// suffix another marker has already. Returns one line per name that repeated, saying what it
// became; nothing when the names were unique.
std::vector<std::string> MakeNamesUnique(std::vector<std::string>& names);

// Millimetres per one `units` ("mm" 1, "cm" 10, "m" 1000, "in" 25.4); nullopt for an unknown unit.
std::optional<double> MillimetresPerUnit(std::string_view units);

// Converts `take.xyz` to millimetres (the program's unit) in place; an unknown unit is an error.
Status ConvertToMillimetres(Take& take);

// Checks the sizes a writer relies on: xyz size a multiple of 3·markers, roles empty or one per
// marker, analog labels and units consistent, analog sample count = frames × samples per frame.
// Names the first violated one.
Status CheckShape(const Take& take);

// CheckShape, and that marker names are non-empty and unique (what the database relies on;
// files from other tools may repeat a label, so readers do not require it).
Status Validate(const Take& take);

}  // namespace efase::devices
