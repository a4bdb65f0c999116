#include "devices/c3d_reader.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>

#include "base/text.h"

namespace efase::devices {
namespace {

constexpr int64_t kBlock = 512;
constexpr size_t kChunkBytes = 1 << 20;  // raw bytes decoded per read
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Header word n (1-based, as the C3D spec counts) starts at byte 2(n-1).
constexpr int Word(int n) { return 2 * (n - 1); }

// The fields of the 512-byte header block that the reader uses.
struct Header {
  int parameter_block = 0;
  int points = 0;
  int analog_per_frame = 0;  // channels × samples per frame
  int first_frame = 0;
  int last_frame = 0;
  float scale = 0;
  int data_start_block = 0;
  int analog_samples_per_frame = 0;
  float rate = 0;
  std::vector<Event> events;
};

Header DecodeHeader(const uint8_t* h, C3dProcessor proc) {
  Header out;
  out.parameter_block = h[0];
  out.points = c3d::LoadU16(h + Word(2), proc);
  out.analog_per_frame = c3d::LoadU16(h + Word(3), proc);
  out.first_frame = c3d::LoadU16(h + Word(4), proc);
  out.last_frame = c3d::LoadU16(h + Word(5), proc);
  out.scale = c3d::LoadF32(h + Word(7), proc);
  out.data_start_block = c3d::LoadU16(h + Word(9), proc);
  out.analog_samples_per_frame = c3d::LoadU16(h + Word(10), proc);
  out.rate = c3d::LoadF32(h + Word(11), proc);
  // Words 150..234: key 12345 when event labels are 4 characters, event count, 18 times
  // (seconds, words 153..188), 18 display flags, 18 four-character labels (words 199..234).
  const int count = c3d::LoadU16(h + Word(151), proc);
  if (c3d::LoadU16(h + Word(150), proc) == 12345 && count > 0 && count <= 18) {
    for (int i = 0; i < count; ++i) {
      Event e;
      e.time_s = c3d::LoadF32(h + Word(153) + 4 * i, proc);
      std::string label(reinterpret_cast<const char*>(h + Word(199) + 4 * i), 4);
      e.label = std::string(Trim(label));
      if (!IsPrintableAscii(e.label) || !std::isfinite(e.time_s)) continue;
      out.events.push_back(std::move(e));
    }
  }
  return out;
}

// Concatenates PREFIX, PREFIX2, PREFIX3, ... (labels beyond 255 points continue that way).
std::vector<std::string> ChainedStrings(const C3dParameters& p,
                                        std::string_view group,
                                        std::string_view name) {
  std::vector<std::string> out = p.Strings(group, name);
  for (int k = 2;; ++k) {
    const C3dParameter* more = p.Find(group, std::string(name) + std::to_string(k));
    if (more == nullptr) break;
    for (std::string& s : more->Strings()) out.push_back(std::move(s));
  }
  return out;
}

// Resizes `names` to n, naming the unnamed ones "<prefix>N" (1-based), the way vendors do.
void FillNames(std::vector<std::string>& names, int n, const std::string& prefix) {
  names.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    if (names[i].empty()) names[i] = prefix + std::to_string(i + 1);
  }
}

// Labels are printable ASCII (the C3D spec's character set): a byte outside it is a corrupt or
// foreign-encoded file, named with its entry rather than passed on.
Status CheckLabels(const std::vector<std::string>& labels, const std::string& parameter) {
  for (size_t i = 0; i < labels.size(); ++i) {
    if (!IsPrintableAscii(labels[i])) {
      return Status::Error(parameter + " entry " + std::to_string(i + 1) + " '" +
                           Printable(labels[i]) +
                           "' is not printable ASCII; C3D labels are ASCII (foreign encoding or "
                           "corrupt file?)");
    }
  }
  return Status::Ok();
}

// A count that a parameter gives as int16 (unsigned beyond 32767) or as float.
std::optional<int64_t> CountParameter(const C3dParameters& p,
                                      std::string_view group,
                                      std::string_view name) {
  const C3dParameter* param = p.Find(group, name);
  if (param == nullptr) return std::nullopt;
  // An int16 count above 32767 is stored as its unsigned bit pattern (negative when read signed).
  if (param->type == C3dType::kInt16) return param->Unsigned(0);
  const std::optional<double> v = param->Number(0);
  if (!v || !std::isfinite(*v) || *v < 0 || *v > 4.0e9) return std::nullopt;
  return static_cast<int64_t>(std::llround(*v));
}

// TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD: two int16 words, low then high, making one
// 32-bit frame number: how files with more than 65535 frames give their range.
std::optional<int64_t> TrialField(const C3dParameters& p, std::string_view name) {
  const C3dParameter* param = p.Find("TRIAL", name);
  if (param == nullptr || param->type != C3dType::kInt16 || param->values.size() < 2) {
    return std::nullopt;
  }
  return *param->Unsigned(0) + (*param->Unsigned(1) << 16);
}

// The events of group `group` (EVENT, or EVENTS as a vendor names it): LABELS, CONTEXTS, TIMES
// and USED.
std::vector<Event> EventsFromGroup(const C3dParameters& p, std::string_view group) {
  std::vector<Event> events;
  const C3dParameter* times = p.Find(group, "TIMES");
  if (times == nullptr || times->type != C3dType::kFloat) return events;
  const std::vector<std::string> labels = p.Strings(group, "LABELS");
  const std::vector<std::string> contexts = p.Strings(group, "CONTEXTS");
  int64_t used = static_cast<int64_t>(times->values.size()) / 2;
  if (const std::optional<int64_t> n = CountParameter(p, group, "USED")) {
    used = std::min(used, *n);
  }
  // TIMES is 2 × n: minutes, then seconds, per event.
  for (int64_t i = 0; i < used; ++i) {
    Event e;
    e.time_s = times->values[2 * i] * 60.0 + times->values[2 * i + 1];
    if (i < static_cast<int64_t>(labels.size())) e.label = labels[i];
    if (i < static_cast<int64_t>(contexts.size())) e.context = contexts[i];
    events.push_back(std::move(e));
  }
  return events;
}

std::vector<float> PerChannel(const C3dParameters& p,
                              std::string_view name,
                              int channels,
                              float fallback) {
  std::vector<float> out(static_cast<size_t>(channels), fallback);
  std::vector<double> values = p.Numbers("ANALOG", name);
  // ANALOG:SCALE and OFFSET continue in SCALE2, OFFSET2, ... past 255 channels.
  for (int k = 2;; ++k) {
    const std::vector<double> more = p.Numbers("ANALOG", std::string(name) + std::to_string(k));
    if (more.empty()) break;
    values.insert(values.end(), more.begin(), more.end());
  }
  for (size_t i = 0; i < out.size() && i < values.size(); ++i) {
    out[i] = static_cast<float>(values[i]);
  }
  return out;
}

// Decodes `frames` frames of points from `src` (frame stride `stride` bytes) into `dst`.
template <C3dProcessor P, bool kFloat>
void DecodePoints(
    const uint8_t* src, int64_t frames, int points, int64_t stride, float scale, float* dst) {
  for (int64_t f = 0; f < frames; ++f) {
    const uint8_t* s = src + f * stride;
    for (int m = 0; m < points; ++m, dst += 3) {
      float x, y, z;
      bool missing;
      if constexpr (kFloat) {
        const uint8_t* q = s + 16 * m;
        x = c3d::LoadF32(q, P);
        y = c3d::LoadF32(q + 4, P);
        z = c3d::LoadF32(q + 8, P);
        missing = c3d::LoadF32(q + 12, P) < 0;
      } else {
        const uint8_t* q = s + 8 * m;
        x = static_cast<float>(c3d::LoadI16(q, P)) * scale;
        y = static_cast<float>(c3d::LoadI16(q + 2, P)) * scale;
        z = static_cast<float>(c3d::LoadI16(q + 4, P)) * scale;
        missing = c3d::LoadI16(q + 6, P) < 0;
      }
      dst[0] = missing ? kNaN : x;
      dst[1] = missing ? kNaN : y;
      dst[2] = missing ? kNaN : z;
    }
  }
}

template <C3dProcessor P>
void DecodePointsFor(bool is_float,
                     const uint8_t* src,
                     int64_t frames,
                     int points,
                     int64_t stride,
                     float scale,
                     float* dst) {
  if (is_float) {
    DecodePoints<P, true>(src, frames, points, stride, scale, dst);
  } else {
    DecodePoints<P, false>(src, frames, points, stride, scale, dst);
  }
}

}  // namespace

