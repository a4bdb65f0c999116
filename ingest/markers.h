#pragma once

// Marker selection: the markers the database is built from. Markers missing too often (eyelids,
// inner lips: occluded, swapped) are dropped; the kept set is one layout for the whole database.

#include <cstdint>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"

namespace efase::ingest {

struct MarkerSelectionOptions {
  // A marker occluded more often than this (gaps per second of capture) is dropped: the count
  // of occlusions tells a marker the cameras often lose from one that was hidden once for long.
  double max_gaps_per_s = 0.1;
  // A marker missing from more than this fraction of all frames is dropped too.
  double max_missing_fraction = 0.05;
  // Markers kept whatever their counts (for instance the head model's rigid ones).
  std::vector<std::string> always_keep;

  Status Check() const;
};

struct MarkerStats {
  std::string name;
  double missing_fraction = 0;
  double gaps_per_s = 0;
  bool kept = false;
};

struct MarkerSelection {
  devices::MarkerLayout layout;      // the kept markers, in the first take's order
  std::vector<MarkerStats> markers;  // every marker of the first take's layout
};

// Counts, take by take, how often each marker of the first take's layout is missing (a marker
// absent from a take counts as missing in all its frames).
class MarkerCounter {
 public:
  void Add(const devices::Take& take);
  // Chooses the layout. Errors: nothing counted, no frames, nothing kept.
  Result<MarkerSelection> Select(const MarkerSelectionOptions& options) const;

 private:
  devices::MarkerLayout layout_;
  std::vector<int64_t> missing_, gaps_;
  int64_t frames_ = 0;
  double seconds_ = 0;
};

// MarkerCounter over `takes`.
Result<MarkerSelection> SelectMarkers(const std::vector<const devices::Take*>& takes,
                                      const MarkerSelectionOptions& options);

// Where each marker of `layout` is in `take` (by name). The error names the first marker of the
// layout the take lacks.
Result<std::vector<int>> MapLayout(const devices::MarkerLayout& layout, const devices::Take& take);

}  // namespace efase::ingest
