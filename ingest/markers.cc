#include "ingest/markers.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace efase::ingest {

Status MarkerSelectionOptions::Check() const {
  if (!(max_missing_fraction >= 0 && max_missing_fraction <= 1)) {
    return Status::Error("MarkerSelectionOptions.max_missing_fraction must be 0..1, got " +
                         std::to_string(max_missing_fraction));
  }
  return Status::Ok();
}

Result<MarkerSelection> SelectMarkers(const std::vector<const devices::Take*>& takes,
                                      const MarkerSelectionOptions& o) {
  EFASE_RETURN_IF_ERROR(o.Check());
  if (takes.empty()) return Status::Error("marker selection: no takes");
  const devices::MarkerLayout& first = takes[0]->layout;
  std::vector<int64_t> missing(first.names.size(), 0);
  int64_t frames = 0;
  for (const devices::Take* t : takes) {
    const int64_t n = t->frames();
    frames += n;
    for (size_t m = 0; m < first.names.size(); ++m) {
      const std::optional<int> at = t->layout.Find(first.names[m]);
      if (!at) {
        missing[m] += n;
        continue;
      }
      for (int64_t f = 0; f < n; ++f) missing[m] += std::isnan(t->frame(f)[3 * *at]) ? 1 : 0;
    }
  }
  if (frames == 0) return Status::Error("marker selection: the takes have no frames");
  MarkerSelection out;
  for (size_t m = 0; m < first.names.size(); ++m) {
    MarkerStats s;
    s.name = first.names[m];
    s.missing_fraction = static_cast<double>(missing[m]) / static_cast<double>(frames);
    const bool forced =
        std::find(o.always_keep.begin(), o.always_keep.end(), s.name) != o.always_keep.end();
    s.kept = forced || s.missing_fraction <= o.max_missing_fraction;
    if (s.kept) {
      out.layout.names.push_back(s.name);
      if (!first.roles.empty()) out.layout.roles.push_back(first.roles[m]);
    }
    out.markers.push_back(s);
  }
  if (out.layout.names.empty()) {
    char limit[32];
    std::snprintf(limit, sizeof limit, "%.1f", 100 * o.max_missing_fraction);
    return Status::Error("marker selection: every marker is missing in more than " +
                         std::string(limit) + " % of the frames");
  }
  return out;
}

Result<std::vector<int>> MapLayout(const devices::MarkerLayout& layout, const devices::Take& take) {
  std::vector<int> where;
  where.reserve(layout.names.size());
  for (const std::string& name : layout.names) {
    const std::optional<int> at = take.layout.Find(name);
    if (!at) {
      return Status::Error("marker \"" + name +
                           "\" of the database layout is not in the take (it has " +
                           std::to_string(take.markers()) + " markers)");
    }
    where.push_back(*at);
  }
  return where;
}

}  // namespace efase::ingest