namespace {

Status ReadAt(
    std::istream& in, int64_t offset, size_t bytes, uint8_t* out, const std::string& name) {
  in.clear();
  in.seekg(offset);
  in.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(bytes));
  if (static_cast<size_t>(in.gcount()) != bytes) {
    return Status::Error(name + ": cannot read " + std::to_string(bytes) + " bytes at byte " +
                         std::to_string(offset) + "; truncated file?");
  }
  return Status::Ok();
}

// The bytes of the parameter section: from its first block up to the data (or, when the
// header's data start is not after it, the block count the section itself gives).
Status ReadParameterSection(std::istream& in,
                            const std::string& name,
                            int64_t file_bytes,
                            int parameter_block,
                            std::vector<uint8_t>& section) {
  const int64_t start = (parameter_block - 1) * kBlock;
  uint8_t head[4];
  EFASE_RETURN_IF_ERROR(ReadAt(in, start, 4, head, name));
  const auto processor = static_cast<C3dProcessor>(head[3]);
  const int64_t blocks = head[2];
  int64_t end = start + std::max<int64_t>(blocks, 1) * kBlock;
  // The header's data start word, decoded with the section's processor type.
  uint8_t word[2];
  EFASE_RETURN_IF_ERROR(ReadAt(in, Word(9), 2, word, name));
  const int64_t data_block = c3d::LoadU16(word, processor);
  if (data_block > parameter_block) end = std::max(end, (data_block - 1) * kBlock);
  end = std::min(end, file_bytes);
  section.resize(static_cast<size_t>(end - start));
  return ReadAt(in, start, section.size(), section.data(), name);
}

