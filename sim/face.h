#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "devices/take.h"

namespace efase::sim {

// Where a marker sits on the face; the deformation moves each region its own way.
enum class FaceRegion {
  kSkull,     // forehead, nose bridge, temples: rigid with the head
  kForehead,  // above the brows: follows them a little
  kBrow,
  kUpperEyelid,
  kLowerEyelid,
  kEyeCorner,
  kNose,
  kNostril,
  kUnderEye,
  kCheek,
  kNasolabial,
  kUpperLipOuter,
  kUpperLipInner,
  kLowerLipOuter,
  kLowerLipInner,
  kLipCorner,
  kMentolabial,  // between lower lip and chin
  kChin,
  kJaw,
};

struct FaceMarker {
  std::string name;
  FaceRegion region = FaceRegion::kCheek;
  devices::MarkerRole role = devices::MarkerRole::kFace;
  std::array<double, 3> neutral{};  // mm, head frame: x to the face's left, y up, z forward
  double side = 0;                  // -1 right half, +1 left half, 0 on the midline
  double jaw_weight = 0;            // 0..1: share of the jaw rotation the marker follows
  double lip_weight = 0;            // 0..1: 1 at the lips' middle, less towards the corners
};

// The simulated face: 102 markers in a realistic layout, 6 rigid with the skull and 12
// unreliable (eyelids, inner lips, nostrils), as the paper's stage had (90 of 102 kept).
struct FaceModel {
  std::vector<FaceMarker> markers;
  std::array<double, 3> jaw_hinge{};  // mm, head frame: a point on the jaw's rotation axis (x)
  int upper_inner_lip = -1;           // index of the inner upper lip's middle marker
  int lower_inner_lip = -1;           // index of the inner lower lip's middle marker

  devices::MarkerLayout Layout() const;
  int Index(const std::string& name) const;  // -1 when absent
};

// The face the simulator speaks with (deterministic: the same every call).
const FaceModel& DefaultFace();

// What drives the face at one instant. Articulation (speech) and expression (emotion, blinks).
struct FaceControls {
  double jaw_deg = 0;      // jaw rotation about the hinge axis, degrees (0 closed, ~20 wide)
  double lip_open = 0;     // 0..1 lip separation beyond the jaw's
  double round = 0;        // 0..1 rounding and protrusion (uw, ow, w)
  double spread = 0;       // 0..1 corners drawn apart (iy)
  double closure = 0;      // 0..1 bilabial closure (p, b, m): 1 closes the lips whatever the jaw
  double tuck = 0;         // 0..1 lower lip under the upper teeth (f, v)
  double upper_raise = 0;  // 0..1 upper lip raised
  double smile = 0;        // 0..1 lip corners up and out (happy)
  double cheek_raise = 0;  // 0..1 (happy)
  double brow_lower = 0;   // 0..1 brows down and together (angry)
  double lip_press = 0;    // 0..1 lips pressed (angry)
  double inner_brow_raise = 0;  // 0..1 (sad)
  double corner_depress = 0;    // 0..1 lip corners down (sad)
  double blink = 0;             // 0..1 upper eyelid closed
};

// The markers' positions for `controls`: markers × 3 floats, mm, head frame, into `out`.
void DeformFace(const FaceModel& face, const FaceControls& controls, float* out);

// The front of the head the markers lie on: z (mm, forward) at (x, y), head frame.
double FaceSurfaceZ(double x, double y);

// The simulator's motion of any point of the face, not only of its markers: each marker's own
// rule (its region, side, jaw and lip shares) applied at the point, blended by weights that
// fall off with distance and in which a marker at the point outweighs all others. So markers
// move as DeformFace moves them, the skin between them moves the way the markers around it do,
// and far from every marker the face stays with the skull.
class SurfaceMotion {
 public:
  // `points`: N × 3, mm, head frame (on the face's surface). `face` must outlive this.
  SurfaceMotion(const FaceModel& face, std::vector<float> points);

  // The points' positions for `controls`: N × 3 floats into `out`.
  void Move(const FaceControls& controls, float* out) const;
  size_t size() const { return points_.size() / 3; }

 private:
  const FaceModel* face_;
  std::vector<float> points_;
  std::vector<uint32_t> offsets_;  // point i's markers are markers_[offsets_[i] .. offsets_[i+1])
  std::vector<uint16_t> markers_;
  std::vector<float> weights_;  // their shares (the rest is the skull's: no motion)
};

}  // namespace efase::sim
