#include "devices/natnet.h"

#include <algorithm>
#include <bit>
#include <cstdio>
#include <utility>

#include "base/text.h"

namespace efase::devices::natnet {
namespace {

// 1820000 → "1,820,000".
std::string Grouped(uint64_t n) {
  std::string digits = std::to_string(n);
  for (int at = static_cast<int>(digits.size()) - 3; at > 0; at -= 3) {
    digits.insert(static_cast<size_t>(at), ",");
  }
  return digits;
}

// What a NatNet version puts in frames and model definitions. The thresholds follow the NatNet
// SDK's direct-depacketization sample (PacketClient) of each release; Motive 1.5's frames
// (NatNet 2.5) confirm that the timestamp and the params start with 2.6.
struct Layout {
  Version version;
  bool rigid_body_markers = false;   // < 3.0: each rigid body lists its markers
  bool params = false;               // >= 2.6: rigid body, labelled marker and frame params
  bool force_plates = false;         // >= 2.9
  bool devices = false;              // >= 2.11
  bool latency = false;              // < 3.0: a float before the timecode
  size_t timestamp_bytes = 0;        // 2.6: float; >= 2.7: double; before: none
  bool high_resolution = false;      // >= 3.0: three u64 timestamps; labelled marker residual
  bool precision = false;            // >= 4.0: a precision timestamp may follow them
  bool byte_counts = false;          // >= 4.1: a byte count after every section's count
  bool assets = false;               // >= 4.1: the asset section of frames
  bool description_markers = false;  // >= 3.0: markers in rigid body descriptions
  bool marker_names = false;         // >= 4.0: and their names
};

Layout LayoutFor(const Version& v) {
  Layout l;
  l.version = v;
  l.rigid_body_markers = !v.AtLeast(3, 0);
  l.params = v.AtLeast(2, 6);
  l.force_plates = v.AtLeast(2, 9);
  l.devices = v.AtLeast(2, 11);
  l.latency = !v.AtLeast(3, 0);
  l.timestamp_bytes = v.AtLeast(2, 7) ? 8 : v.AtLeast(2, 6) ? 4 : 0;
  l.high_resolution = v.AtLeast(3, 0);
  l.precision = v.AtLeast(4, 0);
  l.byte_counts = v.AtLeast(4, 1);
  l.assets = v.AtLeast(4, 1);
  l.description_markers = v.AtLeast(3, 0);
  l.marker_names = v.AtLeast(4, 0);
  return l;
}

// Reads little-endian fields of part of a packet. `base` is the packet offset of its first byte,
// so every error names the byte it is about. The first error sticks: later reads return zeros
// and read nothing, so a decoder checks ok() where it matters (before trusting a count) and
// once at the end.
class Reader {
 public:
  Reader(std::span<const uint8_t> bytes, size_t base) : bytes_(bytes), base_(base) {}

  bool ok() const { return !error_; }
  Status status() const { return error_ ? Status::Error(*error_) : Status::Ok(); }
  size_t remaining() const { return bytes_.size() - pos_; }
  size_t position() const { return base_ + pos_; }

  void FailAt(size_t at, const std::string& message) {
    if (!error_) error_ = "byte " + std::to_string(at) + ": " + message;
  }
  void Fail(const std::string& message) { FailAt(position(), message); }
  // Keeps the first error of a reader over part of this one's bytes.
  void Absorb(const Reader& part) {
    if (part.error_ && !error_) error_ = part.error_;
  }

  bool Need(size_t n, std::string_view what) {
    if (!ok()) return false;
    if (remaining() < n) {
      Fail("truncated " + std::string(what) + ": needs " + Grouped(n) + " bytes, " +
           Grouped(remaining()) + " left");
      return false;
    }
    return true;
  }

  uint64_t Uint(size_t n, std::string_view what) {
    if (!Need(n, what)) return 0;
    uint64_t v = 0;
    for (size_t i = 0; i < n; ++i) v |= uint64_t{bytes_[pos_ + i]} << (8 * i);
    pos_ += n;
    return v;
  }
  uint8_t U8(std::string_view what) { return static_cast<uint8_t>(Uint(1, what)); }
  int16_t I16(std::string_view what) {
    return static_cast<int16_t>(static_cast<uint16_t>(Uint(2, what)));
  }
  uint16_t U16(std::string_view what) { return static_cast<uint16_t>(Uint(2, what)); }
  int32_t I32(std::string_view what) {
    return static_cast<int32_t>(static_cast<uint32_t>(Uint(4, what)));
  }
  uint32_t U32(std::string_view what) { return static_cast<uint32_t>(Uint(4, what)); }
  uint64_t U64(std::string_view what) { return Uint(8, what); }
  float F32(std::string_view what) {
    return std::bit_cast<float>(static_cast<uint32_t>(Uint(4, what)));
  }
  double F64(std::string_view what) { return std::bit_cast<double>(Uint(8, what)); }