// One reading of how many frames the file has, and where it says so.
struct FrameCount {
  int64_t frames = 0;
  int64_t first_frame = 1;
  std::string source;
};

// The frame counts a file gives, most authoritative first (c3d.org, "Reading the frame count"):
// POINT:FRAMES (int16, read unsigned, or float); where it saturated at 65535, POINT:LONG_FRAMES
// and TRIAL's 32-bit ACTUAL_START_FIELD / ACTUAL_END_FIELD; then TRIAL and the header's words
// 4-5 (the capture's first and last frame numbers, 16 bits each), for files without POINT:FRAMES.
std::vector<FrameCount> FrameCandidates(const Header& h, const C3dParameters& p) {
  std::vector<FrameCount> out;
  const FrameCount header{h.last_frame >= h.first_frame ? h.last_frame - h.first_frame + 1 : 0,
                          h.first_frame,
                          "header words 4-5 (frames " + std::to_string(h.first_frame) + ".." +
                              std::to_string(h.last_frame) + ")"};
  std::optional<FrameCount> trial;
  const std::optional<int64_t> start = TrialField(p, "ACTUAL_START_FIELD");
  const std::optional<int64_t> end = TrialField(p, "ACTUAL_END_FIELD");
  if (start && end && *end >= *start && *start > 0) {
    trial = FrameCount{*end - *start + 1,
                       *start,
                       "TRIAL:ACTUAL_START_FIELD/END_FIELD (frames " + std::to_string(*start) +
                           ".." + std::to_string(*end) + ")"};
  }
  const int64_t first = trial ? trial->first_frame : h.first_frame;
  const std::optional<int64_t> frames = CountParameter(p, "POINT", "FRAMES");
  if (frames) {
    if (*frames == 65535) {
      if (const std::optional<int64_t> long_frames = CountParameter(p, "POINT", "LONG_FRAMES")) {
        out.push_back({*long_frames, first, "POINT:LONG_FRAMES"});
      }
      if (trial) out.push_back(*trial);
    }
    out.push_back({*frames, first, "POINT:FRAMES"});
  }
  if (trial) out.push_back(*trial);
  out.push_back(header);
  return out;
}

