#pragma once

// The motion database as synthesis reads it (paper section 6): every motion node with its
// frames' PCA coefficients, and what the costs need of each node, computed once at load:
//
//   signature: the node's coefficient trajectory sampled at `signature_samples` evenly spaced
//              relative times ((s + ½) / S, linear interpolation between the node's frames by
//              their relative times), so nodes of any duration compare sample by sample. It is
//              stored scaled by 1 / √(S · σ²), σ² the total variance the basis keeps, so that
//              |sig(a) − sig(b)|² is the mean squared distance of the two trajectories in units
//              of the database's own spread (two unrelated frames are about 2 apart);
//   junction:  the first and last frame, the frame the last one's velocity predicts next
//              (last + velocity / rate), scaled by 1/σ, and the velocity at either end
//              (coefficients per second, from the node's first and last two frames), scaled by
//              1/σ_v (σ_v² the mean squared velocity of every node frame).
//
// Deleted nodes are kept (a kept node's captured predecessor may be one, and the direct
// smoothing cost compares against it) but are never candidates.
//
// Pauses are nodes too, made here and not stored: every run of at least kMinPauseFrames frames
// of a captured take that no node covers (before the first phone, between words, after the
// last) is a node of phone "pau" with a negative id, its take's sentence and emotion, the phones
// either side as its context ("pau" at the take's ends) and the node before it as its
// predecessor (the phone after a pause keeps none, as in the store: a pause followed by a phone
// costs no_predecessor_cost in the direct smoothing term, whichever pause it is). A pause whose
// neighbours are all deleted is left out. They are candidates of "pau" only (Candidates("pau")),
// for a synthesis that searches pauses (SynthesisOptions.pause_nodes); candidates(), Phones()
// and the cost scales leave them out.

#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "database/motion_nodes.h"
#include "database/pca.h"
#include "devices/take.h"

#include "store/store.h"

namespace efase::synth {

using database::MotionNode;
using database::PcaBasis;

// The shortest pause that is a node (25 ms at 120 Hz).
inline constexpr int64_t kMinPauseFrames = 3;

struct LibraryOptions {
  // Nodes of these sentences (sentence ids) are left out (evaluation on held-out sentences).
  std::vector<std::string> exclude_sentences;
  // Only the nodes of these actors' takes (synth/actors.h); empty: every take's. Drawn nodes,
  // which belong to no take, are in every library.
  std::vector<std::string> actors;
  int signature_samples = 5;  // S, ≥ 1
};

// One node with its frames and features. Indices into NodeLibrary's arrays are "slots".
struct LibraryNode {
  MotionNode node;
  const float* coefficients = nullptr;   // frames × dims, the node's frames in order
  int predecessor = -1;                  // slot of node.pred, −1 when none (or left out)
  int prev_phone = -1, next_phone = -1;  // the context as phone indices (synth/costs.h)
  bool candidate = false;                // not deleted, not left out
};

// The frames of a take's pauses (frames no node covers), averaged per emotion: where a
// synthesized pause rests.
struct RestPoses {
  std::unordered_map<std::string, std::vector<float>> by_emotion;  // emotion → dims
  std::vector<float> overall;                                      // dims
};

class NodeLibrary {
 public:
  // Reads the model from the store: the PCA basis, every node, the coefficients of every take
  // the model holds and of drawn nodes. Errors: no model yet (rebuild first), no take of the
  // actors asked for, a take whose
  // coefficients are in an older basis than the model's (rebuild first), a store error.
  //
  // With the default options it keeps what it read in a snapshot beside the database file
  // (DB-library, or DB-library-<actors' digest> for a library of some actors: the nodes, their
  // frames and features in one file, mapped into memory when read)
  // and reads that instead while it is the model's: it carries a digest of the model's
  // generation, basis, takes, layout and actors, and is ignored (and written again) when that
  // differs, or when it cannot be read whole. Where the snapshot cannot be written (a read-only
  // folder), the library is read from the store each time.
  static Result<std::shared_ptr<const NodeLibrary>> Load(store::Store& store,
                                                         const LibraryOptions& options = {});
  // `base` with its transition features measuring frames by a marker-weighted distance: with W
  // the weight of each marker (on its three coordinates) and C the basis (K × D), every feature
  // block of every node is transformed by T, TᵀT = C W Cᵀ, scaled so that the mean squared
  // distance over the model's variance (its eigenvalues) stays what it was; |T a − T b|² is then
  // the weighted squared distance of the frames a and b. The velocity blocks are scaled again to
  // keep their mean square over the nodes. Nodes, frames and all else are base's (kept alive by
  // the result); a weighted `base` is weighted anew from its own base. Errors: not one weight
  // per marker, a weight negative or not finite, weights on markers that do not move in the
  // model.
  static Result<std::shared_ptr<const NodeLibrary>> Weighted(
      std::shared_ptr<const NodeLibrary> base, const std::vector<double>& marker_weights);

