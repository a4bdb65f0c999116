#pragma once

// The motion model's rebuild: from the takes, their alignments and the node edits in the
// store to motion nodes, the PCA, the phoneme-Isomaps with their triangulations and pictures.
//
// Incremental unless asked for a full rebuild: only what changed is recomputed.
//   - Takes added (or cleaned again) are added to the PCA sums; the frames of takes deleted or
//     cleaned again are taken out of them exactly (the store keeps them until then).
//   - The basis is recomputed from the sums, and adopted only when it would move
//     reconstructions by more than `basis_tolerance_mm` (RMS per marker over all frames) or
//     keep another number of dimensions: otherwise the stored coefficients stay valid and only
//     the new takes' frames are projected. When it is adopted, every frame is projected again.
//     A full rebuild follows the same rule (it sums every frame afresh, and keeps the stored
//     basis when the fresh one is that close to it), so the stored basis is never further than
//     the tolerance from the best one, and a full rebuild gives the incremental one's model.
//   - Takes added, and takes whose alignment was revised, are chopped into nodes again. A node
//     keeps its id while its phone and frames stay the same; a deletion stays on the node, and
//     passes to the new nodes of the same phone that overlap at least half of a deleted one.
//   - A phoneme cluster whose points changed gets its map updated: embedded afresh when the
//     basis changed, when it is small (up to `always_full_below` points), or when more than
//     `incremental_share` of its points were added or removed since its last full embedding;
//     otherwise removed points are dropped and new ones placed by their neighbours
//     (PlaceByNeighbours), and the rest keep their coordinates. A fresh embedding is turned
//     (rigid Procrustes, reflection allowed) onto the previous map on the frames they share,
//     so a map keeps the orientation its users know.
// Everything is written in one transaction at the end: a rebuild that fails, or is
// interrupted, leaves the previous model in place.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "base/status.h"
#include "database/isomap.h"
#include "database/map_image.h"
#include "database/pca.h"

#include "store/store.h"

namespace efase::pipeline {

struct RebuildOptions {
  bool full = false;                 // recompute everything from the frames
  database::PcaOptions pca;          // how many dimensions the basis keeps
  double basis_tolerance_mm = 0.01;  // the basis changes when reconstructions move more; ≥ 0
  database::IsomapOptions isomap;
  double incremental_share = 0.05;   // of a map's points changed before it is re-embedded; [0, 1]
  int64_t always_full_below = 2000;  // clusters up to this size are re-embedded at any change
  int image_size = 512;              // map pictures are image_size² pixels; 64 … 4096
  // A map's emotion separation (5-NN accuracy in 2-D, Isomap and PCA) is estimated from at
  // most this many of its frames, evenly spread (standard error ≤ 0.8 %); 0: from all.
  int accuracy_voters = 4096;
  // Another process rebuilding the same database: wait for it (true), or fail saying who it is.
  bool wait_for_other = false;
  database::MapImageOptions image;
  Status Check() const;
};

// Where a rebuild is: stage "frames" (reading takes into the PCA), "nodes", "projection",
// "maps" (one phone after another), with done / total of the stage's items.
struct RebuildProgress {
  std::string stage;
  int64_t done = 0;
  int64_t total = 0;
  std::string item;  // the take or phone just done
};
using RebuildProgressFn = std::function<void(const RebuildProgress&)>;

// What a rebuild did.
struct RebuildReport {
  bool full = false;
  int64_t generation = 0;  // the model's generation after it
  int takes = 0;           // clean takes in the model
  int takes_added = 0;     // new or cleaned again
  int takes_removed = 0;   // deleted or cleaned again
  int takes_chopped = 0;   // chopped into nodes (again)
  int64_t frames = 0;      // frames in the PCA sums
  int64_t nodes = 0;       // motion nodes, deleted ones included
  int64_t nodes_deleted = 0;
  int64_t nodes_drawn = 0;
  int pca_dims = 0;
  double pca_variance = 0;  // share kept by the basis in use
  int64_t basis_version = 0;
  bool basis_changed = false;
  double basis_change_mm = 0;  // how far the fresh basis would move reconstructions
  int maps = 0;                // phones with a map
  int maps_embedded = 0;       // embedded afresh
  int maps_updated = 0;        // updated incrementally
  int maps_relabelled = 0;     // same points, other node ids
  int maps_unchanged = 0;
  int maps_dropped = 0;
  std::vector<std::string> warnings;  // takes without alignment, clusters too small, ...
  struct Timing {
    std::string stage;
    double seconds = 0;
  };
  std::vector<Timing> timings;
  double seconds = 0;
  double peak_rss_mb = 0;  // the process's peak resident memory when the rebuild ended

  std::string ToJson() const;
};

// Rebuilds the model of `store`. Errors: options that fail Check(), a database without clean
// takes, a PCA that cannot be computed, a store error, the model changed by someone else while
// this rebuild ran ("rebuild again"). Nothing is written then.
Result<RebuildReport> Rebuild(store::Store& store,
                              const RebuildOptions& options,
                              const RebuildProgressFn& progress = {});

}  // namespace efase::pipeline
