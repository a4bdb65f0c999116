#include "sim/face.h"

#include <algorithm>
#include <cmath>

namespace efase::sim {
namespace {

using devices::MarkerRole;

}  // namespace

// An ellipsoid (half-axes 80 mm across, 115 mm up, 95 mm deep) with a nose and slightly
// protruding lips.
double FaceSurfaceZ(double x, double y) {
  const double e = 1.0 - (x / 80.0) * (x / 80.0) - (y / 115.0) * (y / 115.0);
  double z = 95.0 * std::sqrt(std::max(e, 0.05));
  z += 24.0 * std::exp(-(x / 11.0) * (x / 11.0) - ((y - 2.0) / 22.0) * ((y - 2.0) / 22.0));
  z += 7.0 * std::exp(-(x / 26.0) * (x / 26.0) - ((y + 45.0) / 9.0) * ((y + 45.0) / 9.0));
  return z;
}

namespace {

class FaceBuilder {
 public:
  void Add(const std::string& name,
           FaceRegion region,
           double x,
           double y,
           MarkerRole role = MarkerRole::kFace) {
    FaceMarker m;
    m.name = name;
    m.region = region;
    m.role = role;
    m.neutral = {x, y, FaceSurfaceZ(x, y)};
    m.side = x > 0.5 ? 1.0 : (x < -0.5 ? -1.0 : 0.0);
    m.jaw_weight = JawWeight(region, y);
    m.lip_weight = LipWeight(region, x);
    face_.markers.push_back(std::move(m));
  }
  // A left/right pair: `name`_L at +x, `name`_R at -x.
  void Pair(const std::string& name,
            FaceRegion region,
            double x,
            double y,
            MarkerRole role = MarkerRole::kFace) {
    Add(name + "_L", region, x, y, role);
    Add(name + "_R", region, -x, y, role);
  }
  FaceModel Build() {
    face_.jaw_hinge = {0.0, -8.0, 10.0};
    face_.upper_inner_lip = face_.Index("ULI_C");
    face_.lower_inner_lip = face_.Index("LLI_C");
    return std::move(face_);
  }

 private:
  static double JawWeight(FaceRegion region, double y) {
    switch (region) {
      case FaceRegion::kChin:
      case FaceRegion::kJaw:
      case FaceRegion::kMentolabial:
      case FaceRegion::kLowerLipInner:
        return 1.0;
      case FaceRegion::kLowerLipOuter:
        return 0.95;
      case FaceRegion::kLipCorner:
        return 0.5;
      case FaceRegion::kCheek:
        return std::clamp((-y - 15.0) / 45.0, 0.0, 0.6);
      case FaceRegion::kNasolabial:
        return 0.15;
      default:
        return 0.0;
    }
  }
  static double LipWeight(FaceRegion region, double x) {
    switch (region) {
      case FaceRegion::kUpperLipOuter:
      case FaceRegion::kUpperLipInner:
      case FaceRegion::kLowerLipOuter:
      case FaceRegion::kLowerLipInner:
        return std::clamp(1.0 - std::abs(x) / 40.0, 0.3, 1.0);
      case FaceRegion::kLipCorner:
        return 0.25;
      case FaceRegion::kMentolabial:
        return 0.3;
      default:
        return 0.0;
    }
  }