// The analog layout. Header word 3 counts the analog words in every frame (channels × samples
// per frame), so it fixes the data layout; ANALOG:USED names the channels when it divides that
// count, and header word 10 (samples per frame) otherwise.
Status AnalogLayout(const Header& h, const C3dParameters& p, C3dInfo& info) {
  const std::optional<int64_t> used = CountParameter(p, "ANALOG", "USED");
  const int64_t total = h.analog_per_frame;
  int64_t channels = 0;
  int64_t spf = 0;
  if (total == 0) {
    if (used && *used > 0) {
      info.warnings.push_back("ANALOG:USED is " + std::to_string(*used) +
                              " but header word 3 gives no analog samples; analog ignored");
    }
  } else if (used && *used > 0 && total % *used == 0) {
    channels = *used;
    spf = total / channels;
  } else {
    const int64_t word10 = h.analog_samples_per_frame;
    spf = word10 > 0 && total % word10 == 0 ? word10 : 1;
    channels = total / spf;
    info.warnings.push_back((used ? "ANALOG:USED (" + std::to_string(*used) + ") does not divide"
                                  : std::string("no ANALOG:USED for")) +
                            " header word 3 (" + std::to_string(total) +
                            " analog samples per frame); read as " + std::to_string(channels) +
                            " channels x " + std::to_string(spf) + " samples");
  }
  if (channels > 65535 || spf > 65535 || (channels > 0 && spf <= 0)) {
    return Status::Error("analog layout of " + std::to_string(channels) + " channels x " +
                         std::to_string(spf) + " samples per frame is not valid");
  }
  if (channels == 0) spf = 0;
  info.analog_channels = static_cast<int>(channels);
  info.analog_samples_per_frame = static_cast<int>(spf);
  info.analog_rate_hz = info.rate_hz * static_cast<double>(spf);
  if (const std::optional<double> rate = p.Number("ANALOG", "RATE"); rate && channels > 0) {
    info.analog_rate_hz = *rate;
  }
  const int n = info.analog_channels;
  info.analog_labels = ChainedStrings(p, "ANALOG", "LABELS");
  FillNames(info.analog_labels, n, "Channel");
  EFASE_RETURN_IF_ERROR(CheckLabels(info.analog_labels, "ANALOG:LABELS"));
  info.analog_units = ChainedStrings(p, "ANALOG", "UNITS");
  info.analog_units.resize(static_cast<size_t>(n));
  info.analog_scale = PerChannel(p, "SCALE", n, 1.0f);
  info.analog_offset = PerChannel(p, "OFFSET", n, 0.0f);
  info.analog_gen_scale = static_cast<float>(p.Number("ANALOG", "GEN_SCALE").value_or(1.0));
  info.analog_unsigned = p.String("ANALOG", "FORMAT") == "UNSIGNED";
  // Offsets of unsigned data are stored as int16 words holding 0..65535.
  const C3dParameter* offset = p.Find("ANALOG", "OFFSET");
  if (info.analog_unsigned && offset != nullptr && offset->type == C3dType::kInt16) {
    for (float& o : info.analog_offset) {
      o = static_cast<float>(static_cast<uint16_t>(static_cast<int16_t>(o)));
    }
  }
  return Status::Ok();
}

// Fills the point layout of `info` from the header and the POINT group. The point count is
// POINT:USED's where it has one; DataLayout may take header word 2's instead.
Status PointLayout(const Header& h, const C3dParameters& p, C3dInfo& info) {
  auto& warnings = info.warnings;
  info.points = h.points;
  if (const std::optional<int64_t> used = CountParameter(p, "POINT", "USED")) {
    if (*used > 65535) {
      return Status::Error("POINT:USED is " + std::to_string(*used) +
                           "; a C3D file holds at most 65535 points");
    }
    info.points = static_cast<int>(*used);
  }
  double scale = h.scale;
  if (const std::optional<double> s = p.Number("POINT", "SCALE")) {
    if (*s != h.scale) {
      warnings.push_back("POINT:SCALE is " + std::to_string(*s) + ", header scale is " +
                         std::to_string(h.scale) + "; using POINT:SCALE");
    }
    scale = *s;
  }
  if (!std::isfinite(scale)) return Status::Error("POINT:SCALE is not a finite number");
  info.float_storage = scale < 0;
  info.point_scale = std::abs(scale);
  info.rate_hz = p.Number("POINT", "RATE").value_or(h.rate);
  if (!std::isfinite(info.rate_hz) || info.rate_hz < 0 || info.rate_hz > 1e6) {
    return Status::Error("frame rate " + std::to_string(info.rate_hz) + " Hz is not valid");
  }
  info.units = p.String("POINT", "UNITS");
  if (info.units.empty()) info.units = "mm";
  return Status::Ok();
}

// The points' names and descriptions, once their count is settled.
Status PointNames(const C3dParameters& p, C3dInfo& info) {
  info.labels = ChainedStrings(p, "POINT", "LABELS");
  if (static_cast<int>(info.labels.size()) < info.points) {
    info.warnings.push_back("POINT:LABELS names " + std::to_string(info.labels.size()) + " of " +
                            std::to_string(info.points) + " points; the rest named Point<N>");
  }
  FillNames(info.labels, info.points, "Point");
  EFASE_RETURN_IF_ERROR(CheckLabels(info.labels, "POINT:LABELS"));
  info.descriptions = ChainedStrings(p, "POINT", "DESCRIPTIONS");
  info.descriptions.resize(static_cast<size_t>(info.points));
  return Status::Ok();
}

int64_t FrameBytes(const C3dInfo& info, int64_t points) {
  const int64_t word = info.float_storage ? 4 : 2;
  return word * (4 * points + int64_t{info.analog_channels} * info.analog_samples_per_frame);
}

