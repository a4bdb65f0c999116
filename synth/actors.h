#pragma once

// Several actors in one motion database (beyond the paper, section 8's open question). Every
// take names its actor; a synthesis draws on one actor's nodes by default, so that two faces'
// motions never mix unless asked. Asked (`combined`), the other actors' nodes join the target
// actor's with their frames retargeted into the target's face:
//
//   x' = n_T + J_k (x − n_A)   for every marker k,
//
// n_A and n_T the two actors' neutral faces (their libraries' neutral rest poses), J_k a 3 × 3
// map fitted to how marker k's neighbourhood differs between the two faces: the least-squares
// map of the offsets from k to its nearest markers on A's neutral face onto the same offsets on
// T's, held towards the faces' overall size ratio s (J_k = s I when held fully). The hold is
// strong by default: on the simulated stage's actors (faces 5–15 % wider, longer, deeper, with
// wider mouths) the held-out error changed by 0.02 mm at most between a loose and a rigid hold,
// and an expression carried by the size ratio alone came closer to the other actor's own than
// loose neighbourhood maps did, which follow every local difference of the two neutral faces.
// An actor retargeted onto its own face is unchanged: every J_k is the identity. The retargeted
// frames are projected into the database's basis, which holds every actor's frames.

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "base/status.h"
#include "synth/library.h"

#include "store/store.h"

namespace efase::synth {

struct RetargetOptions {
  int neighbours = 8;    // markers around each marker that fit its map, ≥ 3
  double stiffness = 3;  // how strongly each map is held towards the size ratio, ≥ 0
  Status Check() const;
};

// The retargeting of frames from one face (`from`) to another (`to`): both markers × 3 (mm,
// the database's head frame), the same markers in the same order.
class FaceRetarget {
 public:
  // Errors: faces of different sizes, fewer than neighbours + 1 markers, values not finite,
  // bad options.
  static Result<FaceRetarget> Create(const std::vector<float>& from,
                                     const std::vector<float>& to,
                                     const RetargetOptions& options = {});
  // `frame` (markers × 3 on `from`'s face) on `to`'s face, into `out` (markers × 3; may be
  // `frame`). A missing value (NaN) stays missing.
  void Apply(const float* frame, float* out) const;
  int markers() const { return static_cast<int>(maps_.size()); }
  // Marker k's map (row-major 3 × 3).
  const std::array<double, 9>& map(int k) const { return maps_[k]; }

 private:
  std::vector<float> from_, to_;
  std::vector<std::array<double, 9>> maps_;
};

// A library's neutral face: its neutral rest pose (the overall one without neutral takes) in
// markers (markers × 3, mm).
std::vector<float> NeutralFace(const NodeLibrary& library);

// The distinct actors of the takes in the database's model, sorted; takes that name no actor
// (a stage recording, a file without one) are no actor's. With one actor or none, every take
// is that actor's; with several, the takes of none are in no actor's library.
Result<std::vector<std::string>> ModelActors(store::Store& store);

// Which actors' nodes a synthesis draws on.
struct ActorChoice {
  // The target actor; empty: the database's only actor (an error when it holds several, naming
  // them).
  std::string actor;
  bool combined = false;  // also every other actor's nodes, retargeted into the target's face
  // With `combined`: only these others (empty: all of them). A library of another actor alone
  // is `combined` with `own` false.
  std::vector<std::string> others;
  bool own = true;  // the target's own nodes (false: only the others', in the target's face)
  // Sentences the target's own nodes leave out besides options.exclude_sentences (a smaller
  // share of the target's data); the others keep them.
  std::vector<std::string> exclude_own;
  RetargetOptions retarget;
};

// Sets `choice`'s combined and own from a library's name: "own", "combined" (the others' nodes
// too) or "others" (theirs alone). Errors: another name.
Status ParseLibraryKind(const std::string& name, ActorChoice& choice);

// An error naming `actor` (and the database's `actors`) when `actors` do not include it; "" is
// no actor, always fine.
Status CheckActor(const std::string& actor, const std::vector<std::string>& actors);

// What LoadActorLibrary read.
struct ActorLibrary {
  std::shared_ptr<const NodeLibrary> library;
  std::shared_ptr<const NodeLibrary> own_library;  // the target's own nodes alone
  std::string actor;                // the target actor ("" in a database of one unnamed actor)
  std::vector<std::string> others;  // the other actors whose nodes it holds
  bool own = true;                  // whether it holds the target's own nodes
  std::vector<std::string> actors;  // every actor of the database
  int own_candidates = 0;           // candidates of the target's own
};

// The library of `choice` with `options`' sentences left out. A database of one actor gives
// the plain library (NodeLibrary::Load). Errors: an actor the database does not hold, several
// actors and none chosen, `combined` in a database of one actor, an empty result, the loading
// errors.
Result<ActorLibrary> LoadActorLibrary(store::Store& store,
                                      const ActorChoice& choice,
                                      const LibraryOptions& options = {});

// `target`'s nodes (when `own`) and every node of `others` with its frames retargeted from that
// library's neutral face into `target`'s, in one library with `target`'s basis, layout, rate,
// rest poses and generation. Nodes the sources leave out (their sentences excluded) stay out;
// the target's pause nodes keep their ids and the others' are numbered on below them; drawn
// nodes come from `target` only, and are kept without `own` too (they belong to no actor).
// Errors: libraries of different bases or layouts, the retargeting errors.
Result<std::shared_ptr<const NodeLibrary>> CombineLibraries(
    const std::shared_ptr<const NodeLibrary>& target,
    const std::vector<std::shared_ptr<const NodeLibrary>>& others,
    bool own,
    const RetargetOptions& options = {});

}  // namespace efase::synth
