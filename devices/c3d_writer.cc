#include "devices/c3d_writer.h"

#include <algorithm>
#include <cmath>
#include <fstream>

#include "base/text.h"
#include "devices/c3d_bytes.h"
#include "devices/c3d_parameters.h"

namespace efase::devices {
namespace {

constexpr size_t kBlock = 512;
constexpr size_t kMaxLabel = 255;         // a char dimension is one byte
constexpr size_t kPerParam = 255;         // entries per LABELS parameter before LABELS2
constexpr size_t kMaxRecordData = 32000;  // data bytes in one parameter record
constexpr size_t kMaxEvents = 255;
constexpr float kIntRange = 32000;  // int16 steps used, leaving headroom below 32767

// Header word n (1-based, as the C3D spec counts) starts at byte 2(n-1).
constexpr size_t Word(int n) { return 2 * static_cast<size_t>(n - 1); }

// What a C3D parameter section can hold: events (one dimension byte) and tag lengths (rows of
// 255 characters within one record).
Status CheckFits(const Take& take) {
  if (take.events.size() > kMaxEvents) {
    return Status::Error(std::to_string(take.events.size()) + " events; a C3D file holds 255");
  }
  std::vector<std::string> event_text;
  for (const Event& e : take.events) {
    event_text.push_back(e.label);
    event_text.push_back(e.context);
  }
  size_t longest = 0;
  for (const std::string& t : event_text) {
    if (t.size() > kMaxLabel) {
      return Status::Error("event text '" + t.substr(0, 40) + "...' is longer than 255 characters");
    }
    longest = std::max(longest, t.size());
  }
  // EVENT:LABELS and CONTEXTS are one record each, every entry padded to the longest.
  if (longest * take.events.size() > kMaxRecordData) {
    return Status::Error(std::to_string(take.events.size()) + " events with labels of up to " +
                         std::to_string(longest) + " characters do not fit one C3D parameter (" +
                         std::to_string(kMaxRecordData) + " bytes)");
  }
  const TakeMetadata& m = take.meta;
  for (const std::string* t :
       {&m.id, &m.actor, &m.session, &m.sentence_id, &m.text, &m.start_time}) {
    if (t->size() > kMaxRecordData) {
      return Status::Error("take tag of " + std::to_string(t->size()) +
                           " characters; a C3D parameter holds " + std::to_string(kMaxRecordData));
    }
  }
  return Status::Ok();
}

// Strings of a char parameter: 255 characters at most (a dimension is one byte); labels also
// printable ASCII, which C3D readers expect.
Status CheckStrings(const std::vector<std::string>& labels, const std::string& what, bool ascii) {
  for (const std::string& l : labels) {
    if (ascii && !IsPrintableAscii(l)) {
      return Status::Error(what + " '" + Printable(l) + "' is not printable ASCII, as C3D needs");
    }
    if (l.size() > kMaxLabel) {
      return Status::Error(what + " '" + l.substr(0, 40) + "...' is longer than 255 characters");
    }
  }
  return Status::Ok();
}

// LABELS, LABELS2, LABELS3 ...: at most 255 strings each (a dimension is one byte), and at most
// kMaxRecordData bytes each (a record's next-record offset is a signed 16-bit word).
void SetChainedStrings(C3dParameters& p,
                       std::string_view group,
                       std::string_view name,
                       const std::vector<std::string>& strings) {
  size_t start = 0;
  for (int k = 1; k == 1 || start < strings.size(); ++k) {
    size_t end = start;
    size_t longest = 1;
    while (end < strings.size() && end - start < kPerParam &&
           (end - start + 1) * std::max(longest, strings[end].size()) <= kMaxRecordData) {
      longest = std::max(longest, strings[end].size());
      ++end;
    }
    const std::vector<std::string> part(strings.begin() + static_cast<long>(start),
                                        strings.begin() + static_cast<long>(end));
    p.SetStrings(group, k == 1 ? std::string(name) : std::string(name) + std::to_string(k), part);
    start = end;
  }
}

// SCALE, SCALE2, ...: 255 values each, as the reader and other tools continue them.
void SetChainedNumbers(C3dParameters& p,
                       std::string_view group,
                       std::string_view name,
                       const std::vector<float>& values,
                       C3dType type) {
  for (size_t start = 0, k = 1; k == 1 || start < values.size(); start += kPerParam, ++k) {
    const size_t end = std::min(values.size(), start + kPerParam);
    C3dParameter param;
    param.name = k == 1 ? std::string(name) : std::string(name) + std::to_string(k);
    param.type = type;
    param.values.assign(values.begin() + static_cast<long>(start),
                        values.begin() + static_cast<long>(end));
    param.dims = {static_cast<int>(end - start)};
    p.Set(group, std::move(param));
  }
}

// A free-text tag: one string of up to 255 characters, or rows of 255 when longer.
void SetText(C3dParameters& p, std::string_view name, const std::string& text) {
  if (text.empty()) return;
  C3dParameter param;
  param.name = name;
  param.type = C3dType::kChar;
  param.chars = text;
  if (text.size() <= kMaxLabel) {
    param.dims = {static_cast<int>(text.size())};
  } else {
    const size_t rows = (text.size() + kMaxLabel - 1) / kMaxLabel;
    param.chars.resize(rows * kMaxLabel, ' ');
    param.dims = {static_cast<int>(kMaxLabel), static_cast<int>(rows)};
  }
  p.Set("EFASE", std::move(param));
}

// The largest finite |v[i]| for i = start, start + stride, ... < n; 0 when there is none.
float MaxAbs(const FloatBuffer& v, size_t start, size_t stride) {
  float m = 0;
  for (size_t i = start; i < v.size(); i += stride) {
    if (std::isfinite(v[i])) m = std::max(m, std::abs(v[i]));
  }
  return m;
}

struct Plan {
  int points = 0;
  int64_t frames = 0;
  int channels = 0;
  int spf = 0;
  float point_scale = 1;            // int storage: units per step
  std::vector<float> analog_scale;  // int storage: per channel
  int64_t first_frame = 1;
  size_t frame_bytes = 0;
  bool float_storage = true;
};

Status MakePlan(const Take& take, const C3dWriteOptions& options, Plan& plan) {
  plan.points = take.markers();
  plan.frames = take.frames();
  plan.channels = take.analog.channels();
  plan.spf = plan.channels > 0 ? take.analog.samples_per_frame : 0;
  plan.first_frame = std::max<int64_t>(1, take.first_frame);
  plan.float_storage = options.float_storage;
  if (plan.points > 65535) return Status::Error("more than 65535 markers do not fit a C3D file");
  if (int64_t{plan.channels} * plan.spf > 65535) {
    return Status::Error("more than 65535 analog samples per frame do not fit a C3D file");
  }
  if (plan.first_frame + plan.frames - 1 > 0xFFFFFFFFll) {
    return Status::Error("frame numbers beyond 2^32 do not fit a C3D file");
  }
  const size_t word = plan.float_storage ? 4 : 2;
  plan.frame_bytes = word * (4 * size_t(plan.points) + size_t(plan.channels) * size_t(plan.spf));
  if (plan.float_storage) return Status::Ok();
  const float max_xyz = MaxAbs(take.xyz, 0, 1);
  plan.point_scale = options.int_scale > 0 ? static_cast<float>(options.int_scale)
                                           : (max_xyz > 0 ? max_xyz / kIntRange : 1.0f);
  if (max_xyz / plan.point_scale > 32767) {
    return Status::Error("coordinate " + std::to_string(max_xyz) + " does not fit int16 steps of " +
                         std::to_string(plan.point_scale) +
                         "; use a larger int_scale or float storage");
  }
  for (int c = 0; c < plan.channels; ++c) {
    const float m =
        MaxAbs(take.analog.samples, static_cast<size_t>(c), static_cast<size_t>(plan.channels));
    plan.analog_scale.push_back(m > 0 ? m / kIntRange : 1.0f);
  }
  return Status::Ok();
}

// The ANALOG group: its channels, rate and scales (the channel values' storage in `plan`).
void AddAnalogGroup(C3dParameters& p, const Take& take, const Plan& plan) {
  p.AddGroup("ANALOG", "analog data parameters");
  p.SetInt("ANALOG", "USED", {plan.channels});
  const double analog_rate =
      take.analog.rate_hz > 0 ? take.analog.rate_hz : take.meta.rate_hz * plan.spf;
  p.SetFloat("ANALOG", "RATE", {static_cast<float>(plan.channels > 0 ? analog_rate : 0)});
  p.SetFloat("ANALOG", "GEN_SCALE", {1.0f});
  if (plan.channels > 0) {
    SetChainedStrings(p, "ANALOG", "LABELS", take.analog.labels);
    std::vector<std::string> units = take.analog.units;
    units.resize(static_cast<size_t>(plan.channels));
    SetChainedStrings(p, "ANALOG", "UNITS", units);
    const std::vector<float> scale =
        plan.float_storage ? std::vector<float>(static_cast<size_t>(plan.channels), 1.0f)
                           : plan.analog_scale;
    SetChainedNumbers(p, "ANALOG", "SCALE", scale, C3dType::kFloat);
    SetChainedNumbers(p,
                      "ANALOG",
                      "OFFSET",
                      std::vector<float>(static_cast<size_t>(plan.channels), 0.0f),
                      C3dType::kInt16);
    p.SetStrings("ANALOG", "FORMAT", {"SIGNED"}, /*scalar=*/true);
    p.SetInt("ANALOG", "BITS", {16});
  }
}

// The EVENT group, when the take has events.
void AddEventGroup(C3dParameters& p, const Take& take) {
  if (take.events.empty()) return;
  p.AddGroup("EVENT", "events");
  std::vector<float> times;
  std::vector<std::string> labels, contexts;
  for (const Event& e : take.events) {
    times.push_back(0.0f);  // minutes
    times.push_back(static_cast<float>(e.time_s));
    labels.push_back(e.label);
    contexts.push_back(e.context);
  }
  p.SetInt("EVENT", "USED", {static_cast<int>(take.events.size())});
  p.SetFloat("EVENT", "TIMES", times, {2, static_cast<int>(take.events.size())});
  p.SetStrings("EVENT", "LABELS", labels);
  p.SetStrings("EVENT", "CONTEXTS", contexts);
}

// The EFASE group: the take's tags, when it has any.
void AddTagGroup(C3dParameters& p, const TakeMetadata& m) {
  const bool tagged = !m.id.empty() || !m.actor.empty() || !m.session.empty() ||
                      !m.sentence_id.empty() || !m.text.empty() || m.emotion.has_value() ||
                      !m.start_time.empty();
  if (tagged) {
    p.AddGroup("EFASE", "take tags");
    SetText(p, "TAKE_ID", m.id);
    SetText(p, "ACTOR", m.actor);
    SetText(p, "SESSION", m.session);
    SetText(p, "SENTENCE", m.sentence_id);
    SetText(p, "TEXT", m.text);
    SetText(p, "START_TIME", m.start_time);
    if (m.emotion) SetText(p, "EMOTION", std::string(EmotionName(*m.emotion)));
  }
}

C3dParameters MakeParameters(const Take& take, const Plan& plan, int64_t data_start_block) {
  C3dParameters p;
  p.AddGroup("POINT", "3-D point parameters");
  p.SetInt("POINT", "USED", {plan.points});
  p.SetFloat("POINT", "SCALE", {plan.float_storage ? -1.0f : plan.point_scale});
  p.SetFloat("POINT", "RATE", {static_cast<float>(take.meta.rate_hz)});
  p.SetInt("POINT", "DATA_START", {static_cast<int>(data_start_block)});
  // Over 65535 frames, POINT:FRAMES saturates and LONG_FRAMES (a float: exact to 2^24) and the
  // TRIAL fields carry the count, as c3d.org describes.
  p.SetInt("POINT", "FRAMES", {static_cast<int>(std::min<int64_t>(plan.frames, 65535))});
  if (plan.frames >= 65535) {
    p.SetFloat("POINT", "LONG_FRAMES", {static_cast<float>(plan.frames)});
  }
  SetChainedStrings(p, "POINT", "LABELS", take.layout.names);
  p.SetStrings("POINT", "UNITS", {take.units}, /*scalar=*/true);
  AddAnalogGroup(p, take, plan);
  if (plan.frames > 0) {
    const int64_t first = plan.first_frame;
    const int64_t last = plan.first_frame + plan.frames - 1;
    auto split = [](int64_t v) {
      return std::vector<int>{static_cast<int>(v & 0xFFFF), static_cast<int>(v >> 16)};
    };
    p.AddGroup("TRIAL", "trial parameters");
    p.SetInt("TRIAL", "ACTUAL_START_FIELD", split(first));
    p.SetInt("TRIAL", "ACTUAL_END_FIELD", split(last));
  }
  AddEventGroup(p, take);
  p.AddGroup("MANUFACTURER", "the software that wrote the file");
  p.SetStrings("MANUFACTURER", "COMPANY", {"efase"}, true);
  p.SetStrings("MANUFACTURER", "SOFTWARE", {"efase"}, true);
  AddTagGroup(p, take.meta);
  return p;
}

void MakeHeader(const Take& take, const Plan& plan, int64_t data_start_block, uint8_t* h) {
  std::fill(h, h + kBlock, 0);
  h[0] = 2;  // the parameter section starts at block 2
  h[1] = 0x50;
  const int64_t last = plan.first_frame + plan.frames - 1;
  c3d::StoreU16(h + Word(2), static_cast<uint16_t>(plan.points));
  c3d::StoreU16(h + Word(3), static_cast<uint16_t>(plan.channels * plan.spf));
  c3d::StoreU16(h + Word(4), static_cast<uint16_t>(std::min<int64_t>(plan.first_frame, 65535)));
  c3d::StoreU16(h + Word(5), static_cast<uint16_t>(std::clamp<int64_t>(last, 0, 65535)));
  c3d::StoreU16(h + Word(6), 10);  // maximum interpolation gap
  c3d::StoreF32(h + Word(7), plan.float_storage ? -1.0f : plan.point_scale);
  c3d::StoreU16(h + Word(9), static_cast<uint16_t>(data_start_block));
  c3d::StoreU16(h + Word(10), static_cast<uint16_t>(plan.spf));
  c3d::StoreF32(h + Word(11), static_cast<float>(take.meta.rate_hz));
  // Header events (at most 18, four-character labels); the EVENT group holds all of them.
  c3d::StoreU16(h + Word(150), 12345);
  const size_t n = std::min<size_t>(take.events.size(), 18);
  c3d::StoreU16(h + Word(151), static_cast<uint16_t>(n));
  for (size_t i = 0; i < n; ++i) {
    c3d::StoreF32(h + Word(153) + 4 * i, static_cast<float>(take.events[i].time_s));
    const std::string label = (take.events[i].label + "    ").substr(0, 4);
    std::copy(label.begin(), label.end(), h + Word(199) + 4 * i);
  }
}

// Encodes frames [first, first + n) into `buf` (n × frame_bytes).
void EncodeFrames(const Take& take, const Plan& plan, int64_t first, int64_t n, uint8_t* buf) {
  const int P = plan.points;
  const int A = plan.channels * plan.spf;
  const float inv_scale = 1.0f / plan.point_scale;
  for (int64_t f = first; f < first + n; ++f) {
    uint8_t* d = buf + (f - first) * static_cast<int64_t>(plan.frame_bytes);
    const float* xyz = take.xyz.data() + f * 3 * P;
    for (int m = 0; m < P; ++m, xyz += 3) {
      const bool missing =
          !(std::isfinite(xyz[0]) && std::isfinite(xyz[1]) && std::isfinite(xyz[2]));
      if (plan.float_storage) {
        for (int k = 0; k < 3; ++k) c3d::StoreF32(d + 4 * k, missing ? 0.0f : xyz[k]);
        c3d::StoreF32(d + 12, missing ? -1.0f : 0.0f);
        d += 16;
      } else {
        for (int k = 0; k < 3; ++k) {
          // The range was checked by division; the product may still round one step over.
          const float steps =
              missing ? 0.0f : std::clamp(std::nearbyint(xyz[k] * inv_scale), -32767.0f, 32767.0f);
          c3d::StoreI16(d + 2 * k, static_cast<int16_t>(steps));
        }
        c3d::StoreI16(d + 6, missing ? -1 : 0);
        d += 8;
      }
    }
    const float* a = take.analog.samples.data() + f * A;
    for (int k = 0; k < A; ++k) {
      if (plan.float_storage) {
        c3d::StoreF32(d, a[k]);
        d += 4;
      } else {
        const float step = plan.analog_scale[static_cast<size_t>(k % plan.channels)];
        const float v = std::isfinite(a[k]) ? std::nearbyint(a[k] / step) : 0.0f;
        c3d::StoreI16(d, static_cast<int16_t>(std::clamp(v, -32768.0f, 32767.0f)));
        d += 2;
      }
    }
  }
}

}  // namespace

Status C3dWriteOptions::Check() const {
  if (!(int_scale >= 0) || !std::isfinite(int_scale)) {
    return Status::Error("C3dWriteOptions.int_scale must be a finite number >= 0, got " +
                         std::to_string(int_scale));
  }
  return Status::Ok();
}

Status WriteC3d(std::ostream& out,
                const Take& take,
                const C3dWriteOptions& options,
                const std::string& name) {
  EFASE_RETURN_IF_ERROR(options.Check());
  EFASE_RETURN_IF_ERROR(CheckShape(take).WithContext(name));
  EFASE_RETURN_IF_ERROR(CheckStrings(take.layout.names, "marker label", true).WithContext(name));
  EFASE_RETURN_IF_ERROR(CheckStrings(take.analog.labels, "analog label", true).WithContext(name));
  EFASE_RETURN_IF_ERROR(CheckStrings(take.analog.units, "analog unit", false).WithContext(name));
  EFASE_RETURN_IF_ERROR(CheckStrings({take.units}, "unit", false).WithContext(name));
  EFASE_RETURN_IF_ERROR(CheckFits(take).WithContext(name));
  Plan plan;
  EFASE_RETURN_IF_ERROR(MakePlan(take, options, plan).WithContext(name));
  // DATA_START depends on the parameter section's size, which does not depend on its value.
  std::vector<uint8_t> section = SerializeC3dParameters(MakeParameters(take, plan, 0));
  const int64_t data_start_block = 2 + static_cast<int64_t>(section.size() / kBlock);
  if (section.size() / kBlock > 255) {
    return Status::Error(name + ": the parameters (labels, tags) need " +
                         std::to_string(section.size() / kBlock) +
                         " blocks; a C3D parameter section holds 255");
  }
  section = SerializeC3dParameters(MakeParameters(take, plan, data_start_block));
  uint8_t header[kBlock];
  MakeHeader(take, plan, data_start_block, header);
  out.write(reinterpret_cast<const char*>(header), kBlock);
  out.write(reinterpret_cast<const char*>(section.data()), static_cast<long>(section.size()));
  const int64_t step = std::max<int64_t>(1, (1 << 20) / std::max<size_t>(plan.frame_bytes, 1));
  std::vector<uint8_t> buffer;
  for (int64_t f = 0; f < plan.frames && plan.frame_bytes > 0; f += step) {
    const int64_t n = std::min(step, plan.frames - f);
    buffer.resize(static_cast<size_t>(n) * plan.frame_bytes);
    EncodeFrames(take, plan, f, n, buffer.data());
    out.write(reinterpret_cast<const char*>(buffer.data()), static_cast<long>(buffer.size()));
  }
  // Pad the file to whole 512-byte blocks, as the spec's block structure expects.
  const int64_t data_bytes = plan.frames * static_cast<int64_t>(plan.frame_bytes);
  const int64_t pad = (static_cast<int64_t>(kBlock) - data_bytes % kBlock) % kBlock;
  const std::vector<char> zeros(static_cast<size_t>(pad), 0);
  out.write(zeros.data(), pad);
  if (!out) return Status::Error(name + ": write failed");
  return Status::Ok();
}

Status WriteC3dFile(const std::string& path, const Take& take, const C3dWriteOptions& options) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out.is_open()) return Status::Error(path + ": cannot create file");
  EFASE_RETURN_IF_ERROR(WriteC3d(out, take, options, path));
  out.close();
  if (!out) return Status::Error(path + ": write failed (disk full?)");
  return Status::Ok();
}

}  // namespace efase::devices
