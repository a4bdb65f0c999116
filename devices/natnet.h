#pragma once

// OptiTrack NatNet packets: the UDP messages Motive (the server) and its clients exchange on the
// command port (1510) and the data port (1511, usually multicast to 239.255.42.99). Pure decode
// functions, no sockets; devices/NATNET.md says what each NatNet version carries.
//
// Every packet is a 4-byte header and a payload; all integers and floats are little-endian:
//
//   byte  size  field
//   0     2     u16 message id (MessageId)
//   2     2     u16 payload length in bytes
//   4     ...   payload
//
// The layout of a frame of data and of the model definitions depends on the NatNet version the
// server streams (its server-info packet says which); decoders take that version. Positions stay
// in metres, in Motive's streaming frame (Y-up or Z-up as set in Motive), as the server sends
// them; quaternions are (qx, qy, qz, qw).
//
// Robustness: every read is bounds-checked; a count is checked against the bytes left
// (count × the smallest size of one element) before anything is allocated for it; NatNet 4.1's
// byte counts bound and verify the sections they precede; a payload must end exactly where its
// layout ends. An error is one line naming the byte offset in the packet (header included):
// "byte 212: labelled marker count 70000 needs 1,820,000 bytes, 34 left".

#include <array>
#include <compare>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "base/status.h"

namespace efase::devices::natnet {

inline constexpr size_t kHeaderBytes = 4;
// The fixed length of the application name in server-info, connect and discovery payloads.
inline constexpr size_t kNameFieldBytes = 256;
inline constexpr uint16_t kCommandPort = 1510;
inline constexpr uint16_t kDataPort = 1511;
inline constexpr std::string_view kDefaultMulticastAddress = "239.255.42.99";

// Message ids, as NatNet numbers them.
enum class MessageId : uint16_t {
  kConnect = 0,     // client → server: hello (sender payload, or empty)
  kServerInfo = 1,  // server → client: the answer to connect and discovery
  kRequest = 2,     // client → server: a command string ("FrameRate", "TimelinePlay", ...)
  kResponse = 3,    // server → client: the answer to a request (4 bytes or a string)
  kRequestModelDef = 4,
  kModelDef = 5,
  kRequestFrameOfData = 6,
  kFrameOfData = 7,
  kMessageString = 8,
  kDisconnect = 9,
  kKeepAlive = 10,
  kDisconnectByTimeout = 11,
  kEchoRequest = 12,   // client → server: a client timestamp, for clock synchronization
  kEchoResponse = 13,  // server → client: that timestamp and the server's clock
  kDiscovery = 14,     // client → broadcast: looking for servers (sender payload)
  kUnrecognizedRequest = 100,
};

// "frame of data", "server info", ...; "unknown" for a value that is no MessageId.
std::string_view MessageName(MessageId id);

// A NatNet version, major.minor.build.revision. Compares in that order.
struct Version {
  int major = 0;
  int minor = 0;
  int build = 0;
  int revision = 0;