  // Whether the last Load in this process read a snapshot (for reports and tests).
  bool from_snapshot() const { return mapping_ != nullptr; }
  // The snapshot file of a database file ("" for a database that is not a file).
  static std::string SnapshotPath(const std::string& database);
  // The snapshot (synth/library_snapshot.cc), for Load, tools and fuzzing: written to `path`
  // (by a temporary file renamed into place; errors: the file's), and read from bytes in
  // memory (64-byte aligned; `owner` keeps them alive): null unless they are a whole,
  // consistent snapshot whose digest is `digest` (any, when null). The library's basis and
  // layout are not in it (Load sets them from the store).
  struct Digest {
    uint64_t a = 0, b = 0;
  };
  Status WriteSnapshot(const std::string& path, const Digest& digest) const;
  static std::shared_ptr<NodeLibrary> FromSnapshot(std::shared_ptr<const void> owner,
                                                   const uint8_t* bytes,
                                                   size_t size,
                                                   const Digest* digest);

  // A library from nodes in memory (tests, drawn databases): node i's frames are the `frames`
  // rows of `coefficients[i]`. Node ids must be unique and pred ids refer to ids in `nodes`.
  struct Source {
    PcaBasis basis;
    devices::MarkerLayout layout;
    double rate_hz = 120;
    std::vector<MotionNode> nodes;
    std::vector<std::vector<float>> coefficients;  // per node: frames × dims
    RestPoses rest;                                // empty: the basis mean (zero coefficients)
    int64_t generation = 0;                        // the model generation it stands for
  };
  static Result<std::shared_ptr<const NodeLibrary>> Build(Source source,
                                                          const LibraryOptions& options = {});

  int dims() const { return dims_; }
  int signature_samples() const { return samples_; }
  int signature_size() const { return samples_ * dims_; }
  double rate_hz() const { return rate_hz_; }
  const PcaBasis& basis() const { return basis_; }
  const devices::MarkerLayout& layout() const { return layout_; }
  int64_t generation() const { return generation_; }  // the model generation it was read from
  const RestPoses& rest() const { return rest_; }
  // σ² and σ_v² of the header comment.
  double variance() const { return variance_; }
  double velocity_variance() const { return velocity_variance_; }

  int size() const { return static_cast<int>(nodes_.size()); }
  const LibraryNode& node(int slot) const { return nodes_[slot]; }
  // The slot of a node id, −1 when the library does not have it.
  int SlotOf(int64_t id) const;
  // Candidate slots (not deleted, not left out) of a phone, by node id; empty when none.
  const std::vector<int>& Candidates(std::string_view phone) const;
  // Phones with at least one candidate, sorted.
  std::vector<std::string> Phones() const;
  int candidates() const { return candidate_count_; }

  // Features, scaled as the header says: signature (S · dims), first and last frame, predicted
  // next frame, first and last velocity (dims each).
  const float* signature(int slot) const { return features_ + Offset(slot); }
  const float* first(int slot) const { return signature(slot) + signature_size(); }
  const float* last(int slot) const { return first(slot) + dims_; }
  const float* predicted(int slot) const { return last(slot) + dims_; }
  const float* first_velocity(int slot) const { return predicted(slot) + dims_; }
  const float* last_velocity(int slot) const { return first_velocity(slot) + dims_; }

 private:
  NodeLibrary() = default;
  // Load's steps: the coefficient blocks of the takes the model holds (block_of: each take's
  // block) with the rest poses between their nodes, then the nodes on those blocks (drawn ones
  // with blocks of their own).
  Status LoadBlocks(store::Store& store,
                    const store::ModelState& model,
                    const std::vector<database::MotionNode>& nodes,
                    std::map<std::string, int>& block_of);
  Status LoadNodes(store::Store& store,
                   const std::vector<database::MotionNode>& nodes,
                   const std::map<std::string, int>& block_of);
  Status Finish(const LibraryOptions& options);
  // Finish's steps: the cost scales (σ², σ_v²) and each node's features.
  void MeasureScales(const std::set<std::string>& excluded);
  void MakeFeatures();
  static Digest DigestOf(const store::ModelState& model,
                         const devices::MarkerLayout& layout,
                         const std::vector<std::string>& actors);
  static std::shared_ptr<NodeLibrary> ReadSnapshot(const std::string& path, const Digest& digest);
  size_t Offset(int slot) const { return static_cast<size_t>(slot) * stride_; }

  // LoadBlocks' step: the pause nodes of the take whose block was just added (`covered`: its
  // frames in a node).
  void AddPauseNodes(const std::string& take,
                     int64_t frames,
                     std::vector<const MotionNode*> nodes,
                     const std::vector<bool>& covered);

  int dims_ = 0;
  int samples_ = 0;
  int64_t last_pause_id_ = 0;  // pause nodes are numbered −1, −2, ...
  size_t stride_ = 0;
  double rate_hz_ = 0;
  double variance_ = 1;
  double velocity_variance_ = 1;
  int64_t generation_ = 0;
  int candidate_count_ = 0;
  PcaBasis basis_;
  devices::MarkerLayout layout_;
  RestPoses rest_;
  std::vector<LibraryNode, SampleAllocator<LibraryNode>> nodes_;
  std::vector<std::vector<float>> blocks_;  // coefficient storage the nodes point into
  std::vector<int64_t> ids_;                // per slot: its node's id (increasing)
  std::unordered_map<std::string, std::vector<int>> by_phone_;
  FloatBuffer owned_features_;
  const float* features_ = nullptr;          // owned_features_, or in the snapshot
  std::shared_ptr<const void> mapping_;      // the snapshot's pages, when read from one
  std::shared_ptr<const NodeLibrary> base_;  // a Weighted library's frames and nodes
};

}  // namespace efase::synth