  FaceModel face_;
};

FaceModel MakeDefaultFace() {
  using R = FaceRegion;
  FaceBuilder b;
  // Rigid with the skull (6).
  b.Add("FH_C", R::kSkull, 0, 85, MarkerRole::kRigid);
  b.Pair("FH", R::kSkull, 30, 80, MarkerRole::kRigid);
  b.Add("NB", R::kSkull, 0, 32, MarkerRole::kRigid);
  b.Pair("TMP", R::kSkull, 66, 40, MarkerRole::kRigid);
  // Forehead above the brows (6) and brows (8).
  for (int i = 1; i <= 3; ++i)
    b.Pair("FHB" + std::to_string(i), R::kForehead, 12.0 + 18 * (i - 1), 62);
  for (int i = 1; i <= 4; ++i)
    b.Pair(
        "BR" + std::to_string(i), R::kBrow, 12.0 + 13 * (i - 1), 46 + (i == 2 || i == 3 ? 3 : 0));
  // Eyes: eyelids (unreliable, 4) and corners (4); under the eyes (4).
  b.Pair("LID_U", R::kUpperEyelid, 32, 33, MarkerRole::kUnreliable);
  b.Pair("LID_D", R::kLowerEyelid, 32, 24, MarkerRole::kUnreliable);
  b.Pair("EYE_IN", R::kEyeCorner, 18, 28);
  b.Pair("EYE_OUT", R::kEyeCorner, 47, 29);
  b.Pair("UE1", R::kUnderEye, 26, 14);
  b.Pair("UE2", R::kUnderEye, 42, 15);
  // Nose (5) and nostrils (unreliable, 2).
  b.Add("NOSE_M", R::kNose, 0, 15);
  b.Add("NOSE_TIP", R::kNose, 0, -2);
  b.Pair("NOSE", R::kNose, 14, -8);
  b.Add("NOSE_B", R::kNose, 0, -16);
  b.Pair("NOSTRIL", R::kNostril, 7, -14, MarkerRole::kUnreliable);
  // Cheeks: a 5 x 2 grid on each side (20), nasolabial folds (4).
  for (int row = 0; row < 5; ++row) {
    for (int col = 0; col < 2; ++col) {
      const std::string n = "CHK" + std::to_string(row + 1) + (col == 0 ? "a" : "b");
      b.Pair(n, R::kCheek, 34.0 + 14 * col, 2.0 - 14 * row);
    }
  }
  b.Pair("NL1", R::kNasolabial, 22, -22);
  b.Pair("NL2", R::kNasolabial, 29, -36);
  // Lips: 7 outer upper, 7 outer lower, 3 inner upper and 3 inner lower (unreliable), corners.
  b.Add("ULO_C", R::kUpperLipOuter, 0, -38);
  for (int i = 1; i <= 3; ++i)
    b.Pair("ULO" + std::to_string(i), R::kUpperLipOuter, 7.0 * i, -38.5 - 0.8 * i);
  b.Add("LLO_C", R::kLowerLipOuter, 0, -52);
  for (int i = 1; i <= 3; ++i)
    b.Pair("LLO" + std::to_string(i), R::kLowerLipOuter, 7.0 * i, -51.5 + 0.8 * i);
  b.Add("ULI_C", R::kUpperLipInner, 0, -44, MarkerRole::kUnreliable);
  b.Pair("ULI", R::kUpperLipInner, 9, -44.3, MarkerRole::kUnreliable);
  b.Add("LLI_C", R::kLowerLipInner, 0, -45, MarkerRole::kUnreliable);
  b.Pair("LLI", R::kLowerLipInner, 9, -44.7, MarkerRole::kUnreliable);
  b.Pair("LC", R::kLipCorner, 26, -45);
  // Below the lower lip (3), chin (4), jaw line (10).
  b.Add("ML_C", R::kMentolabial, 0, -60);
  b.Pair("ML", R::kMentolabial, 12, -59);
  b.Add("CHIN_C", R::kChin, 0, -74);
  b.Pair("CHIN", R::kChin, 14, -72);
  b.Add("CHIN_B", R::kChin, 0, -88);
  for (int i = 1; i <= 5; ++i)
    b.Pair("JAW" + std::to_string(i), R::kJaw, 22.0 + 10 * i, -78.0 + 12 * i);
  return b.Build();
}

// Rotates `p` about the x axis through `hinge` by `deg` (positive opens: the chin goes down).
std::array<double, 3> RotateAboutHinge(const std::array<double, 3>& p,
                                       const std::array<double, 3>& hinge,
                                       double deg) {
  const double a = deg * M_PI / 180.0;
  const double y = p[1] - hinge[1];
  const double z = p[2] - hinge[2];
  return {p[0],
          hinge[1] + y * std::cos(a) - z * std::sin(a),
          hinge[2] + y * std::sin(a) + z * std::cos(a)};
}

}  // namespace

devices::MarkerLayout FaceModel::Layout() const {
  devices::MarkerLayout layout;
  for (const FaceMarker& m : markers) {
    layout.names.push_back(m.name);
    layout.roles.push_back(m.role);
  }
  return layout;
}

int FaceModel::Index(const std::string& name) const {
  for (size_t i = 0; i < markers.size(); ++i) {
    if (markers[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

const FaceModel& DefaultFace() {
  static const FaceModel face = MakeDefaultFace();
  return face;
}

namespace {

using Vec = std::array<double, 3>;

bool IsUpperLip(FaceRegion r) {
  return r == FaceRegion::kUpperLipOuter || r == FaceRegion::kUpperLipInner;
}
bool IsLowerLip(FaceRegion r) {
  return r == FaceRegion::kLowerLipOuter || r == FaceRegion::kLowerLipInner;
}
bool IsLip(FaceRegion r) { return IsUpperLip(r) || IsLowerLip(r) || r == FaceRegion::kLipCorner; }

// Emotion and blinks: offsets on the resting face, mm.
void AddExpression(const FaceMarker& m, const FaceControls& c, Vec& p) {
  const double s = m.side;
  switch (m.region) {
    case FaceRegion::kLipCorner:
      p[0] += s * (4.0 * c.smile + 1.0 * c.corner_depress);
      p[1] += 5.0 * c.smile - 4.5 * c.corner_depress;
      p[2] -= 1.0 * c.smile;
      break;
    case FaceRegion::kCheek:
    case FaceRegion::kUnderEye:
      p[1] += 2.5 * c.smile + 3.0 * c.cheek_raise;
      p[2] += 1.0 * c.cheek_raise;
      break;
    case FaceRegion::kNasolabial:
      p[0] += s * 1.5 * c.smile;
      p[1] += 2.0 * c.smile;
      break;
    case FaceRegion::kBrow: {
      const bool inner = std::abs(m.neutral[0]) < 30;
      p[1] += -5.0 * c.brow_lower + (inner ? 5.0 : 1.0) * c.inner_brow_raise;
      p[0] -= s * (inner ? 2.0 : 0.5) * c.brow_lower;
      break;
    }
    case FaceRegion::kForehead:
      p[1] += -2.0 * c.brow_lower + 2.0 * c.inner_brow_raise;
      break;
    case FaceRegion::kUpperEyelid:
      p[1] -= 8.5 * c.blink + 1.5 * c.brow_lower;
      break;
    case FaceRegion::kLowerEyelid:
      p[1] += 1.5 * c.cheek_raise + 0.8 * c.blink;
      break;
    case FaceRegion::kMentolabial:
      p[1] -= 1.0 * c.corner_depress;
      break;
    default:
      break;
  }
  if (IsUpperLip(m.region)) p[1] -= 1.2 * c.lip_press;
  if (IsLowerLip(m.region)) p[1] += 1.2 * c.lip_press;
  if (IsLip(m.region)) p[2] -= 1.0 * c.lip_press;
}

// Lip shapes before the jaw turns: opening, rounding, spreading, raising, the f/v tuck.
void AddLipShape(const FaceMarker& m, const FaceControls& c, Vec& p) {
  if (!IsLip(m.region)) return;
  const double w = m.region == FaceRegion::kLipCorner ? 1.0 : 0.6;
  p[0] *= 1.0 - 0.32 * c.round * w + 0.12 * c.spread * w;
  p[2] += 6.0 * c.round * (1.0 - 0.5 * (m.region == FaceRegion::kLipCorner));
  if (m.region == FaceRegion::kLipCorner) p[1] += 1.0 * c.spread;
  if (IsUpperLip(m.region)) p[1] += 3.0 * c.upper_raise + 1.5 * c.lip_open;
  if (IsLowerLip(m.region)) {
    p[1] += -3.0 * c.lip_open + 3.0 * c.tuck;
    p[2] -= 5.0 * c.tuck;
  }
}

Vec MoveBeforeClosure(const FaceModel& face,
                      const FaceMarker& m,
                      const FaceControls& controls,
                      Vec p) {
  AddExpression(m, controls, p);
  AddLipShape(m, controls, p);
  // The jaw is a rotation about its hinge: each marker follows its share of the angle.
  if (m.jaw_weight > 0) p = RotateAboutHinge(p, face.jaw_hinge, m.jaw_weight * controls.jaw_deg);
  return p;
}

double ClosureGap(const FaceModel& face, const FaceControls& controls) {
  const FaceMarker& upper = face.markers[face.upper_inner_lip];
  const FaceMarker& lower = face.markers[face.lower_inner_lip];
  const double rest_gap = upper.neutral[1] - lower.neutral[1];
  const Vec u = MoveBeforeClosure(face, upper, controls, upper.neutral);
  const Vec l = MoveBeforeClosure(face, lower, controls, lower.neutral);
  return std::max(0.0, u[1] - l[1] - rest_gap);
}

void AddClosure(const FaceMarker& m, const FaceControls& controls, double gap, Vec& p) {
  // The lips seal before the closure command is complete (they are soft): 0.85 seals them.
  const double seal = std::clamp((controls.closure - 0.1) / 0.75, 0.0, 1.0);
  const double w = m.lip_weight * seal * gap;
  if (IsLowerLip(m.region) || m.region == FaceRegion::kMentolabial) p[1] += 0.75 * w;
  if (IsUpperLip(m.region)) p[1] -= 0.25 * w;
  if (m.region == FaceRegion::kLipCorner) p[1] += 0.25 * w;
}

}  // namespace

void DeformFace(const FaceModel& face, const FaceControls& controls, float* out) {
  // Bilabial closure: the gap between the inner lips' middles closes, mostly by the lower lip.
  const double gap = ClosureGap(face, controls);
  for (size_t i = 0; i < face.markers.size(); ++i) {
    const FaceMarker& m = face.markers[i];
    Vec p = MoveBeforeClosure(face, m, controls, m.neutral);
    AddClosure(m, controls, gap, p);
    for (int k = 0; k < 3; ++k) out[3 * i + k] = static_cast<float>(p[k]);
  }
}

namespace {

// A marker's share of a point's motion: a Gaussian fall-off (markers beyond a few spacings do
// not count) over the squared distance (a marker at the point itself outweighs all others, so
// markers move exactly by their own rule).
constexpr double kFalloffMm = 12.0;
constexpr double kNearMm = 0.001;
double Closeness(double d2) {
  return std::exp(-d2 / (2 * kFalloffMm * kFalloffMm)) / (d2 + kNearMm * kNearMm);
}
// The skull's share: as much as a marker this far away would have.
constexpr double kSkullMm = 20.0;

}  // namespace

SurfaceMotion::SurfaceMotion(const FaceModel& face, std::vector<float> points)
    : face_(&face), points_(std::move(points)) {
  const size_t n = points_.size() / 3;
  const double skull = Closeness(kSkullMm * kSkullMm);
  offsets_.reserve(n + 1);
  offsets_.push_back(0);
  std::vector<double> w(face.markers.size());
  for (size_t i = 0; i < n; ++i) {
    const float* p = &points_[3 * i];
    double total = skull;
    for (size_t m = 0; m < face.markers.size(); ++m) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) {
        const double d = p[k] - face.markers[m].neutral[k];
        d2 += d * d;
      }
      w[m] = Closeness(d2);
      total += w[m];
    }
    for (size_t m = 0; m < face.markers.size(); ++m) {
      const double share = w[m] / total;
      if (share < 1e-5) continue;
      markers_.push_back(static_cast<uint16_t>(m));
      weights_.push_back(static_cast<float>(share));
    }
    offsets_.push_back(static_cast<uint32_t>(markers_.size()));
  }
}

void SurfaceMotion::Move(const FaceControls& controls, float* out) const {
  const double gap = ClosureGap(*face_, controls);
  for (size_t i = 0; i + 1 < offsets_.size(); ++i) {
    const Vec p = {points_[3 * i], points_[3 * i + 1], points_[3 * i + 2]};
    Vec moved = p;
    for (uint32_t j = offsets_[i]; j < offsets_[i + 1]; ++j) {
      const FaceMarker& m = face_->markers[markers_[j]];
      Vec q = MoveBeforeClosure(*face_, m, controls, p);
      AddClosure(m, controls, gap, q);
      for (int k = 0; k < 3; ++k) moved[k] += weights_[j] * (q[k] - p[k]);
    }
    for (int k = 0; k < 3; ++k) out[3 * i + k] = static_cast<float>(moved[k]);
  }
}

}  // namespace efase::sim
