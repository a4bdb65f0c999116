#include "ingest/edits.h"

#include <array>
#include <string>
#include <utility>

namespace efase::ingest {
namespace {

constexpr std::array<std::pair<EditKind, std::string_view>, 6> kNames{{
    {EditKind::kSplineFill, "spline_fill"},
    {EditKind::kNeighbourFill, "neighbour_fill"},
    {EditKind::kSpikeRemoved, "spike_removed"},
    {EditKind::kSwapRepaired, "swap_repaired"},
    {EditKind::kExcluded, "excluded"},
    {EditKind::kPoseInterpolated, "pose_interpolated"},
}};

}  // namespace

std::string_view EditKindName(EditKind kind) {
  for (const auto& [k, name] : kNames) {
    if (k == kind) return name;
  }
  return "unknown";
}

Result<EditKind> ParseEditKind(std::string_view name) {
  for (const auto& [k, n] : kNames) {
    if (n == name) return k;
  }
  return Status::Error("unknown edit kind \"" + std::string(name) + "\"");
}

}  // namespace efase::ingest