  friend auto operator<=>(const Version&, const Version&) = default;
  // At least major.minor (build and revision ignored).
  bool AtLeast(int at_major, int at_minor) const {
    return major > at_major || (major == at_major && minor >= at_minor);
  }
  std::string ToString() const;  // "3.0.0.0"
};

// The versions the frame and model-definition decoders take: 2.5 to every 4.x. A 4.x after 4.1 is
// read with 4.1's layout, whose byte counts verify every section.
inline constexpr Version kOldestVersion{2, 5, 0, 0};
inline constexpr Version kNewestKnownVersion{4, 1, 0, 0};

// Ok when `version` is in [2.5, 5.0); else an error naming it and the range.
Status CheckVersion(const Version& version);

// "3.0", "2.7.0.0": one to four numbers 0 to 255, a version CheckVersion accepts. The error names
// the text.
Result<Version> ParseVersion(std::string_view text);

// A validated packet header.
struct PacketHeader {
  uint16_t message_id = 0;  // may be a value that is no MessageId
  uint16_t payload_bytes = 0;
};

// The header of `packet`, whose length must be exactly kHeaderBytes + payload_bytes. Errors: fewer
// than 4 bytes, a length that disagrees with the datagram's.
Result<PacketHeader> DecodeHeader(std::span<const uint8_t> packet);

// ---- Server info (message 1) and the sender payloads of connect and discovery ----

// Where the server streams frames, from NatNet 3.0.
struct ConnectionInfo {
  uint16_t data_port = 0;
  bool multicast = false;
  std::array<uint8_t, 4> multicast_address{};  // a.b.c.d in order
};

struct ServerInfo {
  std::string app_name;  // up to the first NUL of the 256-byte field ("Motive", "NatNetLib")
  Version app_version;
  Version natnet_version;  // the version frames and model definitions are laid out for
  // From NatNet 3.0 (nullopt when the packet ends after the versions): the rate of the clock
  // the high-resolution frame timestamps count, Hz, and where frames are sent.
  std::optional<uint64_t> clock_frequency_hz;
  std::optional<ConnectionInfo> connection;
};

// A connect or discovery payload: the client's name and versions. Empty when the client sent
// none (a bare connect); `options` keeps any bytes after the 264-byte sender (NatNet 4's
// connection options), undecoded.
struct SenderMessage {
  std::optional<ServerInfo> sender;  // only app_name and the versions are set
  std::vector<uint8_t> options;
};

// ---- Model definitions (message 5) ----

struct MarkerSetDescription {
  std::string name;
  std::vector<std::string> marker_names;
};

// A marker of a rigid body's definition (NatNet 3.0 and later).
struct RigidBodyMarkerDescription {
  std::array<float, 3> offset_m{};  // from the rigid body's origin, m
  int32_t active_label = 0;         // required active marker label; 0 = passive
  std::string name;                 // NatNet 4.0 and later; empty before
};

struct RigidBodyDescription {
  std::string name;
  int32_t id = 0;                   // the streaming id frames use
  int32_t parent_id = 0;            // -1 = none (a skeleton's bones name their parent bone)
  std::array<float, 3> offset_m{};  // from the parent, m
  std::vector<RigidBodyMarkerDescription> markers;  // NatNet 3.0 and later
};

struct SkeletonDescription {
  std::string name;
  int32_t id = 0;
  std::vector<RigidBodyDescription> bones;
};

// A force plate (NatNet 3.0 and later).
struct ForcePlateDescription {
  int32_t id = 0;
  std::string serial_number;
  float width = 0, length = 0;           // in the plate's units, as sent
  std::array<float, 3> origin{};         // as sent
  std::array<float, 144> calibration{};  // 12 × 12, row-major
  std::array<float, 12> corners{};       // 4 corners × (x, y, z)
  int32_t plate_type = 0;
  int32_t channel_data_type = 0;
  std::vector<std::string> channel_names;
};

// A peripheral device, e.g. an analog input board (NatNet 3.0 and later).
struct DeviceDescription {
  int32_t id = 0;
  std::string name;
  std::string serial_number;
  int32_t device_type = 0;
  int32_t channel_data_type = 0;
  std::vector<std::string> channel_names;
};

// A camera (NatNet 4.0 and later).
struct CameraDescription {
  std::string name;
  std::array<float, 3> position_m{};
  std::array<float, 4> orientation{0, 0, 0, 1};  // qx, qy, qz, qw
};

// A marker of an asset (NatNet 4.1 and later).
struct AssetMarkerDescription {
  std::string name;
  int32_t id = 0;
  std::array<float, 3> position_m{};
  float size_m = 0;
  int16_t params = 0;
};

// A trained marker set or other asset (NatNet 4.1 and later).
struct AssetDescription {
  std::string name;
  int32_t type = 0;
  int32_t id = 0;
  std::vector<RigidBodyDescription> rigid_bodies;
  std::vector<AssetMarkerDescription> markers;
};

// Every definition of the message, grouped by kind (the message's own order is not kept).
struct ModelDefinitions {
  std::vector<MarkerSetDescription> marker_sets;
  std::vector<RigidBodyDescription> rigid_bodies;
  std::vector<SkeletonDescription> skeletons;
  std::vector<ForcePlateDescription> force_plates;
  std::vector<DeviceDescription> devices;
  std::vector<CameraDescription> cameras;
  std::vector<AssetDescription> assets;
};

// ---- Frame of data (message 7) ----

struct MarkerSetData {
  std::string name;
  std::vector<std::array<float, 3>> positions_m;
};

// A marker of a rigid body as frames before NatNet 3.0 carry them.
struct RigidBodyMarkerData {
  std::array<float, 3> position_m{};
  int32_t id = 0;
  float size_m = 0;
};

struct RigidBodyData {
  int32_t id = 0;
  std::array<float, 3> position_m{};
  std::array<float, 4> orientation{0, 0, 0, 1};  // qx, qy, qz, qw
  std::vector<RigidBodyMarkerData> markers;      // before NatNet 3.0 only
  float mean_error_m = 0;                        // mean marker error, m
  std::optional<int16_t> params;                 // NatNet 2.6 and later
  // Bit 0 of params: tracked in this frame. True when the version sends no params.
  bool tracking_valid = true;
};

struct SkeletonData {
  int32_t id = 0;
  std::vector<RigidBodyData> bones;  // bone ids are skeleton id << 16 | bone id
};

// A marker with its label, its id model id << 16 | marker id (model 0: not part of a model).
struct LabeledMarker {
  uint32_t id = 0;
  std::array<float, 3> position_m{};
  float size_m = 0;
  std::optional<int16_t> params;  // NatNet 2.6 and later
  // From params: bits 0 to 2 (NatNet 2.6 and later), 3 to 5 (NatNet 3.0 and later); false when
  // the version does not send the bit.
  bool occluded = false;
  bool point_cloud_solved = false;
  bool model_solved = false;
  bool has_model = false;
  bool unlabeled = false;
  bool active = false;
  std::optional<float> residual_m;  // NatNet 3.0 and later, m

