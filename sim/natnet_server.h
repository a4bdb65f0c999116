#pragma once

// A stand-in for Motive on the command port: a UDP server that answers a NatNet client with
// packets recorded from the real Motive (a packet capture's server info and model definitions)
// and streams the capture's frames of data to it at their recorded pace, unicast. It speaks no
// layout of its own: every byte it sends came from the capture (but for the answer to an echo
// request, which must carry the client's timestamp back), so a receiver tested against it is
// tested against the vendor's packets. Tests can drop frames, stop and start it again (a
// restarted server: the frames start over) and swap the model definitions mid-session.

#include <cstdint>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "base/status.h"

namespace efase::sim {

struct NatNetServerOptions {
  std::string capture;  // a .pcap / .pcapng of a NatNet session (server info, models, frames)
  int port = 0;         // the command port; 0: pick a free one (NatNetServer::port())
  bool loop = true;     // stream the frames again after the last (their numbers start over)
  double speed = 1;     // 2: frames twice as fast as recorded (a 120 Hz capture at 240 Hz)
  // Frames (by their place among the capture's frames, from 0) that are never sent.
  std::set<int64_t> skip_frames;
};

class NatNetServer {
 public:
  // Reads the capture and starts serving. Errors: the capture unreadable, lacking a server info,
  // model definitions or frames; the port not free.
  static Result<std::unique_ptr<NatNetServer>> Start(const NatNetServerOptions& options);
  ~NatNetServer();
  NatNetServer(const NatNetServer&) = delete;
  NatNetServer& operator=(const NatNetServer&) = delete;

  int port() const;
  // Sends `packet` (a whole NatNet model-definitions packet) from now on, and tells the client
  // its models changed (the next frames carry the flag) — as Motive does when an asset changes.
  void ReplaceDefinitions(std::vector<uint8_t> packet);
  // The model-definitions packet it answers with (the capture's, until replaced).
  std::vector<uint8_t> definitions() const;
  // Frames sent so far (from a port of their own, as Motive's come from its data port), connect
  // requests answered, keep-alives received.
  int64_t frames_sent() const;
  int64_t connects() const;
  int64_t keep_alives() const;

  struct State;

 private:
  explicit NatNetServer(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace efase::sim