// How `frames` frames of `frame_bytes` from block `data_block` fit a file of `file_bytes`: 2 when
// they end in its last 512-byte block (the data section is exactly that long), 1 when more of
// the file follows them, 0 when they do not fit.
int Fit(int64_t data_block, int64_t frame_bytes, int64_t frames, int64_t file_bytes) {
  const int64_t start = (data_block - 1) * kBlock;
  if (frame_bytes > 0 && frames > (file_bytes - start) / frame_bytes) return 0;
  const int64_t left = file_bytes - start - frames * frame_bytes;
  if (left < 0) return 0;
  return left < kBlock ? 2 : 1;
}

// Where the data starts and how many points a frame has, when the header and the POINT group
// disagree: POINT:DATA_START and POINT:USED win, unless the declared frames fit the file from
// header words 9 and 2 and not from them, or fit it exactly from them and not from the
// parameters (a file rewritten by a tool that left a parameter stale). Says which it took.
struct DataChoice {
  int64_t data_block = 0;
  int points = 0;
};
Result<DataChoice> ChooseDataLayout(const Header& h,
                                    const C3dParameters& p,
                                    int64_t declared,
                                    C3dInfo& info) {
  const std::optional<int64_t> ds = CountParameter(p, "POINT", "DATA_START");
  const std::optional<int64_t> used = CountParameter(p, "POINT", "USED");
  const int64_t word9 = h.data_start_block;
  std::vector<int64_t> blocks;
  if (ds && *ds > h.parameter_block) blocks.push_back(*ds);
  if (word9 > h.parameter_block && (blocks.empty() || blocks[0] != word9)) blocks.push_back(word9);
  if (blocks.empty()) {
    const int64_t given = ds ? *ds : word9;
    return Status::Error("data start block " + std::to_string(given) +
                         " is not after the parameter block " + std::to_string(h.parameter_block));
  }
  std::vector<int> counts = {info.points};
  if (used && h.points != info.points) counts.push_back(h.points);
  // Where the fit does not decide (a short take fits the last block's padding either way), the
  // count that POINT:LABELS names wins.
  const size_t labels = ChainedStrings(p, "POINT", "LABELS").size();
  const auto fit = [&](int64_t block, int points) {
    return Fit(block, FrameBytes(info, points), declared, info.file_bytes);
  };
  DataChoice best{blocks[0], counts[0]};
  int best_score = -1;
  for (const int points : counts) {
    for (const int64_t block : blocks) {
      const int score = 2 * fit(block, points) + (labels == static_cast<size_t>(points) ? 1 : 0);
      if (score > best_score) {
        best_score = score;
        best = {block, points};
      }
    }
  }
  // Whether the data itself decided against POINT:USED (or only the labels did).
  const bool data_decided = fit(best.data_block, best.points) > fit(best.data_block, counts[0]);
  auto& warnings = info.warnings;
  const std::string frames = "the declared " + std::to_string(declared) + " frames";
  if (ds && *ds <= h.parameter_block) {
    warnings.push_back("POINT:DATA_START is " + std::to_string(*ds) +
                       ", not after the parameters; using header word 9 (" + std::to_string(word9) +
                       ")");
  } else if (ds && best.data_block != *ds) {
    warnings.push_back("POINT:DATA_START is " + std::to_string(*ds) + ", header word 9 is " +
                       std::to_string(word9) + "; " + frames + " fit the file from block " +
                       std::to_string(word9) + ", not from " + std::to_string(*ds) +
                       ": using header word 9");
  } else if (ds && *ds != word9) {
    warnings.push_back("POINT:DATA_START is " + std::to_string(*ds) + ", header word 9 is " +
                       std::to_string(word9) + "; using POINT:DATA_START");
  }
  if (used && best.points != *used) {
    const std::string why = data_decided ? frames + " fill the data section with " +
                                               std::to_string(h.points) + " points, not " +
                                               std::to_string(*used)
                                         : "POINT:LABELS names " + std::to_string(h.points) +
                                               " points and the data fits either count";
    warnings.push_back("POINT:USED is " + std::to_string(*used) + ", header word 2 is " +
                       std::to_string(h.points) + "; " + why + ": using header word 2");
  } else if (used && *used != h.points) {
    warnings.push_back("POINT:USED is " + std::to_string(*used) + ", header word 2 is " +
                       std::to_string(h.points) + "; using POINT:USED");
  }
  return best;
}

