#pragma once

// A simulated capture stage's live output: a server that sends a take's frames over TCP in real
// time, in a loop, to any number of clients, in the efase marker stream format
// (devices/marker_stream.h, devices/STREAM.md), with faults injected on purpose so that
// receivers can be tested against what a real stage and network do.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "base/status.h"
#include "devices/take.h"
#include "sim/fault_spec.h"

namespace efase::sim {

struct StreamServerOptions {
  std::string bind_address = "127.0.0.1";  // numeric IPv4 address to listen on
  int port = 0;                            // 0: pick a free port (StreamServer::port() tells)
  FaultSpec faults;
  uint64_t seed = 1;     // draws of jitter and missing markers
  int max_clients = 16;  // more are accepted and closed at once
  // A client whose unsent bytes pass this (it does not read) is disconnected.
  size_t max_pending_bytes = size_t{4} << 20;

  Status Check() const;
};

// What the server has done so far.
struct StreamServerStats {
  int64_t frames_sent = 0;           // frames sent (once per frame, whatever the client count)
  int64_t frames_stalled = 0;        // frames skipped by stalls
  int64_t frames_held = 0;           // frames delayed by bursts (sent later)
  int64_t frames_behind = 0;         // frames skipped because the server fell > 0.5 s behind
  int64_t bytes_sent = 0;            // bytes written to all clients
  int64_t clients_accepted = 0;      // connections accepted and served
  int64_t clients_rejected = 0;      // closed at once: max_clients reached
  int clients_connected = 0;         // connections open now
  int64_t drops = 0;                 // drop faults that fired
  int64_t connections_dropped = 0;   // connections those closed
  int64_t slow_clients_dropped = 0;  // clients closed for not reading (max_pending_bytes)
  int64_t stalls = 0;                // stall faults that fired
  int64_t bursts = 0;                // burst faults that fired
  int64_t samples_missing = 0;       // marker samples made missing by the missing fault
};

// One line for a log: "7200 frames sent (60.0 s), 2 clients (1 connected), faults: ...".
std::string FormatStats(const StreamServerStats& stats, double rate_hz);

// A running server. Start() binds and listens before it returns (so port() is known and a port
// in use is an error), then a thread sends frame i of the stream, take frame i mod frames, at
// start + i / rate (absolute deadlines on CLOCK_MONOTONIC). Each client gets the hello when it
// connects, then every frame from then on. Coordinates are sent in millimetres.
// All methods are thread-safe.
class StreamServer {
 public:
  // Errors: bad options, a take with no markers, no frames or no rate, a layout the stream
  // cannot carry (devices::EncodeHello), an unknown unit, an address that cannot be bound.
  static Result<std::unique_ptr<StreamServer>> Start(const StreamServerOptions& options,
                                                     const devices::Take& take);
  ~StreamServer();  // Stop()
  StreamServer(const StreamServer&) = delete;
  StreamServer& operator=(const StreamServer&) = delete;

  int port() const;
  // When frame 0 was scheduled, CLOCK_MONOTONIC seconds (frame i: start_s() + i / rate); 0
  // until the sending thread has begun. What a simulated camera filming the stage needs.
  double start_s() const;
  // Stops sending and closes every connection; idempotent. Returns within about one frame
  // period (plus the jitter fault's delay, at most 1 s).
  void Stop();
  // Whether the sending thread is still running (false after Stop() or a failure).
  bool running() const;
  StreamServerStats stats() const;
  // Ok, or why the sending thread ended on its own (an internal failure).
  Status status() const;

 private:
  struct State;
  explicit StreamServer(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// Serves `take` until `stop` becomes true (checked every 50 ms; a signal handler may set it),
// for the `efase sim stream` command. `on_listening(port)` is called once the socket listens.
// Returns Start()'s error, or the thread's.
Status RunStreamServer(const StreamServerOptions& options,
                       const devices::Take& take,
                       const std::atomic<bool>& stop,
                       const std::function<void(int port)>& on_listening = {});

}  // namespace efase::sim
