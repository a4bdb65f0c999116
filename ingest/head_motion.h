#pragma once

// Head-motion removal by statistical shape analysis. Over a session, the markers that move
// rigidly with the skull are found automatically (those whose distances to each other vary
// least), and their reference shape is estimated by generalized Procrustes analysis. With
// several actors (the takes' meta.actor), distances are measured within each actor's takes (two
// faces of different sizes would make every distance vary) and each actor gets a reference
// shape of their own, of the same markers. Each frame
// is then fitted to the reference by a robust weighted Procrustes fit (iteratively reweighted,
// Cauchy weights), which tolerates missing and swapped markers; the inverse of the fitted pose
// takes every marker of the frame into the head's own coordinates. As in the paper, the head
// frame's origin is one chosen marker.

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "base/frame_buffer.h"
#include "base/status.h"
#include "devices/take.h"
#include "ingest/edits.h"

namespace efase::ingest {

struct HeadModelOptions {
  // Frames sampled evenly over the session for marker selection and the reference shape.
  int max_frames = 4000;
  // How many rigid markers to look for: at least 3 (a pose needs 3 points not on a line).
  int min_rigid = 3;
  int max_rigid = 16;
  // Markers form a rigid group while each one's largest distance spread (robust standard
  // deviation over the sampled frames) to the others stays within max(rigid_ratio × the spread
  // of the steadiest pair, rigid_floor_mm). Of several groups, the one with the most markers is
  // the skull's; its steadiest max_rigid markers are used.
  double rigid_ratio = 2.5;
  double rigid_floor_mm = 0.25;
  // ...and never beyond this: markers whose distances vary more do not move rigidly, whatever
  // the others do (a recording of lip markers alone has no rigid set).
  double max_spread_mm = 1.0;
  // The marker placed at the origin of the head frame; empty: the steadiest rigid marker.
  std::string origin;
  // Generalized Procrustes iterations.
  int gpa_iterations = 8;

  Status Check() const;
};

// The session's head model.
struct HeadModel {
  std::vector<std::string> rigid;                // rigid markers, by name
  std::vector<std::array<double, 3>> reference;  // their shape in head coordinates, mm
  // Each named actor's own shape of the same markers (same order and origin), by actor name;
  // the first actor's (in the order the takes came) is `reference`. Takes of no actor, of an
  // actor without one (whose frames never showed every rigid marker at once) and every take of
  // a model stored before actors had shapes are fitted to `reference`.
  std::map<std::string, std::vector<std::array<double, 3>>> actors;
  std::vector<double> spread_mm;  // each one's largest distance spread
  std::string origin;             // the marker at (0, 0, 0)
  int frames_used = 0;            // frames the shape was estimated from

  // The reference shape of `actor`'s takes.
  const std::vector<std::array<double, 3>>& ReferenceOf(const std::string& actor) const;

  // JSON text for the database's settings, and back.
  std::string ToJson() const;
  static Result<HeadModel> FromJson(const std::string& text);
};

// Builds the head model from takes in millimetres (markers matched by name; a marker must be in
// every take to be considered). Errors: no frames, fewer than min_rigid markers that move
// rigidly together, an origin marker that is not among them.
Result<HeadModel> BuildHeadModel(const std::vector<const devices::Take*>& takes,
                                 const HeadModelOptions& options);

// Adds the reference shape of `actor`, from `takes` (theirs), to a model built before: its rigid
// markers by generalized Procrustes analysis, with the model's origin. Errors: a rigid marker
// missing from a take, no frame that shows them all.
Status AddActorShape(HeadModel& model,
                     const std::string& actor,
                     const std::vector<const devices::Take*>& takes,
                     const HeadModelOptions& options);

struct PoseFitOptions {
  // Cauchy scale of the robust fit: residuals well beyond it count little.
  double scale_mm = 1.0;
  int max_iterations = 8;
  // A frame needs at least this many rigid markers seen for a pose of its own; otherwise its
  // pose is interpolated from the frames around it (an edit records it).
  int min_markers = 3;
  // A rigid sample whose residual exceeds this after the fit is treated as not seen.
  double outlier_mm = 4.0;

  Status Check() const;
};

// Pose-fit statistics of a take.
struct PoseFitStats {
  int64_t fitted = 0;        // frames with a pose of their own
  int64_t interpolated = 0;  // frames whose pose was interpolated
  int64_t outliers = 0;      // rigid samples discounted as outliers (swaps, spikes)
  double rms_mm = 0;         // RMS residual of the rigid markers kept in the fits
};

// Estimates world_from_head for every frame of `take` (mm) and writes all its markers in head
// coordinates to `head` (frames × markers × 3, the take's layout; NaN stays NaN). Appends a
// kPoseInterpolated edit per run of frames without a pose of their own. Errors: a rigid marker of
// the model missing from the take's layout, no frame with enough rigid markers.
Result<std::vector<HeadPose>> RemoveHeadMotion(const devices::Take& take,
                                               const HeadModel& model,
                                               const PoseFitOptions& options,
                                               FloatBuffer& head,
                                               std::vector<SampleEdit>& edits,
                                               PoseFitStats* stats = nullptr);

}  // namespace efase::ingest