Status DataLayout(const Header& h, const C3dParameters& p, C3dInfo& info) {
  const std::vector<FrameCount> candidates = FrameCandidates(h, p);
  Result<DataChoice> choice = ChooseDataLayout(h, p, candidates.front().frames, info);
  if (!choice.ok()) return choice.status();
  info.points = choice->points;
  info.data_start = (choice->data_block - 1) * kBlock;
  info.frame_bytes = FrameBytes(info, info.points);
  const int64_t available = std::max<int64_t>(0, info.file_bytes - info.data_start);
  const int64_t whole =
      info.frame_bytes > 0 ? available / info.frame_bytes : std::numeric_limits<int64_t>::max();
  // The most authoritative count that the file holds; where that is not the first one, or
  // disagrees with the header, say so.
  const FrameCount& best = candidates.front();
  for (const FrameCount& c : candidates) {
    if (c.frames > whole) continue;
    if (&c != &best) {
      info.warnings.push_back(best.source + " gives " + std::to_string(best.frames) +
                              " frames but the file holds " + std::to_string(whole) + "; using " +
                              c.source + ": " + std::to_string(c.frames));
    } else if (c.frames != candidates.back().frames) {
      info.warnings.push_back(c.source + " gives " + std::to_string(c.frames) + " frames, " +
                              candidates.back().source + " " +
                              std::to_string(candidates.back().frames) + "; using " + c.source);
    }
    info.frames = c.frames;
    info.first_frame = c.first_frame;
    return Status::Ok();
  }
  return Status::Error(best.source + " gives " + std::to_string(best.frames) + " frames of " +
                       std::to_string(info.frame_bytes) + " bytes (" + std::to_string(info.points) +
                       " points, " + std::to_string(info.analog_channels) +
                       " analog channels) from byte " + std::to_string(info.data_start) +
                       ", but the file has room for " + std::to_string(whole) +
                       "; truncated file?");
}

// The groups of a file that hold data of their own beyond points and analog channels (a
// vendor's ROTATION, say): those with a USED or DATA_START parameter that are not the spec's.
std::vector<std::string> OtherDataGroups(const C3dParameters& p) {
  static constexpr std::string_view kKnown[] = {"POINT",
                                                "ANALOG",
                                                "TRIAL",
                                                "EVENT",
                                                "EVENTS",
                                                "EVENT_CONTEXT",
                                                "SUBJECTS",
                                                "FORCE_PLATFORM",
                                                "MANUFACTURER",
                                                "SEG",
                                                "PROCESSING",
                                                "ANALYSIS",
                                                "EFASE"};
  std::vector<std::string> out;
  for (const C3dGroup& g : p.groups()) {
    bool known = false;
    for (const std::string_view k : kKnown) known = known || p.FindGroup(k) == &g;
    if (!known && (p.Find(g.name, "USED") != nullptr || p.Find(g.name, "DATA_START") != nullptr)) {
      out.push_back(g.name);
    }
  }
  return out;
}

// Frames with neither points nor analog channels: what they hold, for the messages.
std::string NothingEfaseCarries(const C3dInfo& info, const C3dParameters& p) {
  std::string what = std::to_string(info.frames) + " frames with no points and no analog channels";
  const std::vector<std::string> groups = OtherDataGroups(p);
  for (size_t i = 0; i < groups.size(); ++i) {
    what += (i == 0 ? "; their data is in group " : ", ") + groups[i];
  }
  if (!groups.empty()) what += ", which efase does not carry";
  return what;
}

}  // namespace

C3dReader::C3dReader(std::istream& in, std::string name) : in_(&in), name_(std::move(name)) {}
C3dReader::~C3dReader() = default;

Result<std::unique_ptr<C3dReader>> C3dReader::OpenFile(const std::string& path) {
  auto file = std::make_unique<std::ifstream>(path, std::ios::binary);
  if (!file->is_open()) return Status::Error(path + ": cannot open file");
  Result<std::unique_ptr<C3dReader>> reader = Open(*file, path);
  if (reader.ok()) (*reader)->owned_ = std::move(file);
  return reader;
}

