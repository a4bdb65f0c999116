#pragma once

// A live source of marker frames: a file replayed in real time, efase's own network stream (the
// wire format is in devices/marker_stream.h and devices/STREAM.md), OptiTrack Motive's NatNet
// stream (devices/natnet.h, devices/NATNET.md), or a packet capture of a NatNet stream played
// back at its recorded times.
//
// How to add a kind of source:
//   1. Add a value to MarkerSourceKind and its name to MarkerSourceKindName.
//   2. Add the options it needs to MarkerSourceOptions, with units and defaults, and their
//      constraints to MarkerSourceOptions::Check.
//   3. Write the concrete class in its own .cc, behind a factory declared in `internal` below.
//   4. Call the factory from CreateMarkerSource's switch, and test it like the others.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "devices/take.h"

namespace efase::devices {

// One frame from a source.
struct StreamFrame {
  // The sender's frame counter: consecutive frames differ by 1, a jump of k means k - 1 frames
  // were lost (or dropped because the consumer fell behind); a decrease means the sender
  // restarted. A file source counts from 0 at its first frame and keeps counting when it loops.
  int64_t index = 0;
  double time_s = 0;      // sender's clock, seconds (file source: index / rate)
  double received_s = 0;  // when the frame arrived: steady clock (CLOCK_MONOTONIC), seconds
  FloatBuffer xyz;        // markers × 3, mm, capture volume's frame, NaN = missing
};

// What a source has been doing, for a status line or a test.
struct SourceStatus {
  bool connected = false;         // a connection is up (file source: playing, not ended)
  bool ended = false;             // a file source without `loop` has delivered its last frame
  int64_t frames_received = 0;    // frames that arrived from the sender
  int64_t frames_lost = 0;        // sender indices that never arrived (gaps in the index)
  int64_t frames_overflowed = 0;  // arrived, then dropped because the consumer fell behind
  int64_t connections = 0;        // connections established (TCP), including the first
  int64_t reconnects = 0;         // connections after the first
  double nominal_rate_hz = 0;     // the sender's announced rate (the take's rate for a file)
  double rate_hz = 0;             // measured arrival rate over the last second, Hz
  std::string last_error;         // the latest connection or decoding problem; empty if none
  // What is streaming: "efase 2" (efase's own stream and its version), "NatNet 3.0.0.0", "file";
  // the sending application when it says ("Motive 2.1.0.0"), and its models, one line each
  // ("RigidBody (rigid body 2, 5 markers)"); empty until known.
  std::string protocol;
  std::string server;
  std::vector<std::string> models;
  // NatNet: the round trip of the last echo request to the server (one a second), ms; 0 before
  // any answer.
  double round_trip_ms = 0;
};

// A source of frames. Next() and layout() are for one consumer thread; status() may be called
// from any thread at any time.
class MarkerSource {
 public:
  virtual ~MarkerSource() = default;

  // The markers of the frames. A file source knows it on creation; a network source from its
  // first hello, which is before Next() returns its first frame (empty until then). It does not
  // change afterwards: a sender that comes back with another layout makes Next() fail.
  virtual const MarkerLayout& layout() const = 0;

  // The next frame, waiting at most `timeout_s` seconds (<= 0 or NaN: do not wait); nullopt when
  // none came in time, also while disconnected or at the end of a file. Frames come in the order
  // they were received. Errors are permanent (the layout changed under the source): recreate it.
  virtual Result<std::optional<StreamFrame>> Next(double timeout_s) = 0;

  virtual SourceStatus status() const = 0;
};

enum class MarkerSourceKind {
  kFile,    // replays a C3D or TRC file at its rate, in real time
  kTcp,     // receives the marker stream from a server over TCP, reconnecting when it drops
  kNatNet,  // receives OptiTrack NatNet from Motive (command port, multicast or unicast data)
  kReplay,  // plays a .pcap / .pcapng capture of a NatNet stream at its recorded times
};

// "file", "tcp", "natnet", "replay".
std::string_view MarkerSourceKindName(MarkerSourceKind kind);

struct MarkerSourceOptions {
  MarkerSourceKind kind = MarkerSourceKind::kTcp;