  uint16_t model_id() const { return static_cast<uint16_t>(id >> 16); }
  uint16_t marker_id() const { return static_cast<uint16_t>(id & 0xFFFF); }
};

// A trained-markerset asset in a frame (NatNet 4.1 and later).
struct AssetData {
  int32_t id = 0;
  std::vector<RigidBodyData> rigid_bodies;  // no markers; params always present
  std::vector<LabeledMarker> markers;       // params and residual always present
};

// A force plate's or a device's samples in one mocap frame: per channel, the analog frames.
struct AnalogData {
  int32_t id = 0;
  std::vector<std::vector<float>> channels;
};

// The high-resolution timestamps of NatNet 3.0: ticks of the server's clock, whose rate the
// server info gives.
struct HighResolutionTimestamps {
  uint64_t mid_exposure = 0;   // middle of the cameras' exposure
  uint64_t data_received = 0;  // camera data received by Motive
  uint64_t transmit = 0;       // frame sent
};

// NatNet 4's precision timestamp (PTP or the like, when the system has one).
struct PrecisionTimestamp {
  uint32_t seconds = 0;
  uint32_t fraction = 0;  // the fractional part, as the server sends it
};

struct FrameOfData {
  int32_t frame_number = 0;
  std::vector<MarkerSetData> marker_sets;
  std::vector<std::array<float, 3>> other_markers_m;  // unlabelled / "other" markers, m
  std::vector<RigidBodyData> rigid_bodies;
  std::vector<SkeletonData> skeletons;
  std::vector<AssetData> assets;  // NatNet 4.1 and later
  std::vector<LabeledMarker> labeled_markers;
  std::vector<AnalogData> force_plates;  // NatNet 2.9 and later
  std::vector<AnalogData> devices;       // NatNet 2.11 and later
  // Before NatNet 3.0 only: the "latency" float as the server sent it (Motive 1.5 to 1.7 send
  // their frame time in seconds there).
  std::optional<float> latency;
  uint32_t timecode = 0;  // SMPTE: hours << 24 | minutes << 16 | seconds << 8 | frames
  uint32_t timecode_subframe = 0;
  // Seconds since Motive started: a float in NatNet 2.6, a double from 2.7; none before 2.6.
  std::optional<double> timestamp_s;
  std::optional<HighResolutionTimestamps> high_resolution;  // NatNet 3.0 and later
  std::optional<PrecisionTimestamp> precision;              // NatNet 4, when the server sends it
  std::optional<int16_t> params;                            // NatNet 2.6 and later
  bool recording = false;                                   // params bit 0
  bool tracked_models_changed = false;  // params bit 1: ask for the model definitions again
};

// "hh:mm:ss:ff.s", as the vendor's sample client prints timecodes.
std::string FormatTimecode(uint32_t timecode, uint32_t subframe);

// ---- Small messages ----

// A request, response or message string: the payload, and its text up to the first NUL (the
// whole payload when it has none). A response of 4 bytes is a number (an int or a float,
// depending on the request).
struct TextMessage {
  std::string text;
  std::vector<uint8_t> payload;
};

struct EchoRequest {
  uint64_t client_timestamp = 0;
};

struct EchoResponse {
  uint64_t client_timestamp = 0;  // the request's, echoed
  uint64_t server_timestamp = 0;  // server clock ticks when the request arrived
};

// A message without a payload of its own (keep-alive, disconnect, the requests for model
// definitions and frames, unrecognized request): its bytes, undecoded.
struct OtherMessage {
  std::vector<uint8_t> payload;
};

using Message = std::variant<OtherMessage,
                             SenderMessage,
                             ServerInfo,
                             TextMessage,
                             ModelDefinitions,
                             FrameOfData,
                             EchoRequest,
                             EchoResponse>;

struct Packet {
  MessageId id = MessageId::kConnect;
  Message message;
};

// Decodes one datagram. `version` is the NatNet version the server reported (its server info's
// natnet_version); it lays out frames and model definitions, while a server-info packet carries
// its own. Errors: a bad header, an unknown message id, a version CheckVersion refuses (for frames
// and model definitions), and every layout violation, each naming its byte offset.
Result<Packet> DecodePacket(std::span<const uint8_t> packet, const Version& version);

// The decoders DecodePacket dispatches to; each takes the whole packet (header included) of its
// message id and checks that id.
Result<ServerInfo> DecodeServerInfo(std::span<const uint8_t> packet);
Result<ModelDefinitions> DecodeModelDefinitions(std::span<const uint8_t> packet,
                                                const Version& version);
Result<FrameOfData> DecodeFrameOfData(std::span<const uint8_t> packet, const Version& version);

// ---- Encoders for what a client sends ----

// Header and payload. EFASE_CHECK: the payload fits a u16 length.
std::vector<uint8_t> EncodePacket(MessageId id, std::span<const uint8_t> payload);
// A connect (or, with kDiscovery, a discovery) packet naming the client: name in a 256-byte
// field (cut to 255 bytes), then app and NatNet versions.
std::vector<uint8_t> EncodeSender(MessageId id,
                                  std::string_view app_name,
                                  const Version& app_version,
                                  const Version& natnet_version);
// A request: the command text and its NUL.
std::vector<uint8_t> EncodeRequest(std::string_view command);
std::vector<uint8_t> EncodeEchoRequest(uint64_t client_timestamp);

}  // namespace efase::devices::natnet