Result<std::unique_ptr<C3dReader>> C3dReader::Open(std::istream& in, const std::string& name) {
  std::unique_ptr<C3dReader> r(new C3dReader(in, name));
  C3dInfo& info = r->info_;
  in.clear();
  in.seekg(0, std::ios::end);
  info.file_bytes = static_cast<int64_t>(in.tellg());
  if (info.file_bytes < kBlock) {
    return Status::Error(name + ": file is " +
                         std::to_string(std::max<int64_t>(info.file_bytes, 0)) +
                         " bytes, shorter than the 512-byte C3D header");
  }
  uint8_t head[kBlock];
  EFASE_RETURN_IF_ERROR(ReadAt(in, 0, kBlock, head, name));
  if (head[1] != 0x50) {
    return Status::Error(name + ": not a C3D file (byte 2 is " + std::to_string(head[1]) +
                         ", expected 80)");
  }
  const int parameter_block = head[0];
  if (parameter_block < 1 || (parameter_block - 1) * kBlock + 4 > info.file_bytes) {
    return Status::Error(name + ": parameter section at block " + std::to_string(parameter_block) +
                         " is outside the file");
  }
  std::vector<uint8_t> section;
  EFASE_RETURN_IF_ERROR(ReadParameterSection(in, name, info.file_bytes, parameter_block, section));
  const uint8_t proc = section[3];
  if (proc < 84 || proc > 86) {
    return Status::Error(name + ": unknown processor type " + std::to_string(proc) + " at byte " +
                         std::to_string((parameter_block - 1) * kBlock + 3) +
                         " (expected 84 Intel, 85 DEC or 86 MIPS)");
  }
  info.processor = static_cast<C3dProcessor>(proc);
  const Header header = DecodeHeader(head, info.processor);
  Result<C3dParameters> params =
      ParseC3dParameters(section, info.processor, name, (parameter_block - 1) * kBlock);
  if (!params.ok()) return params.status();
  r->parameters_ = std::move(params).value();
  const C3dParameters& p = r->parameters_;
  info.warnings = p.warnings;
  Status layout = PointLayout(header, p, info);
  if (layout.ok()) layout = AnalogLayout(header, p, info);
  if (layout.ok()) layout = DataLayout(header, p, info);
  if (layout.ok()) layout = PointNames(p, info);
  if (!layout.ok()) return layout.WithContext(name);
  if (info.points == 0 && info.analog_channels == 0 && info.frames > 0) {
    info.warnings.push_back(NothingEfaseCarries(info, p));
  }
  // The EVENT group, where the file has one, is the full list (even when it says none); a group
  // named EVENTS with the same parameters is a vendor's spelling of it.
  if (p.Find("EVENT", "USED") != nullptr) {
    info.events = EventsFromGroup(p, "EVENT");
  } else if (const C3dParameter* times = p.Find("EVENTS", "TIMES");
             p.FindGroup("EVENT") == nullptr && times != nullptr &&
             times->type == C3dType::kFloat) {
    info.events = EventsFromGroup(p, "EVENTS");
    info.warnings.push_back(
        "events read from group EVENTS (EVENT, as the C3D spec names it, is "
        "not there)");
  } else {
    info.events = header.events;
  }
  return r;
}

Status C3dReader::CheckRange(int64_t first, int64_t count) const {
  if (first < 0 || count < 0 || first > info_.frames || count > info_.frames - first) {
    return Status::Error(name_ + ": frames " + std::to_string(first) + ".." +
                         std::to_string(first + count - 1) + " requested, file has 0.." +
                         std::to_string(info_.frames - 1));
  }
  return Status::Ok();
}

Status C3dReader::ReadChunk(int64_t first, int64_t count) {
  const auto bytes = static_cast<size_t>(count * info_.frame_bytes);
  if (buffer_.size() < bytes) buffer_.resize(bytes);
  return ReadAt(*in_, info_.data_start + first * info_.frame_bytes, bytes, buffer_.data(), name_);
}

// Frames per chunk: about kChunkBytes of raw data, at least one frame.
static int64_t ChunkFrames(int64_t frame_bytes) {
  return std::max<int64_t>(1,
                           static_cast<int64_t>(kChunkBytes) / std::max<int64_t>(frame_bytes, 1));
}

Status C3dReader::ReadPoints(int64_t first, int64_t count, FloatBuffer& xyz) {
  EFASE_RETURN_IF_ERROR(CheckRange(first, count));
  const int points = info_.points;
  xyz.resize(static_cast<size_t>(count * points * 3));
  if (points == 0) return Status::Ok();
  const int64_t step = ChunkFrames(info_.frame_bytes);
  const auto scale = static_cast<float>(info_.point_scale);
  for (int64_t done = 0; done < count; done += step) {
    const int64_t n = std::min(step, count - done);
    EFASE_RETURN_IF_ERROR(ReadChunk(first + done, n));
    float* dst = xyz.data() + done * points * 3;
    const uint8_t* src = buffer_.data();
    const int64_t stride = info_.frame_bytes;
    switch (info_.processor) {
      case C3dProcessor::kIntel:
        DecodePointsFor<C3dProcessor::kIntel>(
            info_.float_storage, src, n, points, stride, scale, dst);
        break;
      case C3dProcessor::kDec:
        DecodePointsFor<C3dProcessor::kDec>(
            info_.float_storage, src, n, points, stride, scale, dst);
        break;
      case C3dProcessor::kMips:
        DecodePointsFor<C3dProcessor::kMips>(
            info_.float_storage, src, n, points, stride, scale, dst);
        break;
    }
  }
  return Status::Ok();
}

