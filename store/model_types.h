#pragma once

// What the store keeps of the motion model (paper sections 3–5): the PCA's running sums and
// basis, which takes (in which version of their clean frames) the sums hold and their frames'
// coefficients, motion nodes, node edits, drawn nodes and the phoneme-Isomaps with their
// triangulations and pictures. pipeline/rebuild.h computes them; the store only keeps them.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "database/isomap.h"
#include "database/map_image.h"
#include "database/motion_nodes.h"
#include "database/pca.h"
#include "database/triangulation.h"

namespace efase::store {

// A take whose clean frames the model holds.
struct ModelTake {
  std::string take;
  int64_t clean_revision = 0;      // the take's clean-frames revision they came from
  int64_t frames = 0;              // clean frames
  int64_t frames_summed = 0;       // those in the PCA sums (the ones without a missing value)
  int64_t basis_version = 0;       // the basis its coefficients are in
  int64_t alignment_revision = 0;  // the alignment its nodes were chopped from; 0: no nodes
};

// Clean frames that left the store (their take deleted or re-cleaned) while the model held
// them, kept until a rebuild takes them out of the PCA sums.
struct RetiredFrames {
  std::string take;
  int64_t frames = 0;
  FloatBuffer clean;  // frames × database markers × 3, mm
};

// The PCA part of the model. `basis` is empty until the first rebuild.
struct PcaState {
  database::PcaSums sums;
  std::optional<database::PcaBasis> basis;
  database::PcaOptions options;  // what the basis was chosen with
};

// Everything of the model but the large parts (coefficients, retired frames, map points).
struct ModelState {
  int64_t generation = 0;            // grows with every change to the model (rebuild, node edit)
  std::optional<PcaState> pca;       // nullopt before the first rebuild
  std::vector<ModelTake> takes;      // sorted by take id
  std::vector<std::string> retired;  // takes with retired frames waiting, sorted
  std::string last_report;           // the last rebuild's report (JSON), empty before the first
};

// A phoneme-Isomap as stored: its points (frames of the phone's nodes, in a canonical order),
// their 2-D coordinates, the triangulation, the picture and how it was built.
struct PhonemeMap {
  std::string phone;
  int64_t version = 0;        // grows with every rewrite of this map
  int64_t basis_version = 0;  // the PCA basis its points' coefficients were in
  // Per point: the node it belongs to, and its frame: in the node's take for captured nodes,
  // in the node itself for drawn ones. Points of one node are consecutive, in time order.
  std::vector<int64_t> nodes;
  std::vector<int32_t> frames;
  database::Embedding coordinates;  // points × 2
  database::Triangles triangles;
  database::MapView view;    // where the picture shows the coordinates
  std::vector<uint8_t> png;  // the picture (empty when not loaded)
  // How: the last full embedding's summary, and how many points were placed by neighbours or
  // removed since then (incremental updates).
  database::IsomapSummary isomap;
  int64_t full_points = 0;
  int64_t placed_since_full = 0;
  int64_t removed_since_full = 0;
  // The paper's claim measured on this cluster: leave-one-take-out k-NN emotion accuracy in the
  // 2-D Isomap and in the cluster's own 2-D PCA (NaN when it cannot be measured).
  double isomap_emotion_accuracy = 0;
  double pca_emotion_accuracy = 0;
  std::string built;  // ISO 8601 UTC

  int64_t points() const { return static_cast<int64_t>(nodes.size()); }
};

// A map as listed (no points).
struct PhonemeMapSummary {
  std::string phone;
  int64_t version = 0;
  int64_t points = 0;
  database::IsomapMethod method = database::IsomapMethod::kExact;
  double isomap_emotion_accuracy = 0;
  double pca_emotion_accuracy = 0;
  std::string built;
};

// The frames of a drawn node.
struct DrawnFrames {
  int64_t node = 0;
  double rate_hz = 0;
  FloatBuffer markers;              // frames × database markers × 3, mm, head frame
  database::Embedding trajectory;   // frames × 2: where each frame was picked on the map
  std::vector<float> coefficients;  // frames × basis dims
  int64_t basis_version = 0;
};

// What an edit did to the node set: "delete" (a contaminated node taken out of synthesis and
// the maps), "restore" (put back), "draw" (a node drawn on a map).
enum class NodeEditKind { kDelete, kRestore, kDraw };
std::string_view NodeEditKindName(NodeEditKind kind);
Result<NodeEditKind> ParseNodeEditKind(std::string_view name);

// One edit of the node set, as recorded.
struct NodeEdit {
  int64_t id = 0;
  std::string time;  // ISO 8601 UTC, set by the store
  NodeEditKind kind = NodeEditKind::kDelete;
  int64_t node = 0;
  std::string phone;
  std::string take;  // empty for drawn nodes
  int64_t first_frame = 0;
  int64_t frames = 0;
  std::string author;
  std::string note;
};

// The nodes of one take after it was chopped again.
struct TakeNodes {
  std::string take;
  int64_t alignment_revision = 0;           // 0: the take has no alignment (and no nodes)
  std::vector<database::MotionNode> nodes;  // ids set (kept or reserved), links set
};

// What a rebuild writes, in one transaction.
struct ModelCommit {
  // The generation the rebuild started from: when the model changed since (another rebuild,
  // a node edit), nothing is written and the rebuild reports that it must run again.
  int64_t base_generation = 0;
  PcaState pca;
  // Rows of model_takes replaced (with coefficients: takes × frames × basis dims floats, the
  // same order as `takes`; an empty vector keeps the stored coefficients).
  std::vector<ModelTake> takes;
  std::vector<std::vector<float>> coefficients;
  std::vector<std::string> takes_dropped;     // model rows removed (takes deleted)
  std::vector<std::string> retired_consumed;  // retired frames taken out of the sums
  std::vector<TakeNodes> nodes;               // takes chopped again
  std::vector<std::pair<int64_t, std::vector<float>>> drawn_coefficients;  // re-projected
  std::vector<PhonemeMap> maps;           // written whole (png included)
  std::vector<std::string> maps_dropped;  // phones without a map any more
  std::string report;                     // JSON, kept as the last report
};

}  // namespace efase::store