  template <size_t N>
  std::array<float, N> Floats(std::string_view what) {
    std::array<float, N> v{};
    if (!Need(4 * N, what)) return v;
    for (float& f : v) f = F32(what);
    return v;
  }
  std::array<float, 3> Vec3(std::string_view what) { return Floats<3>(what); }

  // A NUL-terminated string; the NUL must lie within the bytes left.
  std::string CString(std::string_view what) {
    if (!Need(1, what)) return {};
    const auto begin = bytes_.begin() + static_cast<std::ptrdiff_t>(pos_);
    const auto nul = std::find(begin, bytes_.end(), uint8_t{0});
    if (nul == bytes_.end()) {
      Fail(std::string(what) + " has no terminating NUL in the " + Grouped(remaining()) +
           " bytes left");
      return {};
    }
    std::string s(begin, nul);
    pos_ += s.size() + 1;
    return s;
  }

  // A fixed field of `n` bytes holding a string up to its first NUL (all `n` bytes if none).
  std::string FixedString(size_t n, std::string_view what) {
    if (!Need(n, what)) return {};
    const auto begin = bytes_.begin() + static_cast<std::ptrdiff_t>(pos_);
    std::string s(begin, std::find(begin, begin + static_cast<std::ptrdiff_t>(n), uint8_t{0}));
    pos_ += n;
    return s;
  }

  std::vector<uint8_t> Rest() {
    std::vector<uint8_t> out(bytes_.begin() + static_cast<std::ptrdiff_t>(pos_), bytes_.end());
    pos_ = bytes_.size();
    return out;
  }

  // Ok when `count` elements of at least `min_bytes` each can fit in the bytes left; the error
  // names the count's byte `at`.
  bool CheckCount(size_t at, int64_t count, size_t min_bytes, std::string_view what) {
    if (!ok()) return false;
    if (count < 0) {
      FailAt(at, std::string(what) + " count " + std::to_string(count) + " is negative");
      return false;
    }
    const uint64_t need = static_cast<uint64_t>(count) * min_bytes;
    if (need > remaining()) {
      FailAt(at,
             std::string(what) + " count " + std::to_string(count) + " needs " + Grouped(need) +
                 " bytes, " + Grouped(remaining()) + " left");
      return false;
    }
    return true;
  }

  // An i32 count, checked as CheckCount does; 0 after an error.
  size_t Count(std::string_view what, size_t min_bytes) {
    const size_t at = position();
    const int32_t count = I32(std::string(what) + " count");
    return CheckCount(at, count, min_bytes, what) ? static_cast<size_t>(count) : 0;
  }

  // A reader over the next `n` bytes, which this one skips; the caller has checked Need(n).
  Reader Take(size_t n) {
    Reader part(bytes_.subspan(pos_, n), position());
    pos_ += n;
    return part;
  }

