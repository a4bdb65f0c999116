#pragma once

// Private to efase_pipeline: the parts of the rebuild that rebuild.cc and rebuild_maps.cc
// share.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "database/isomap.h"
#include "database/motion_nodes.h"

#include "pipeline/rebuild.h"
#include "store/model_types.h"

namespace efase::pipeline::internal {

// A phoneme cluster as the rebuild has it now: its points in canonical order (captured frames by
// take id and frame, then drawn nodes' frames by node id and frame).
struct ClusterPoints {
  std::string phone;
  database::PointMatrix coefficients;  // points × basis dims
  std::vector<uint64_t> keys;          // identify a frame across rebuilds (see PointKey)
  std::vector<int64_t> nodes;
  std::vector<int32_t> frames;
  std::vector<int> emotions;  // EmotionIndex
  std::vector<int> groups;    // the take (or drawn node) a point comes from
  std::vector<bool> changed;  // its coefficients changed since the stored map was built
  // Where a drawn node's frame was picked (kept while the map is not embedded afresh).
  std::vector<bool> has_position;
  database::Embedding positions;  // points × 2; rows with has_position only
};

// A captured frame: (take index << 32) | frame; a drawn node's frame: top bit, node, frame.
inline uint64_t CapturedKey(uint32_t take_index, uint32_t frame) {
  return (static_cast<uint64_t>(take_index) << 32) | frame;
}
inline uint64_t DrawnKey(int64_t node, uint32_t frame) {
  return (uint64_t{1} << 63) | (static_cast<uint64_t>(node) << 20) | frame;
}

// The order of a cluster's nodes: captured ones by take and first frame, then drawn ones by id.
void SortForCluster(std::vector<const database::MotionNode*>& nodes);

enum class MapOutcome { kEmbedded, kUpdated, kRelabelled, kUnchanged, kDropped };

// The map of `cluster` given the stored one (`previous`, whose points have keys
// `previous_keys`; a key of ~0 is a point that no longer exists). Returns nullopt with
// kDropped when the cluster is too small for a map (a warning says so).
struct MapUpdate {
  std::optional<store::PhonemeMap> map;
  MapOutcome outcome = MapOutcome::kUnchanged;
  std::string warning;
};
Result<MapUpdate> UpdateMap(const ClusterPoints& cluster,
                            const store::PhonemeMap* previous,
                            const std::vector<uint64_t>& previous_keys,
                            bool basis_changed,
                            int64_t basis_version,
                            const RebuildOptions& options,
                            database::IsomapWorkspace& workspace);

// The leave-one-take-out k-NN emotion accuracy of the cluster's own 2-D PCA (from at most
// `max_voters` of its points, 0: all).
double PcaEmotionAccuracy(const ClusterPoints& cluster, int max_voters = 0);

}  // namespace efase::pipeline::internal
