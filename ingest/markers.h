#pragma once

// Marker selection: the markers the database is built from. Markers missing too often (eyelids,
// inner lips: occluded, swapped) are dropped; the kept set is one layout for the whole database.

#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"

namespace efase::ingest {

struct MarkerSelectionOptions {
  // A marker missing from more than this fraction of all frames is dropped.
  double max_missing_fraction = 0.02;
  // Markers kept whatever their missing fraction (for instance the head model's rigid ones).
  std::vector<std::string> always_keep;

  Status Check() const;
};

struct MarkerStats {
  std::string name;
  double missing_fraction = 0;
  bool kept = false;
};

struct MarkerSelection {
  devices::MarkerLayout layout;      // the kept markers, in the first take's order
  std::vector<MarkerStats> markers;  // every marker of the first take's layout
};

// Chooses the database layout from takes (markers matched by name; a marker absent from a take
// counts as missing in all its frames). Errors: no takes, no frames, nothing kept.
Result<MarkerSelection> SelectMarkers(const std::vector<const devices::Take*>& takes,
                                      const MarkerSelectionOptions& options);

// Where each marker of `layout` is in `take` (by name). The error names the first marker of the
// layout the take lacks.
Result<std::vector<int>> MapLayout(const devices::MarkerLayout& layout, const devices::Take& take);

}  // namespace efase::ingest
