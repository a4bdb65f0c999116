#pragma once

#include <cstdint>
#include <istream>
#include <memory>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/c3d_bytes.h"
#include "devices/c3d_parameters.h"
#include "devices/take.h"

namespace efase::devices {

// What a C3D file holds, with its header and parameters reconciled. Where the two disagree the
// parameter wins (POINT:USED, POINT:SCALE, POINT:RATE, POINT:DATA_START, TRIAL:ACTUAL_*_FIELD),
// and the disagreement is listed in `warnings`.
struct C3dInfo {
  C3dProcessor processor = C3dProcessor::kIntel;
  bool float_storage = true;        // POINT:SCALE < 0: IEEE/VAX floats, otherwise scaled int16
  int points = 0;                   // markers per frame
  int64_t frames = 0;               // frames in the file
  int64_t first_frame = 1;          // number of the first frame (1-based count of the capture)
  double rate_hz = 0;               // marker frame rate
  double point_scale = 1;           // |POINT:SCALE|: file units per int16 step (int storage)
  std::string units = "mm";         // POINT:UNITS
  std::vector<std::string> labels;  // `points` names, trimmed (POINT:LABELS, LABELS2, ...)
  std::vector<std::string> descriptions;  // POINT:DESCRIPTIONS, where present
  int analog_channels = 0;
  int analog_samples_per_frame = 0;  // analog samples per channel per marker frame
  double analog_rate_hz = 0;
  std::vector<std::string> analog_labels;  // one per channel
  std::vector<std::string> analog_units;   // one per channel (may be empty strings)
  std::vector<float> analog_scale;         // one per channel: ANALOG:SCALE
  std::vector<float> analog_offset;        // one per channel: ANALOG:OFFSET
  float analog_gen_scale = 1;              // ANALOG:GEN_SCALE
  bool analog_unsigned = false;            // ANALOG:FORMAT "UNSIGNED"
  std::vector<Event> events;               // EVENT group, or the header's events without one
  int64_t data_start = 0;                  // byte offset of frame 0
  int64_t frame_bytes = 0;                 // bytes per frame (points and analog)
  int64_t file_bytes = 0;
  std::vector<std::string> warnings;  // vendor quirks tolerated while reading
};

// Reads a C3D file incrementally: Open parses the header and the parameter section; frames are
// decoded on request, any range, through a reused buffer, so memory stays at what the caller asks
// for. Handles Intel, DEC and MIPS processor types, int and float storage, locked names,
// parameter records chained across blocks, more than 255 points and more than 65535 frames.
// Not thread-safe: one reader per thread.
class C3dReader {
 public:
  // Opens over a stream the caller keeps alive while the reader is in use. `name` is used in
  // messages. Errors: not a C3D file, truncated, inconsistent counts, bad parameter records.
  static Result<std::unique_ptr<C3dReader>> Open(std::istream& in, const std::string& name);
  // Opens the file at `path` (owned by the reader).
  static Result<std::unique_ptr<C3dReader>> OpenFile(const std::string& path);

  const C3dInfo& info() const { return info_; }
  const C3dParameters& parameters() const { return parameters_; }

  // Decodes frames [first, first + count) (0-based within the file) into `xyz`:
  // count × points × 3, in the file's units, NaN where the residual word marks a sample missing.
  // `xyz` is resized; its capacity is reused.
  Status ReadPoints(int64_t first, int64_t count, FloatBuffer& xyz);
  // Decodes the analog samples of frames [first, first + count) into `analog`:
  // (count × samples_per_frame) × channels, physical units ((raw - offset) × scale × gen_scale).
  Status ReadAnalog(int64_t first, int64_t count, FloatBuffer& analog);

  ~C3dReader();
  C3dReader(const C3dReader&) = delete;
  C3dReader& operator=(const C3dReader&) = delete;

  // The name messages start with (the path, for OpenFile).
  const std::string& name() const { return name_; }

 private:
  C3dReader(std::istream& in, std::string name);
  Status ReadChunk(int64_t first, int64_t count);
  Status CheckRange(int64_t first, int64_t count) const;

  std::unique_ptr<std::istream> owned_;
  std::istream* in_;
  std::string name_;
  C3dInfo info_;
  C3dParameters parameters_;
  std::vector<uint8_t> buffer_;  // reused raw bytes of a run of frames
};

// Reads a whole take (points, analog, events) in the file's units. meta.rate_hz and
// meta.source_path are set; the EFASE group's tags (take id, sentence, text, emotion, actor,
// session, start time), when the file has one, fill the rest of meta.
Result<Take> ReadC3d(std::istream& in, const std::string& name);
Result<Take> ReadC3dFile(const std::string& path);

}  // namespace efase::devices