  // kTcp: "tcp://A.B.C.D:PORT", a numeric IPv4 address ("localhost" means 127.0.0.1) and a
  // port 1 to 65535. kNatNet: "natnet://A.B.C.D[:PORT]", the server's command port (default
  // 1510).
  std::string address;
  // kNatNet: the multicast group the server sends frames to; empty: unicast (frames come to
  // the command socket). kNatNet: the local data port the group sends to.
  std::string multicast_group = "239.255.42.99";
  int data_port = 1511;
  // kNatNet, kReplay: the NatNet version to read frames with until the server says its own
  // ("3.0"); empty: wait for the server's.
  std::string natnet_version;
  // kTcp: seconds between the end of a connection (or a failed attempt) and the next attempt;
  // kNatNet: between connect requests until the server answers.
  double reconnect_interval_s = 0.2;
  // kTcp: seconds a connection attempt may take.
  double connect_timeout_s = 1.0;
  // kTcp: a connection that delivers no byte for this long is closed and reopened; kNatNet: no
  // datagram for this long is a lost connection (connect again); 0: never.
  double idle_timeout_s = 5.0;
  // Frames kept for a consumer that falls behind; beyond it the oldest are dropped (counted in
  // SourceStatus::frames_overflowed). Default 2 s at 120 Hz.
  int queue_frames = 240;

  // kFile: a .c3d or .trc file; kReplay: a .pcap or .pcapng file.
  std::string path;
  // kFile, kReplay: start again from the first frame after the last (the index keeps counting
  // for a file; a replayed capture starts its frame numbers again, a restart).
  bool loop = false;

  // Names the first field that is out of range for `kind`; fields of other kinds are ignored.
  Status Check() const;
};

// A TCP endpoint.
struct TcpEndpoint {
  std::string host;  // numeric IPv4, "127.0.0.1"
  int port = 0;      // 1 to 65535
};

// Parses "tcp://A.B.C.D:PORT" (see MarkerSourceOptions::address). The error names the address
// and what is wrong with it.
Result<TcpEndpoint> ParseTcpAddress(std::string_view address);

// The options a command line's source names: "tcp://A.B.C.D:PORT", "natnet://A.B.C.D[:PORT]",
// "replay:FILE.pcapng" (or .pcap), or a C3D / TRC file's path. Errors: a scheme it does not know,
// a bad address.
Result<MarkerSourceOptions> SourceOptionsFor(std::string_view spec);

// Parses "natnet://A.B.C.D[:PORT]"; the port defaults to 1510.
Result<TcpEndpoint> ParseNatNetAddress(std::string_view address);

// Creates the source `options` describe; checks the options first. A file source reads its file
// here (errors: unreadable, no markers, no frames, no rate); a TCP source starts connecting in
// the background and does not fail when no server is up yet.
Result<std::unique_ptr<MarkerSource>> CreateMarkerSource(const MarkerSourceOptions& options);

namespace internal {
// Seconds on the steady clock (StreamFrame::received_s's clock).
double MonotonicSeconds();

// Receive times of the last second, for SourceStatus::rate_hz. Not thread-safe.
class ArrivalCounter {
 public:
  void Add(double received_s);
  // Arrivals within one second before `now_s`.
  double PerSecond(double now_s) const;

 private:
  std::deque<double> times_;
};

// Backends of CreateMarkerSource; `options` are already checked.
Result<std::unique_ptr<MarkerSource>> CreateFileMarkerSource(const MarkerSourceOptions& options);
Result<std::unique_ptr<MarkerSource>> CreateTcpMarkerSource(const MarkerSourceOptions& options);
Result<std::unique_ptr<MarkerSource>> CreateNatNetMarkerSource(const MarkerSourceOptions& options);
Result<std::unique_ptr<MarkerSource>> CreateReplayMarkerSource(const MarkerSourceOptions& options);
}  // namespace internal

}  // namespace efase::devices
