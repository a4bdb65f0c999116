#pragma once

// Bounds on the Festival processes a thread starts (speaking a text, pronouncing one for the
// aligner): a wall-time limit and a question asked while it runs ("has the client gone?"). A
// process past either is killed and its call fails with a message saying which. Set for a
// stretch of work by a ScopedFestivalLimits on the thread that does it; none by default.

#include <functional>

namespace efase::align {

struct FestivalLimits {
  double time_limit_s = 0;          // wall time for each process; 0: none
  std::function<bool()> cancelled;  // asked about every 50 ms; true stops the process
};

// The limits of the calling thread's Festival processes while it lives (nested scopes restore
// the outer one).
class ScopedFestivalLimits {
 public:
  explicit ScopedFestivalLimits(FestivalLimits limits);
  ~ScopedFestivalLimits();
  ScopedFestivalLimits(const ScopedFestivalLimits&) = delete;
  ScopedFestivalLimits& operator=(const ScopedFestivalLimits&) = delete;

 private:
  FestivalLimits previous_;
};

// The calling thread's limits now.
const FestivalLimits& CurrentFestivalLimits();

}  // namespace efase::align