Status C3dReader::ReadAnalog(int64_t first, int64_t count, FloatBuffer& analog) {
  EFASE_RETURN_IF_ERROR(CheckRange(first, count));
  const int channels = info_.analog_channels;
  const int spf = info_.analog_samples_per_frame;
  analog.resize(static_cast<size_t>(count * spf * channels));
  if (channels == 0) return Status::Ok();
  const int64_t word = info_.float_storage ? 4 : 2;
  const int64_t analog_start = word * 4 * info_.points;
  const int64_t step = ChunkFrames(info_.frame_bytes);
  const C3dProcessor proc = info_.processor;
  for (int64_t done = 0; done < count; done += step) {
    const int64_t n = std::min(step, count - done);
    EFASE_RETURN_IF_ERROR(ReadChunk(first + done, n));
    float* dst = analog.data() + done * spf * channels;
    for (int64_t f = 0; f < n; ++f) {
      const uint8_t* s = buffer_.data() + f * info_.frame_bytes + analog_start;
      for (int k = 0; k < spf * channels; ++k, s += word) {
        const int c = k % channels;
        float raw;
        if (info_.float_storage) {
          raw = c3d::LoadF32(s, proc);
        } else if (info_.analog_unsigned) {
          raw = c3d::LoadU16(s, proc);
        } else {
          raw = c3d::LoadI16(s, proc);
        }
        *dst++ = (raw - info_.analog_offset[c]) * info_.analog_scale[c] * info_.analog_gen_scale;
      }
    }
  }
  return Status::Ok();
}

namespace {

// The EFASE group that the writer adds: the take's tags, so that a take exported by efase comes
// back with its metadata.
// A tag may span rows of 255 characters: the raw characters, trimmed at the end.
std::string Text(const C3dParameters& p, std::string_view name) {
  const C3dParameter* param = p.Find("EFASE", name);
  if (param == nullptr || param->type != C3dType::kChar) return {};
  return std::string(Trim(param->chars));
}

void ReadTakeTags(const C3dParameters& p, TakeMetadata& meta) {
  meta.id = Text(p, "TAKE_ID");
  meta.actor = Text(p, "ACTOR");
  meta.session = Text(p, "SESSION");
  meta.sentence_id = Text(p, "SENTENCE");
  meta.text = Text(p, "TEXT");
  meta.start_time = Text(p, "START_TIME");
  const std::string emotion = Text(p, "EMOTION");
  if (Result<Emotion> e = ParseEmotion(emotion); e.ok()) meta.emotion = *e;
  if (meta.actor.empty()) meta.actor = p.String("SUBJECTS", "NAMES");
}

Result<Take> ReadWholeTake(C3dReader& reader) {
  const C3dInfo& info = reader.info();
  if (info.points == 0 && info.analog_channels == 0 && info.frames > 0) {
    return Status::Error(reader.name() + ": " + NothingEfaseCarries(info, reader.parameters()) +
                         "; nothing to read");
  }
  Take take;
  take.layout.names = info.labels;
  take.units = info.units;
  take.first_frame = info.first_frame;
  take.meta.rate_hz = info.rate_hz;
  ReadTakeTags(reader.parameters(), take.meta);
  EFASE_RETURN_IF_ERROR(reader.ReadPoints(0, info.frames, take.xyz));
  if (info.analog_channels > 0) {
    take.analog.labels = info.analog_labels;
    take.analog.units = info.analog_units;
    take.analog.rate_hz = info.analog_rate_hz;
    take.analog.samples_per_frame = info.analog_samples_per_frame;
    EFASE_RETURN_IF_ERROR(reader.ReadAnalog(0, info.frames, take.analog.samples));
  }
  take.events = info.events;
  take.warnings = info.warnings;
  return take;
}

}  // namespace

Result<Take> ReadC3d(std::istream& in, const std::string& name) {
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::Open(in, name);
  if (!reader.ok()) return reader.status();
  return ReadWholeTake(**reader);
}

Result<Take> ReadC3dFile(const std::string& path) {
  Result<std::unique_ptr<C3dReader>> reader = C3dReader::OpenFile(path);
  if (!reader.ok()) return reader.status();
  Result<Take> take = ReadWholeTake(**reader);
  if (take.ok()) take->meta.source_path = path;
  return take;
}

}  // namespace efase::devices