 private:
  std::span<const uint8_t> bytes_;
  size_t base_;
  size_t pos_ = 0;
  std::optional<std::string> error_;
};

// Runs `item(reader)` `count` times while the reader is ok.
template <typename Item>
void Repeat(Reader& r, size_t count, Item&& item) {
  for (size_t i = 0; i < count && r.ok(); ++i) item(r);
}

// A section of a frame: its count, from NatNet 4.1 its byte count, then `count` items of at least
// `min_bytes` each read by `item(reader)`. A byte count bounds the items' reader and must be
// exactly what they take.
template <typename Item>
void ReadSection(
    Reader& r, const Layout& layout, const std::string& what, size_t min_bytes, Item&& item) {
  const size_t count_at = r.position();
  const int32_t count = r.I32(what + " count");
  if (!layout.byte_counts) {
    if (r.CheckCount(count_at, count, min_bytes, what)) {
      Repeat(r, static_cast<size_t>(count), item);
    }
    return;
  }
  const size_t size_at = r.position();
  const int32_t size = r.I32(what + " byte count");
  if (!r.ok()) return;
  if (size < 0 || static_cast<size_t>(size) > r.remaining()) {
    r.FailAt(size_at,
             what + " byte count " + std::to_string(size) + ", " + Grouped(r.remaining()) +
                 " bytes left");
    return;
  }
  Reader part = r.Take(static_cast<size_t>(size));
  if (part.CheckCount(count_at, count, min_bytes, what)) {
    Repeat(part, static_cast<size_t>(count), item);
  }
  if (part.ok() && part.remaining() != 0) {
    part.FailAt(size_at,
                what + " byte count " + Grouped(static_cast<size_t>(size)) + " is " +
                    Grouped(part.remaining()) + " more than its " + std::to_string(count) +
                    " items take");
  }
  r.Absorb(part);
}

// The payload of a whole packet of message `id`.
Result<std::span<const uint8_t>> PayloadOf(std::span<const uint8_t> packet, MessageId id) {
  Result<PacketHeader> header = DecodeHeader(packet);
  if (!header.ok()) return header.status();
  if (header->message_id != static_cast<uint16_t>(id)) {
    return Status::Error(
        "byte 0: expected a " + std::string(MessageName(id)) + " packet (id " +
        std::to_string(static_cast<int>(id)) + "), found id " + std::to_string(header->message_id) +
        " (" + std::string(MessageName(static_cast<MessageId>(header->message_id))) + ")");
  }
  return packet.subspan(kHeaderBytes);
}

// The reader's status, or an error when bytes are left after the layout's end.
Status Finish(const Reader& r, const std::string& what, const Version* version) {
  EFASE_RETURN_IF_ERROR(r.status());
  if (r.remaining() == 0) return Status::Ok();
  std::string message = "byte " + std::to_string(r.position()) + ": " + Grouped(r.remaining()) +
                        " bytes after the end of the " + what;
  if (version) message += "; is " + version->ToString() + " the server's NatNet version?";
  return Status::Error(message);
}

// ---- Frame of data ----

size_t RigidBodyBytes(const Layout& l) {
  return 4 + 12 + 16 + (l.rigid_body_markers ? 4 : 0) + 4 + (l.params ? 2 : 0);
}

size_t LabeledMarkerBytes(const Layout& l) {
  return 4 + 12 + 4 + (l.params ? 2 : 0) + (l.high_resolution ? 4 : 0);
}

// Before NatNet 3.0: marker positions, then their ids, then their sizes.
void ReadRigidBodyMarkers(Reader& r, RigidBodyData& body) {
  const size_t count = r.Count("rigid body marker", 12 + 4 + 4);
  body.markers.resize(count);
  for (RigidBodyMarkerData& m : body.markers) m.position_m = r.Vec3("rigid body marker position");
  for (RigidBodyMarkerData& m : body.markers) m.id = r.I32("rigid body marker id");
  for (RigidBodyMarkerData& m : body.markers) m.size_m = r.F32("rigid body marker size");
}

RigidBodyData ReadRigidBody(Reader& r, const Layout& l) {
  RigidBodyData body;
  body.id = r.I32("rigid body id");
  body.position_m = r.Vec3("rigid body position");
  body.orientation = r.Floats<4>("rigid body orientation");
  if (l.rigid_body_markers) ReadRigidBodyMarkers(r, body);
  body.mean_error_m = r.F32("rigid body mean error");
  if (l.params) {
    body.params = r.I16("rigid body params");
    body.tracking_valid = (*body.params & 0x01) != 0;
  }
  return body;
}

SkeletonData ReadSkeleton(Reader& r, const Layout& l) {
  SkeletonData skeleton;
  skeleton.id = r.I32("skeleton id");
  const size_t bones = r.Count("skeleton bone", RigidBodyBytes(l));
  Repeat(r, bones, [&](Reader& s) { skeleton.bones.push_back(ReadRigidBody(s, l)); });
  return skeleton;
}

void SetMarkerFlags(LabeledMarker& m, bool natnet3) {
  const int16_t p = *m.params;
  m.occluded = (p & 0x01) != 0;
  m.point_cloud_solved = (p & 0x02) != 0;
  m.model_solved = (p & 0x04) != 0;
  if (natnet3) {
    m.has_model = (p & 0x08) != 0;
    m.unlabeled = (p & 0x10) != 0;
    m.active = (p & 0x20) != 0;
  }
}

// `params` and `residual`: whether the version sends them.
LabeledMarker ReadLabeledMarker(Reader& r, bool params, bool residual) {
  LabeledMarker m;
  m.id = r.U32("labelled marker id");
  m.position_m = r.Vec3("labelled marker position");
  m.size_m = r.F32("labelled marker size");
  if (params) {
    m.params = r.I16("labelled marker params");
    SetMarkerFlags(m, residual);
  }
  if (residual) m.residual_m = r.F32("labelled marker residual");
  return m;
}

// An asset of NatNet 4.1: its rigid bodies (without markers) and its markers, each with params.
AssetData ReadAsset(Reader& r) {
  const Layout asset_layout = LayoutFor(Version{4, 1, 0, 0});
  AssetData asset;
  asset.id = r.I32("asset id");
  const size_t bodies = r.Count("asset rigid body", RigidBodyBytes(asset_layout));
  Repeat(
      r, bodies, [&](Reader& s) { asset.rigid_bodies.push_back(ReadRigidBody(s, asset_layout)); });
  const size_t markers = r.Count("asset marker", LabeledMarkerBytes(asset_layout));
  Repeat(r, markers, [&](Reader& s) { asset.markers.push_back(ReadLabeledMarker(s, true, true)); });
  return asset;
}

AnalogData ReadAnalog(Reader& r, const std::string& what) {
  AnalogData data;
  data.id = r.I32(what + " id");
  const size_t channels = r.Count(what + " channel", 4);
  Repeat(r, channels, [&](Reader& s) {
    const size_t frames = s.Count(what + " channel frame", 4);
    std::vector<float>& channel = data.channels.emplace_back(frames);
    for (float& v : channel) v = s.F32(what + " sample");
  });
  return data;
}

void ReadMarkerSets(Reader& r, const Layout& l, FrameOfData& frame) {
  ReadSection(r, l, "marker set", 1 + 4, [&](Reader& s) {
    MarkerSetData& set = frame.marker_sets.emplace_back();
    set.name = s.CString("marker set name");
    const size_t markers = s.Count("marker set marker", 12);
    Repeat(s, markers, [&](Reader& t) { set.positions_m.push_back(t.Vec3("marker position")); });
  });
}

// Everything after the device section: the timing fields, the frame params and the end tag.
void ReadFrameSuffix(Reader& r, const Layout& l, FrameOfData& frame) {
  if (l.latency) frame.latency = r.F32("latency");
  frame.timecode = r.U32("timecode");
  frame.timecode_subframe = r.U32("timecode subframe");
  if (l.timestamp_bytes == 8) frame.timestamp_s = r.F64("timestamp");
  if (l.timestamp_bytes == 4) frame.timestamp_s = r.F32("timestamp");
  if (l.high_resolution) {
    HighResolutionTimestamps& t = frame.high_resolution.emplace();
    t.mid_exposure = r.U64("mid-exposure timestamp");
    t.data_received = r.U64("data-received timestamp");
    t.transmit = r.U64("transmit timestamp");
  }
  // NatNet 4 servers send the precision timestamp or not (the SDK calls it optional): it is
  // there when the bytes left are its 8 plus the params and end tag.
  const size_t tail = (l.params ? 2 : 0) + 4;
  if (l.precision && r.ok() && r.remaining() == tail + 8) {
    PrecisionTimestamp& p = frame.precision.emplace();
    p.seconds = r.U32("precision timestamp seconds");
    p.fraction = r.U32("precision timestamp fraction");
  }
  if (l.params) {
    frame.params = r.I16("frame params");
    frame.recording = (*frame.params & 0x01) != 0;
    frame.tracked_models_changed = (*frame.params & 0x02) != 0;
  }
  r.I32("end-of-data tag");
}

// ---- Model definitions ----

// The smallest rigid body description: a one-byte name, id, parent, offset and, from 3.0, a
// marker count.
size_t RigidBodyDescriptionBytes(const Layout& l) {
  return 1 + 4 + 4 + 12 + (l.description_markers ? 4 : 0);
}

MarkerSetDescription ReadMarkerSetDescription(Reader& r) {
  MarkerSetDescription d;
  d.name = r.CString("marker set name");
  const size_t markers = r.Count("marker set marker name", 1);
  Repeat(r, markers, [&](Reader& s) { d.marker_names.push_back(s.CString("marker name")); });
  return d;
}

// Markers of a rigid body description: all offsets, then all active labels, then (4.0) all names.
void ReadDescriptionMarkers(Reader& r, const Layout& l, RigidBodyDescription& d) {
  const size_t count = r.Count("rigid body marker", 12 + 4 + (l.marker_names ? 1 : 0));
  d.markers.resize(count);
  for (RigidBodyMarkerDescription& m : d.markers) m.offset_m = r.Vec3("marker offset");
  for (RigidBodyMarkerDescription& m : d.markers) m.active_label = r.I32("marker active label");
  if (!l.marker_names) return;
  for (RigidBodyMarkerDescription& m : d.markers) m.name = r.CString("marker name");
}

RigidBodyDescription ReadRigidBodyDescription(Reader& r, const Layout& l) {
  RigidBodyDescription d;
  d.name = r.CString("rigid body name");
  d.id = r.I32("rigid body id");
  d.parent_id = r.I32("rigid body parent id");
  d.offset_m = r.Vec3("rigid body offset");
  if (l.description_markers) ReadDescriptionMarkers(r, l, d);
  return d;
}

SkeletonDescription ReadSkeletonDescription(Reader& r, const Layout& l) {
  SkeletonDescription d;
  d.name = r.CString("skeleton name");
  d.id = r.I32("skeleton id");
  const size_t bones = r.Count("skeleton bone", RigidBodyDescriptionBytes(l));
  Repeat(r, bones, [&](Reader& s) { d.bones.push_back(ReadRigidBodyDescription(s, l)); });
  return d;
}

std::vector<std::string> ReadChannelNames(Reader& r) {
  std::vector<std::string> names;
  const size_t count = r.Count("channel name", 1);
  Repeat(r, count, [&](Reader& s) { names.push_back(s.CString("channel name")); });
  return names;
}

ForcePlateDescription ReadForcePlateDescription(Reader& r) {
  ForcePlateDescription d;
  d.id = r.I32("force plate id");
  d.serial_number = r.CString("force plate serial number");
  d.width = r.F32("force plate width");
  d.length = r.F32("force plate length");
  d.origin = r.Vec3("force plate origin");
  d.calibration = r.Floats<144>("force plate calibration matrix");
  d.corners = r.Floats<12>("force plate corners");
  d.plate_type = r.I32("force plate type");
  d.channel_data_type = r.I32("force plate channel data type");
  d.channel_names = ReadChannelNames(r);
  return d;
}

DeviceDescription ReadDeviceDescription(Reader& r) {
  DeviceDescription d;
  d.id = r.I32("device id");
  d.name = r.CString("device name");
  d.serial_number = r.CString("device serial number");
  d.device_type = r.I32("device type");
  d.channel_data_type = r.I32("device channel data type");
  d.channel_names = ReadChannelNames(r);
  return d;
}

CameraDescription ReadCameraDescription(Reader& r) {
  CameraDescription d;
  d.name = r.CString("camera name");
  d.position_m = r.Vec3("camera position");
  d.orientation = r.Floats<4>("camera orientation");
  return d;
}

AssetDescription ReadAssetDescription(Reader& r, const Layout& l) {
  AssetDescription d;
  d.name = r.CString("asset name");
  d.type = r.I32("asset type");
  d.id = r.I32("asset id");
  const size_t bodies = r.Count("asset rigid body", RigidBodyDescriptionBytes(l));
  Repeat(r, bodies, [&](Reader& s) { d.rigid_bodies.push_back(ReadRigidBodyDescription(s, l)); });
  const size_t markers = r.Count("asset marker", 1 + 4 + 12 + 4 + 2);
  Repeat(r, markers, [&](Reader& s) {
    AssetMarkerDescription& m = d.markers.emplace_back();
    m.name = s.CString("asset marker name");
    m.id = s.I32("asset marker id");
    m.position_m = s.Vec3("asset marker position");
    m.size_m = s.F32("asset marker size");
    m.params = s.I16("asset marker params");
  });
  return d;
}

// The kinds of definitions, their names and the NatNet version that introduced each.
struct DescriptionKind {
  const char* name;
  int major, minor;
};
constexpr DescriptionKind kDescriptionKinds[] = {{"marker set", 2, 0},
                                                 {"rigid body", 2, 0},
                                                 {"skeleton", 2, 0},
                                                 {"force plate", 3, 0},
                                                 {"device", 3, 0},
                                                 {"camera", 4, 0},
                                                 {"asset", 4, 1}};

// One definition of `type` (read at byte `type_at`) into `defs`.
void ReadDescription(
    Reader& r, const Layout& l, int32_t type, size_t type_at, ModelDefinitions& defs) {
  constexpr int32_t kKinds = static_cast<int32_t>(std::size(kDescriptionKinds));
  if (type < 0 || type >= kKinds) {
    r.FailAt(type_at,
             "unknown model definition type " + std::to_string(type) +
                 " (0 marker set, 1 rigid body, 2 skeleton, 3 force plate, 4 device, 5 camera, "
                 "6 asset)");
    return;
  }
  const DescriptionKind& kind = kDescriptionKinds[type];
  if (!l.version.AtLeast(kind.major, kind.minor)) {
    r.FailAt(type_at,
             std::string("a ") + kind.name + " definition (type " + std::to_string(type) +
                 ") needs NatNet " + std::to_string(kind.major) + "." + std::to_string(kind.minor) +
                 " or later, the stream is " + l.version.ToString());
    return;
  }
  switch (type) {
    case 0:
      defs.marker_sets.push_back(ReadMarkerSetDescription(r));
      break;
    case 1:
      defs.rigid_bodies.push_back(ReadRigidBodyDescription(r, l));
      break;
    case 2:
      defs.skeletons.push_back(ReadSkeletonDescription(r, l));
      break;
    case 3:
      defs.force_plates.push_back(ReadForcePlateDescription(r));
      break;
    case 4:
      defs.devices.push_back(ReadDeviceDescription(r));
      break;
    case 5:
      defs.cameras.push_back(ReadCameraDescription(r));
      break;
    default:
      defs.assets.push_back(ReadAssetDescription(r, l));
      break;
  }
}

// One definition: its type, from 4.1 its byte count (which bounds it and must match), its body.
void ReadDefinition(Reader& r, const Layout& l, ModelDefinitions& defs) {
  const size_t type_at = r.position();
  const int32_t type = r.I32("model definition type");
  if (!l.byte_counts) {
    ReadDescription(r, l, type, type_at, defs);
    return;
  }
  const size_t size_at = r.position();
  const int32_t size = r.I32("model definition byte count");
  if (!r.ok()) return;
  if (size < 0 || static_cast<size_t>(size) > r.remaining()) {
    r.FailAt(size_at,
             "model definition byte count " + std::to_string(size) + ", " + Grouped(r.remaining()) +
                 " bytes left");
    return;
  }
  Reader part = r.Take(static_cast<size_t>(size));
  ReadDescription(part, l, type, type_at, defs);
  if (part.ok() && part.remaining() != 0) {
    part.FailAt(size_at,
                "model definition byte count " + Grouped(static_cast<size_t>(size)) + " is " +
                    Grouped(part.remaining()) + " more than the definition takes");
  }
  r.Absorb(part);
}

// ---- Server info and small messages ----

Version ReadVersion(Reader& r, std::string_view what) {
  Version v;
  if (!r.Need(4, what)) return v;
  v.major = r.U8(what);
  v.minor = r.U8(what);
  v.build = r.U8(what);
  v.revision = r.U8(what);
  return v;
}

// The 264-byte sender record: name field, app version, NatNet version.
ServerInfo ReadSender(Reader& r) {
  ServerInfo info;
  info.app_name = r.FixedString(kNameFieldBytes, "application name");
  info.app_version = ReadVersion(r, "application version");
  info.natnet_version = ReadVersion(r, "NatNet version");
  return info;
}

Result<Message> DecodeSenderMessage(std::span<const uint8_t> payload) {
  SenderMessage message;
  if (payload.empty()) return Message(message);
  Reader r(payload, kHeaderBytes);
  message.sender = ReadSender(r);
  EFASE_RETURN_IF_ERROR(r.status());
  message.options = r.Rest();
  return Message(std::move(message));
}

TextMessage DecodeText(std::span<const uint8_t> payload) {
  TextMessage message;
  message.payload.assign(payload.begin(), payload.end());
  message.text.assign(payload.begin(), std::find(payload.begin(), payload.end(), uint8_t{0}));
  return message;
}

Result<Message> DecodeEcho(std::span<const uint8_t> payload, MessageId id) {
  Reader r(payload, kHeaderBytes);
  Message message;
  if (id == MessageId::kEchoRequest) {
    message = EchoRequest{r.U64("echo client timestamp")};
  } else {
    EchoResponse echo;
    echo.client_timestamp = r.U64("echo client timestamp");
    echo.server_timestamp = r.U64("echo server timestamp");
    message = echo;
  }
  EFASE_RETURN_IF_ERROR(Finish(r, std::string(MessageName(id)), nullptr));
  return message;
}

// Messages with a layout of their own; the rest (requests without arguments, keep-alive,
// disconnect, unrecognized request) are kept as bytes.
Result<Message> DecodeMessage(std::span<const uint8_t> packet, MessageId id, const Version& v) {
  const std::span<const uint8_t> payload = packet.subspan(kHeaderBytes);
  auto wrap = [](auto result) -> Result<Message> {
    if (!result.ok()) return result.status();
    return Message(std::move(result).value());
  };
  switch (id) {
    case MessageId::kConnect:
    case MessageId::kDiscovery:
      return DecodeSenderMessage(payload);
    case MessageId::kServerInfo:
      return wrap(DecodeServerInfo(packet));
    case MessageId::kModelDef:
      return wrap(DecodeModelDefinitions(packet, v));
    case MessageId::kFrameOfData:
      return wrap(DecodeFrameOfData(packet, v));
    case MessageId::kRequest:
    case MessageId::kResponse:
    case MessageId::kMessageString:
      return Message(DecodeText(payload));
    case MessageId::kEchoRequest:
    case MessageId::kEchoResponse:
      return DecodeEcho(payload, id);
    default:
      return Message(OtherMessage{std::vector<uint8_t>(payload.begin(), payload.end())});
  }
}

bool IsMessageId(uint16_t id) {
  return id <= static_cast<uint16_t>(MessageId::kDiscovery) ||
         id == static_cast<uint16_t>(MessageId::kUnrecognizedRequest);
}

void PutU16(std::vector<uint8_t>& out, uint16_t v) {
  out.push_back(static_cast<uint8_t>(v));
  out.push_back(static_cast<uint8_t>(v >> 8));
}

}  // namespace

std::string_view MessageName(MessageId id) {
  switch (id) {
    case MessageId::kConnect:
      return "connect";
    case MessageId::kServerInfo:
      return "server info";
    case MessageId::kRequest:
      return "request";
    case MessageId::kResponse:
      return "response";
    case MessageId::kRequestModelDef:
      return "model definitions request";
    case MessageId::kModelDef:
      return "model definitions";
    case MessageId::kRequestFrameOfData:
      return "frame request";
    case MessageId::kFrameOfData:
      return "frame of data";
    case MessageId::kMessageString:
      return "message string";
    case MessageId::kDisconnect:
      return "disconnect";
    case MessageId::kKeepAlive:
      return "keep-alive";
    case MessageId::kDisconnectByTimeout:
      return "disconnect by timeout";
    case MessageId::kEchoRequest:
      return "echo request";
    case MessageId::kEchoResponse:
      return "echo response";
    case MessageId::kDiscovery:
      return "discovery";
    case MessageId::kUnrecognizedRequest:
      return "unrecognized request";
  }
  return "unknown";
}

std::string Version::ToString() const {
  return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(build) + "." +
         std::to_string(revision);
}

Status CheckVersion(const Version& version) {
  if (version < kOldestVersion || version.major >= 5) {
    return Status::Error("NatNet " + version.ToString() +
                         " is not a version this decoder knows (2.5 to 4.x); its layout is not "
                         "guessed");
  }
  return Status::Ok();
}

Result<PacketHeader> DecodeHeader(std::span<const uint8_t> packet) {
  if (packet.size() < kHeaderBytes) {
    return Status::Error("byte 0: truncated header: needs 4 bytes, " +
                         std::to_string(packet.size()) + " given");
  }
  PacketHeader h;
  h.message_id = static_cast<uint16_t>(packet[0] | packet[1] << 8);
  h.payload_bytes = static_cast<uint16_t>(packet[2] | packet[3] << 8);
  if (packet.size() != kHeaderBytes + h.payload_bytes) {
    return Status::Error("byte 2: header says " + Grouped(h.payload_bytes) +
                         " payload bytes, the datagram has " +
                         Grouped(packet.size() - kHeaderBytes));
  }
  return h;
}

std::string FormatTimecode(uint32_t timecode, uint32_t subframe) {
  char text[48];
  std::snprintf(text,
                sizeof text,
                "%02u:%02u:%02u:%02u.%u",
                timecode >> 24 & 0xFF,
                timecode >> 16 & 0xFF,
                timecode >> 8 & 0xFF,
                timecode & 0xFF,
                subframe);
  return text;
}

Result<ServerInfo> DecodeServerInfo(std::span<const uint8_t> packet) {
  Result<std::span<const uint8_t>> payload = PayloadOf(packet, MessageId::kServerInfo);
  if (!payload.ok()) return payload.status();
  Reader r(*payload, kHeaderBytes);
  ServerInfo info = ReadSender(r);
  // NatNet 3.0 added the clock rate and the connection; a server may still end after the
  // versions (the 1.x answers do).
  if (r.ok() && info.natnet_version.major >= 3 && r.remaining() > 0) {
    info.clock_frequency_hz = r.U64("high-resolution clock frequency");
    ConnectionInfo& c = info.connection.emplace();
    c.data_port = r.U16("data port");
    c.multicast = r.U8("multicast flag") != 0;
    for (uint8_t& b : c.multicast_address) b = r.U8("multicast address");
  }
  EFASE_RETURN_IF_ERROR(Finish(r, "server info", nullptr));
  return info;
}

Result<ModelDefinitions> DecodeModelDefinitions(std::span<const uint8_t> packet,
                                                const Version& version) {
  EFASE_RETURN_IF_ERROR(CheckVersion(version));
  Result<std::span<const uint8_t>> payload = PayloadOf(packet, MessageId::kModelDef);
  if (!payload.ok()) return payload.status();
  const Layout layout = LayoutFor(version);
  Reader r(*payload, kHeaderBytes);
  ModelDefinitions defs;
  // The smallest definition: its type, a byte count (4.1), a marker set of an empty name and no
  // markers.
  const size_t count = r.Count("model definition", 4 + (layout.byte_counts ? 4 : 0) + 1 + 4);
  Repeat(r, count, [&](Reader& s) { ReadDefinition(s, layout, defs); });
  EFASE_RETURN_IF_ERROR(Finish(r, "model definitions", &version));
  return defs;
}

Result<FrameOfData> DecodeFrameOfData(std::span<const uint8_t> packet, const Version& version) {
  EFASE_RETURN_IF_ERROR(CheckVersion(version));
  Result<std::span<const uint8_t>> payload = PayloadOf(packet, MessageId::kFrameOfData);
  if (!payload.ok()) return payload.status();
  const Layout l = LayoutFor(version);
  Reader r(*payload, kHeaderBytes);
  FrameOfData f;
  f.frame_number = r.I32("frame number");
  ReadMarkerSets(r, l, f);
  ReadSection(r, l, "other marker", 12, [&](Reader& s) {
    f.other_markers_m.push_back(s.Vec3("other marker position"));
  });
  ReadSection(r, l, "rigid body", RigidBodyBytes(l), [&](Reader& s) {
    f.rigid_bodies.push_back(ReadRigidBody(s, l));
  });
  ReadSection(r, l, "skeleton", 8, [&](Reader& s) { f.skeletons.push_back(ReadSkeleton(s, l)); });
  if (l.assets) {
    ReadSection(r, l, "asset", 12, [&](Reader& s) { f.assets.push_back(ReadAsset(s)); });
  }
  ReadSection(r, l, "labelled marker", LabeledMarkerBytes(l), [&](Reader& s) {
    f.labeled_markers.push_back(ReadLabeledMarker(s, l.params, l.high_resolution));
  });
  if (l.force_plates) {
    ReadSection(r, l, "force plate", 8, [&](Reader& s) {
      f.force_plates.push_back(ReadAnalog(s, "force plate"));
    });
  }
  if (l.devices) {
    ReadSection(
        r, l, "device", 8, [&](Reader& s) { f.devices.push_back(ReadAnalog(s, "device")); });
  }
  ReadFrameSuffix(r, l, f);
  EFASE_RETURN_IF_ERROR(Finish(r, "frame of data", &version));
  return f;
}

Result<Version> ParseVersion(std::string_view text) {
  Version v;
  int* fields[] = {&v.major, &v.minor, &v.build, &v.revision};
  const std::vector<std::string_view> parts = SplitFields(text, '.');
  for (size_t i = 0; i < parts.size(); ++i) {
    const std::optional<long long> n = ParseInt(parts[i]);
    if (i >= 4 || !n || *n < 0 || *n > 255) {
      return Status::Error("NatNet version '" + Printable(text) + "': expected X.Y, e.g. 3.0");
    }
    *fields[i] = static_cast<int>(*n);
  }
  EFASE_RETURN_IF_ERROR(CheckVersion(v));
  return v;
}

Result<Packet> DecodePacket(std::span<const uint8_t> packet, const Version& version) {
  Result<PacketHeader> header = DecodeHeader(packet);
  if (!header.ok()) return header.status();
  if (!IsMessageId(header->message_id)) {
    return Status::Error("byte 0: unknown message id " + std::to_string(header->message_id));
  }
  const MessageId id = static_cast<MessageId>(header->message_id);
  Result<Message> message = DecodeMessage(packet, id, version);
  if (!message.ok()) return message.status();
  return Packet{id, std::move(message).value()};
}

std::vector<uint8_t> EncodePacket(MessageId id, std::span<const uint8_t> payload) {
  EFASE_CHECK(payload.size() <= 0xFFFF) << "a NatNet payload of " << payload.size() << " bytes";
  std::vector<uint8_t> out;
  out.reserve(kHeaderBytes + payload.size());
  PutU16(out, static_cast<uint16_t>(id));
  PutU16(out, static_cast<uint16_t>(payload.size()));
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

std::vector<uint8_t> EncodeSender(MessageId id,
                                  std::string_view app_name,
                                  const Version& app_version,
                                  const Version& natnet_version) {
  std::vector<uint8_t> payload(kNameFieldBytes + 8, 0);
  const size_t name_bytes = std::min(app_name.size(), kNameFieldBytes - 1);
  std::copy_n(app_name.begin(), name_bytes, payload.begin());
  size_t at = kNameFieldBytes;
  for (const Version* v : {&app_version, &natnet_version}) {
    for (int part : {v->major, v->minor, v->build, v->revision}) {
      payload[at++] = static_cast<uint8_t>(part);
    }
  }
  return EncodePacket(id, payload);
}

std::vector<uint8_t> EncodeRequest(std::string_view command) {
  std::vector<uint8_t> payload(command.begin(), command.end());
  payload.push_back(0);
  return EncodePacket(MessageId::kRequest, payload);
}

std::vector<uint8_t> EncodeEchoRequest(uint64_t client_timestamp) {
  std::vector<uint8_t> payload(8);
  for (int i = 0; i < 8; ++i) payload[i] = static_cast<uint8_t>(client_timestamp >> (8 * i));
  return EncodePacket(MessageId::kEchoRequest, payload);
}

}  // namespace efase::devices::natnet
