#include "ingest/markers.h"

#include <algorithm>
#include <cmath>

namespace efase::ingest {

Status MarkerSelectionOptions::Check() const {
  if (!(max_missing_fraction >= 0 && max_missing_fraction <= 1)) {
    return Status::Error("MarkerSelectionOptions.max_missing_fraction must be 0..1, got " +
                         std::to_string(max_missing_fraction));
  }
  if (!(max_gaps_per_s >= 0)) {
    return Status::Error("MarkerSelectionOptions.max_gaps_per_s must be >= 0, got " +
                         std::to_string(max_gaps_per_s));
  }
  return Status::Ok();
}

void MarkerCounter::Add(const devices::Take& take) {
  if (layout_.names.empty()) {
    layout_ = take.layout;
    missing_.assign(layout_.names.size(), 0);
    gaps_.assign(layout_.names.size(), 0);
  }
  const int64_t n = take.frames();
  frames_ += n;
  if (take.meta.rate_hz > 0) seconds_ += static_cast<double>(n) / take.meta.rate_hz;
  for (size_t m = 0; m < layout_.names.size(); ++m) {
    const std::optional<int> at = take.layout.Find(layout_.names[m]);
    if (!at) {
      missing_[m] += n;
      gaps_[m] += n > 0 ? 1 : 0;
      continue;
    }
    bool was_missing = false;
    for (int64_t f = 0; f < n; ++f) {
      const bool missing = std::isnan(take.frame(f)[3 * *at]);
      missing_[m] += missing ? 1 : 0;
      gaps_[m] += missing && !was_missing ? 1 : 0;
      was_missing = missing;
    }
  }
}

Result<MarkerSelection> MarkerCounter::Select(const MarkerSelectionOptions& o) const {
  EFASE_RETURN_IF_ERROR(o.Check());
  if (layout_.names.empty()) return Status::Error("marker selection: no takes");
  if (frames_ == 0) return Status::Error("marker selection: the takes have no frames");
  MarkerSelection out;
  for (size_t m = 0; m < layout_.names.size(); ++m) {
    MarkerStats s;
    s.name = layout_.names[m];
    s.missing_fraction = static_cast<double>(missing_[m]) / static_cast<double>(frames_);
    s.gaps_per_s = seconds_ > 0 ? static_cast<double>(gaps_[m]) / seconds_ : 0;
    const bool forced =
        std::find(o.always_keep.begin(), o.always_keep.end(), s.name) != o.always_keep.end();
    s.kept = forced ||
             (s.missing_fraction <= o.max_missing_fraction && s.gaps_per_s <= o.max_gaps_per_s);
    if (s.kept) {
      out.layout.names.push_back(s.name);
      if (!layout_.roles.empty()) out.layout.roles.push_back(layout_.roles[m]);
    }
    out.markers.push_back(s);
  }
  if (out.layout.names.empty()) {
    return Status::Error("marker selection: every marker is missing too often");
  }
  return out;
}

Result<MarkerSelection> SelectMarkers(const std::vector<const devices::Take*>& takes,
                                      const MarkerSelectionOptions& o) {
  MarkerCounter counter;
  for (const devices::Take* t : takes) counter.Add(*t);
  return counter.Select(o);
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
