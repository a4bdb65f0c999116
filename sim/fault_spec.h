#pragma once

#include <string>
#include <string_view>

#include "base/status.h"

namespace efase::sim {

// Faults the server injects. Written as a spec string, a comma-separated list of
// NAME:VALUE[@PERIOD] tokens, each name at most once, spaces around tokens ignored:
//
//   drop:P        close every client connection every P seconds (clients must reconnect; the
//                 frames sent while one is away are lost to it)
//   stall:D[@P]   every P seconds (default 10) send nothing for D seconds, connections open;
//                 the frames due meanwhile are skipped, so the index jumps (a stalled stage)
//   jitter:J      send each frame up to J milliseconds (uniform) after its deadline; deadlines
//                 stay on the absolute schedule, so jitter never accumulates into drift
//   burst:D[@P]   every P seconds (default 10) hold frames back for D seconds, then send them
//                 all at once: late, not lost (a congested network)
//   missing:F     each marker of each frame is missing (NaN) with probability F, 0 to 1
//
// "" and "none" mean no faults. Example: "drop:5,stall:2@10,jitter:3,burst:0.5@3,missing:0.05".
// Periodic faults first happen at P seconds into the stream (P, 2P, ...) on the stream's own
// schedule (frame index / rate), so a run is repeatable; jitter and missing markers are drawn
// from the seed (StreamServerOptions::seed) and the frame index, so the same seed gives the
// same faults on the same frames.
struct FaultSpec {
  double drop_period_s = 0;  // 0: no drops
  double stall_s = 0;        // 0: no stalls
  double stall_period_s = 10;
  double jitter_ms = 0;  // 0: no jitter; at most 1000
  double burst_s = 0;    // 0: no bursts; at most 10
  double burst_period_s = 10;
  double missing_fraction = 0;  // 0 to 1

  bool empty() const;
  // Names the first field out of range (durations must be shorter than their period).
  Status Check() const;
};

// Parses a fault spec (grammar above). The error quotes the bad token and says what was
// expected: `bad fault spec "stall:x": "x" is not a number of seconds`.
Result<FaultSpec> ParseFaultSpec(std::string_view spec);

// The spec string of `faults` ("none" when empty); ParseFaultSpec reads it back.
std::string FormatFaultSpec(const FaultSpec& faults);

// A number as short text for messages and specs ("%g": 0.5, 10, 1e+06).
std::string Number(double v);

}  // namespace efase::sim
