#include "ingest/head_motion.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <unordered_map>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

namespace efase::ingest {
namespace {

using Eigen::Matrix3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;

constexpr int kMaxRigid = 32;  // rigid markers a head model may have

bool Present(const float* p) { return !std::isnan(p[0]); }

// x_world = r · p + t.
struct Rigid {
  Matrix3d r = Matrix3d::Identity();
  Vector3d t = Vector3d::Zero();
};

// The weighted least-squares rigid motion taking `p` onto `q` (Kabsch); false when the weights
// leave fewer than three points or the points are (nearly) on a line.
bool FitWeighted(const Vector3d* p, const Vector3d* q, const double* w, int n, Rigid& out) {
  double total = 0;
  int used = 0;
  Vector3d pc = Vector3d::Zero(), qc = Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    if (w[i] <= 0) continue;
    total += w[i];
    pc += w[i] * p[i];
    qc += w[i] * q[i];
    ++used;
  }
  if (used < 3 || total <= 0) return false;
  pc /= total;
  qc /= total;
  Matrix3d h = Matrix3d::Zero();
  for (int i = 0; i < n; ++i) {
    if (w[i] <= 0) continue;
    h.noalias() += w[i] * (p[i] - pc) * (q[i] - qc).transpose();
  }
  // The rotation is the orthogonal polar factor of hᵀ. When det(h) is safely positive, the
  // scaled Newton iteration finds it in a few steps (much cheaper than an SVD); otherwise (a
  // reflection or nearly collinear points) the SVD decides.
  const double scale = h.norm();
  if (h.determinant() > 1e-6 * scale * scale * scale) {
    Matrix3d x = h.transpose();
    for (int it = 0; it < 30; ++it) {
      const Matrix3d inv_t = x.inverse().transpose();
      const double g = std::sqrt(inv_t.norm() / x.norm());
      const Matrix3d next = 0.5 * (g * x + inv_t / g);
      const double step = (next - x).squaredNorm();
      x = next;
      if (step < 1e-20) break;
    }
    out.r = x;
  } else {
    const Eigen::JacobiSVD<Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Vector3d s = svd.singularValues();
    if (s[1] <= 1e-9 * std::max(1.0, s[0])) return false;  // collinear
    Matrix3d d = Matrix3d::Identity();
    if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1;
    out.r = svd.matrixV() * d * svd.matrixU().transpose();
  }
  out.t = qc - out.r * pc;
  return true;
}

double CauchyWeight(double residual, double scale) {
  const double u = residual / scale;
  return 1.0 / (1.0 + u * u);
}

// A robust fit of `p` onto `q` for the points with valid[i]: iteratively reweighted least
// squares from `start` (or from an unweighted fit), and when too many points stay outliers, the
// best fit through three of them. Fills residual[i] (infinity where not valid). Returns false
// when no pose could be fitted.
bool FitRobust(const Vector3d* p,
               const Vector3d* q,
               const bool* valid,
               int n,
               const Rigid* start,
               const PoseFitOptions& o,
               Rigid& out,
               double* residual) {
  double w[kMaxRigid];
  int seen = 0;
  for (int i = 0; i < n; ++i) seen += valid[i] ? 1 : 0;
  if (seen < 3) return false;
  auto residuals = [&](const Rigid& pose) {
    for (int i = 0; i < n; ++i) {
      residual[i] = valid[i] ? (pose.r * p[i] + pose.t - q[i]).norm()
                             : std::numeric_limits<double>::infinity();
    }
  };
  auto inliers = [&]() {
    int k = 0;
    for (int i = 0; i < n; ++i) k += residual[i] <= o.outlier_mm ? 1 : 0;
    return k;
  };
  Rigid pose;
  if (start != nullptr) {
    pose = *start;
    residuals(pose);
    // The previous frame's pose is close: weigh by its residuals with a wider scale first.
    for (int i = 0; i < n; ++i) w[i] = valid[i] ? CauchyWeight(residual[i], 4 * o.scale_mm) : 0;
    if (!FitWeighted(p, q, w, n, pose)) return false;
  } else {
    for (int i = 0; i < n; ++i) w[i] = valid[i] ? 1 : 0;
    if (!FitWeighted(p, q, w, n, pose)) return false;
  }
  for (int it = 0; it < o.max_iterations; ++it) {
    residuals(pose);
    for (int i = 0; i < n; ++i) w[i] = valid[i] ? CauchyWeight(residual[i], o.scale_mm) : 0;
    Rigid next;
    if (!FitWeighted(p, q, w, n, next)) break;
    const double change = (next.t - pose.t).norm() + 100.0 * (next.r - pose.r).norm();
    pose = next;
    if (change < 1e-3) break;
  }
  residuals(pose);
  if (inliers() < std::min(seen, std::max(3, seen - 2))) {
    // Several outliers (two swapped rigid markers at a take's first frame): try the triples of
    // the first eight markers seen (at most 56 fits), each refitted to all its inliers.
    Rigid best = pose;
    int best_inliers = inliers();
    int candidates[8];
    int c_n = 0;
    for (int i = 0; i < n && c_n < 8; ++i) {
      if (valid[i]) candidates[c_n++] = i;
    }
    for (int ia = 0; ia < c_n; ++ia) {
      for (int ib = ia + 1; ib < c_n; ++ib) {
        for (int ic = ib + 1; ic < c_n; ++ic) {
          const int a = candidates[ia], b = candidates[ib], c = candidates[ic];
          for (int i = 0; i < n; ++i) w[i] = (i == a || i == b || i == c) ? 1 : 0;
          Rigid trial;
          if (!FitWeighted(p, q, w, n, trial)) continue;
          residuals(trial);
          for (int i = 0; i < n; ++i) w[i] = residual[i] <= o.outlier_mm ? 1 : 0;
          if (!FitWeighted(p, q, w, n, trial)) continue;
          residuals(trial);
          const int k = inliers();
          if (k > best_inliers) best = trial, best_inliers = k;
        }
      }
    }
    pose = best;
    residuals(pose);
  }
  out = pose;
  return true;
}

HeadPose ToPose(const Rigid& r) {
  Quaterniond q(r.r);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return {{q.w(), q.x(), q.y(), q.z()}, {r.t[0], r.t[1], r.t[2]}};
}

Rigid FromPose(const HeadPose& p) {
  Rigid r;
  r.r = Quaterniond(p.q[0], p.q[1], p.q[2], p.q[3]).normalized().toRotationMatrix();
  r.t = Vector3d(p.t[0], p.t[1], p.t[2]);
  return r;
}

HeadPose Interpolate(const HeadPose& a, const HeadPose& b, double s) {
  const Quaterniond qa(a.q[0], a.q[1], a.q[2], a.q[3]);
  const Quaterniond qb(b.q[0], b.q[1], b.q[2], b.q[3]);
  const Quaterniond q = qa.slerp(s, qb).normalized();
  HeadPose out{{q.w(), q.x(), q.y(), q.z()}, {}};
  for (int k = 0; k < 3; ++k) out.t[k] = (1 - s) * a.t[k] + s * b.t[k];
  return out;
}

// The robust spread of a sample: 1.4826 × median absolute deviation.
double RobustSpread(std::vector<double>& v) {
  if (v.size() < 8) return std::numeric_limits<double>::infinity();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  const double median = *mid;
  for (double& x : v) x = std::abs(x - median);
  std::nth_element(v.begin(), mid, v.end());
  return 1.4826 * *mid;
}

// The markers every take has, in the first take's order, and where each take has them.
struct SharedMarkers {
  std::vector<std::string> names;
  std::vector<std::vector<int>> where;  // per take, per shared marker: its index in the take
};

SharedMarkers FindSharedMarkers(const std::vector<const devices::Take*>& takes) {
  SharedMarkers shared;
  shared.where.resize(takes.size());
  for (const std::string& name : takes[0]->layout.names) {
    bool everywhere = true;
    for (const devices::Take* t : takes) everywhere = everywhere && t->layout.Find(name);
    if (!everywhere) continue;
    shared.names.push_back(name);
    for (size_t k = 0; k < takes.size(); ++k) {
      shared.where[k].push_back(*takes[k]->layout.Find(name));
    }
  }
  return shared;
}

// Every `step`-th frame of all the takes (counted over the takes in order), shared markers × 3
// floats each.
struct Samples {
  std::vector<float> xyz;
  int64_t n = 0;  // frames
  int m = 0;      // markers
  const float* at(int64_t s, int i) const { return xyz.data() + (s * m + i) * 3; }
};

Samples SampleFrames(const std::vector<const devices::Take*>& takes,
                     const SharedMarkers& shared,
                     int64_t step) {
  Samples out;
  out.m = static_cast<int>(shared.names.size());
  int64_t global = 0;
  for (size_t k = 0; k < takes.size(); ++k) {
    const devices::Take& t = *takes[k];
    for (int64_t f = 0; f < t.frames(); ++f, ++global) {
      if (global % step != 0) continue;
      const float* row = t.frame(f);
      for (int i = 0; i < out.m; ++i) {
        const float* x = row + 3 * shared.where[k][static_cast<size_t>(i)];
        out.xyz.insert(out.xyz.end(), x, x + 3);
      }
      ++out.n;
    }
  }
  return out;
}

// The robust spread of every pair of markers' distance over the samples (infinite for a pair
// seen together too rarely).
struct PairSpreads {
  std::vector<double> values;
  int m = 0;
  double operator()(int i, int j) const { return values[static_cast<size_t>(i * m + j)]; }
};

PairSpreads MeasurePairSpreads(const Samples& samples) {
  const int m = samples.m;
  PairSpreads spread{std::vector<double>(static_cast<size_t>(m) * static_cast<size_t>(m),
                                         std::numeric_limits<double>::infinity()),
                     m};
  std::vector<double> d;
  d.reserve(static_cast<size_t>(samples.n));
  for (int i = 0; i < m; ++i) {
    for (int j = i + 1; j < m; ++j) {
      d.clear();
      for (int64_t s = 0; s < samples.n; ++s) {
        const float* a = samples.at(s, i);
        const float* b = samples.at(s, j);
        if (!Present(a) || !Present(b)) continue;
        const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
        d.push_back(std::sqrt(dx * dx + dy * dy + dz * dz));
      }
      const double v = RobustSpread(d);
      spread.values[static_cast<size_t>(i * m + j)] =
          spread.values[static_cast<size_t>(j * m + i)] = v;
    }
  }
  return spread;
}

// The largest distance between two of `members` in the first sample that shows both.
double GroupExtent(const Samples& samples, const std::vector<int>& members) {
  double extent = 0;
  for (int a : members) {
    for (int b : members) {
      for (int64_t s = 0; s < samples.n; ++s) {
        const float* p = samples.at(s, a);
        const float* q = samples.at(s, b);
        if (!Present(p) || !Present(q)) continue;
        const double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2];
        extent = std::max(extent, std::sqrt(dx * dx + dy * dy + dz * dz));
        break;
      }
    }
  }
  return extent;
}

// Groups of markers that keep their distances (every pair's spread within `limit`): each grown
// greedily from the steadiest pair of markers not yet in a group. Several can exist (cheeks that
// a smile lifts together stay a rigid group too); the skull's is the one most markers belong to,
// with the widest extent to break ties.
std::vector<int> SkullGroup(const Samples& samples, const PairSpreads& pair, double limit) {
  const int m = samples.m;
  std::vector<char> grouped(static_cast<size_t>(m), 0);
  std::vector<int> set;
  double set_extent = 0;
  for (int group = 0; group < 16; ++group) {
    int sa = -1, sb = -1;
    double best_pair = limit;
    for (int i = 0; i < m; ++i) {
      for (int j = i + 1; j < m; ++j) {
        if (grouped[static_cast<size_t>(i)] || grouped[static_cast<size_t>(j)]) continue;
        if (pair(i, j) <= best_pair) best_pair = pair(i, j), sa = i, sb = j;
      }
    }
    if (sa < 0) break;
    std::vector<int> members = {sa, sb};
    for (;;) {
      int best = -1;
      double best_worst = std::numeric_limits<double>::infinity();
      for (int c = 0; c < m; ++c) {
        if (grouped[static_cast<size_t>(c)] ||
            std::find(members.begin(), members.end(), c) != members.end()) {
          continue;
        }
        double worst = 0;
        for (int x : members) worst = std::max(worst, pair(c, x));
        if (worst < best_worst) best_worst = worst, best = c;
      }
      if (best < 0 || best_worst > limit) break;
      members.push_back(best);
    }
    for (int x : members) grouped[static_cast<size_t>(x)] = 1;
    const double extent = GroupExtent(samples, members);
    if (members.size() > set.size() || (members.size() == set.size() && extent > set_extent)) {
      set = members;
      set_extent = extent;
    }
  }
  return set;
}

// The group's `most` most often seen markers, the steadiest first among equals.
std::vector<int> SteadiestOf(const std::vector<int>& set,
                             const Samples& samples,
                             const PairSpreads& pair,
                             int most) {
  if (static_cast<int>(set.size()) <= most) return set;
  std::vector<std::pair<double, int>> rank;
  for (int i : set) {
    int64_t missing = 0;
    for (int64_t s = 0; s < samples.n; ++s) missing += Present(samples.at(s, i)) ? 0 : 1;
    double total = 0;
    for (int j : set) total += j == i ? 0 : pair(i, j);
    // Missing in more than 1 % of the frames counts before any spread.
    const double often =
        static_cast<double>(missing) > 0.01 * static_cast<double>(samples.n) ? 1e6 : 0;
    rank.push_back({often + total, i});
  }
  std::sort(rank.begin(), rank.end());
  std::vector<int> kept;
  for (int k = 0; k < most; ++k) kept.push_back(rank[static_cast<size_t>(k)].second);
  return kept;
}

// The rigid markers' mean shape by generalized Procrustes analysis over the sampled frames that
// see at least three of them, placed where the frame that sees most of them has them. Also the
// number of frames used.
Result<std::pair<std::vector<Vector3d>, int>> MeanShape(const Samples& samples,
                                                        const std::vector<int>& set,
                                                        const std::vector<std::string>& rigid,
                                                        int iterations) {
  const int64_t n = samples.n;
  const int r = static_cast<int>(set.size());
  std::vector<Vector3d> obs(static_cast<size_t>(n * r));
  std::vector<char> seen(static_cast<size_t>(n * r));
  std::vector<int64_t> usable;
  int64_t start = -1;
  int start_seen = 0;
  for (int64_t s = 0; s < n; ++s) {
    int k = 0;
    for (int i = 0; i < r; ++i) {
      const float* x = samples.at(s, set[static_cast<size_t>(i)]);
      const bool ok = Present(x);
      seen[static_cast<size_t>(s * r + i)] = ok;
      if (ok) obs[static_cast<size_t>(s * r + i)] = Vector3d(x[0], x[1], x[2]), ++k;
    }
    if (k >= 3) usable.push_back(s);
    if (k > start_seen) start_seen = k, start = s;
  }
  if (start_seen < r) {
    return Status::Error("head model: no sampled frame shows all " + std::to_string(r) +
                         " rigid markers");
  }
  std::vector<Vector3d> mean(obs.begin() + start * r, obs.begin() + (start + 1) * r);
  const std::vector<Vector3d> first = mean;
  PoseFitOptions fit;
  std::vector<Vector3d> sum(static_cast<size_t>(r));
  std::vector<double> weight(static_cast<size_t>(r));
  double residual[kMaxRigid];
  bool valid[kMaxRigid];
  for (int it = 0; it < iterations; ++it) {
    std::fill(sum.begin(), sum.end(), Vector3d::Zero());
    std::fill(weight.begin(), weight.end(), 0.0);
    for (int64_t s : usable) {
      for (int i = 0; i < r; ++i) valid[i] = seen[static_cast<size_t>(s * r + i)];
      Rigid pose;
      if (!FitRobust(mean.data(),
                     &obs[static_cast<size_t>(s * r)],
                     valid,
                     r,
                     nullptr,
                     fit,
                     pose,
                     residual)) {
        continue;
      }
      for (int i = 0; i < r; ++i) {
        if (!valid[i] || residual[i] > fit.outlier_mm) continue;
        // Into the mean's coordinates.
        sum[static_cast<size_t>(i)] +=
            pose.r.transpose() * (obs[static_cast<size_t>(s * r + i)] - pose.t);
        weight[static_cast<size_t>(i)] += 1;
      }
    }
    std::vector<Vector3d> next(static_cast<size_t>(r));
    for (int i = 0; i < r; ++i) {
      if (weight[static_cast<size_t>(i)] == 0) {
        return Status::Error("head model: rigid marker \"" + rigid[static_cast<size_t>(i)] +
                             "\" fits no sampled frame");
      }
      next[static_cast<size_t>(i)] = sum[static_cast<size_t>(i)] / weight[static_cast<size_t>(i)];
    }
    // Keep the shape where the first frame put it (GPA fixes the shape, not its placement).
    double ones[kMaxRigid];
    std::fill(ones, ones + r, 1.0);
    Rigid back;
    if (FitWeighted(next.data(), first.data(), ones, r, back)) {
      for (Vector3d& v : next) v = back.r * v + back.t;
    }
    mean = next;
  }
  return std::pair{std::move(mean), static_cast<int>(usable.size())};
}

// The origin among the rigid markers: the one asked for, or the steadiest (least total spread to
// the others).
Result<int> ChooseOrigin(const std::vector<int>& set,
                         const std::vector<std::string>& rigid,
                         const PairSpreads& pair,
                         const std::string& asked) {
  const int r = static_cast<int>(set.size());
  if (!asked.empty()) {
    for (int i = 0; i < r; ++i) {
      if (rigid[static_cast<size_t>(i)] == asked) return i;
    }
    return Status::Error("head model: origin marker \"" + asked +
                         "\" is not one of the rigid markers");
  }
  int origin = -1;
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < r; ++i) {
    double total_spread = 0;
    for (int j = 0; j < r; ++j) {
      if (j != i) total_spread += pair(set[static_cast<size_t>(i)], set[static_cast<size_t>(j)]);
    }
    if (total_spread < best) best = total_spread, origin = i;
  }
  return origin;
}

}  // namespace

Status HeadModelOptions::Check() const {
  if (max_frames < 10) {
    return Status::Error("HeadModelOptions.max_frames must be at least 10, got " +
                         std::to_string(max_frames));
  }
  if (min_rigid < 3 || max_rigid < min_rigid || max_rigid > kMaxRigid) {
    return Status::Error(
        "HeadModelOptions needs 3 <= min_rigid <= max_rigid <= " + std::to_string(kMaxRigid) +
        ", got " + std::to_string(min_rigid) + " and " + std::to_string(max_rigid));
  }
  if (!(rigid_ratio >= 1) || !(rigid_floor_mm >= 0) || !(max_spread_mm > 0)) {
    return Status::Error(
        "HeadModelOptions.rigid_ratio must be >= 1, rigid_floor_mm >= 0, max_spread_mm > 0");
  }
  if (gpa_iterations < 1) return Status::Error("HeadModelOptions.gpa_iterations must be >= 1");
  return Status::Ok();
}

Status PoseFitOptions::Check() const {
  if (!(scale_mm > 0) || !(outlier_mm > 0)) {
    return Status::Error("PoseFitOptions.scale_mm and outlier_mm must be positive");
  }
  if (max_iterations < 1) return Status::Error("PoseFitOptions.max_iterations must be >= 1");
  if (min_markers < 3) {
    return Status::Error("PoseFitOptions.min_markers must be at least 3, got " +
                         std::to_string(min_markers));
  }
  return Status::Ok();
}

std::string HeadModel::ToJson() const {
  nlohmann::json j;
  j["rigid"] = rigid;
  j["reference"] = reference;
  j["spread_mm"] = spread_mm;
  j["origin"] = origin;
  j["frames_used"] = frames_used;
  if (!actors.empty()) j["actors"] = actors;
  return j.dump();
}

Result<HeadModel> HeadModel::FromJson(const std::string& text) {
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    HeadModel m;
    m.rigid = j.at("rigid").get<std::vector<std::string>>();
    m.reference = j.at("reference").get<std::vector<std::array<double, 3>>>();
    m.spread_mm = j.at("spread_mm").get<std::vector<double>>();
    m.origin = j.at("origin").get<std::string>();
    const nlohmann::json& used = j.at("frames_used");
    if (!used.is_number_integer() || used.get<int64_t>() < 0 ||
        used.get<int64_t>() > std::numeric_limits<int>::max()) {
      return Status::Error("head model: frames_used must be a count of frames, found " +
                           used.dump().substr(0, 40));
    }
    m.frames_used = used.get<int>();
    if (m.rigid.size() < 3 || m.reference.size() != m.rigid.size() ||
        m.spread_mm.size() != m.rigid.size() || m.rigid.size() > kMaxRigid) {
      return Status::Error("head model: needs 3 to " + std::to_string(kMaxRigid) +
                           " rigid markers, each with a reference position and a spread");
    }
    if (j.contains("actors")) {
      m.actors = j.at("actors").get<std::map<std::string, std::vector<std::array<double, 3>>>>();
      for (const auto& [actor, shape] : m.actors) {
        if (shape.size() != m.rigid.size()) {
          return Status::Error("head model: actor \"" + actor + "\" has " +
                               std::to_string(shape.size()) + " reference positions for " +
                               std::to_string(m.rigid.size()) + " rigid markers");
        }
      }
    }
    return m;
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(std::string("head model: ") + e.what());
  }
}

namespace {

// The takes by actor, in the order each named actor first appears; takes of no actor ("") go
// with the first named one's (or make the one group when no take names its actor). `names`:
// each group's actor.
std::vector<std::vector<const devices::Take*>> ByActor(
    const std::vector<const devices::Take*>& takes, std::vector<std::string>& names) {
  names.clear();
  for (const devices::Take* t : takes) {
    if (!t->meta.actor.empty() &&
        std::find(names.begin(), names.end(), t->meta.actor) == names.end()) {
      names.push_back(t->meta.actor);
    }
  }
  if (names.empty()) names.push_back("");
  std::vector<std::vector<const devices::Take*>> groups(names.size());
  for (const devices::Take* t : takes) {
    const auto at = std::find(names.begin(), names.end(), t->meta.actor);
    groups[at == names.end() ? 0 : static_cast<size_t>(at - names.begin())].push_back(t);
  }
  return groups;
}

// The markers of `takes` of their own, as SharedMarkers over `names` (a subset of `shared`).
SharedMarkers Subset(const SharedMarkers& shared,
                     const std::vector<const devices::Take*>& all,
                     const std::vector<const devices::Take*>& takes) {
  SharedMarkers out;
  out.names = shared.names;
  for (const devices::Take* t : takes) {
    const size_t k = static_cast<size_t>(std::find(all.begin(), all.end(), t) - all.begin());
    out.where.push_back(shared.where[k]);
  }
  return out;
}

// Per pair, the largest of the groups' spreads (a pair a group sees too rarely counts where
// others see it): rigid only where it is rigid on every face.
PairSpreads LargestSpreads(const std::vector<PairSpreads>& groups) {
  PairSpreads out = groups.front();
  for (size_t v = 0; v < out.values.size(); ++v) {
    double worst = -1;
    for (const PairSpreads& g : groups) {
      if (std::isfinite(g.values[v])) worst = std::max(worst, g.values[v]);
    }
    out.values[v] = worst >= 0 ? worst : std::numeric_limits<double>::infinity();
  }
  return out;
}

// `shape` turned and moved rigidly onto `onto` (the same markers), then shifted so that marker
// `origin` is at (0, 0, 0).
std::vector<std::array<double, 3>> PlacedOnto(std::vector<Vector3d> shape,
                                              const std::vector<Vector3d>* onto,
                                              size_t origin) {
  const int r = static_cast<int>(shape.size());
  if (onto != nullptr) {
    double ones[kMaxRigid];
    std::fill(ones, ones + r, 1.0);
    Rigid fit;
    if (FitWeighted(shape.data(), onto->data(), ones, r, fit)) {
      for (Vector3d& v : shape) v = fit.r * v + fit.t;
    }
  }
  std::vector<std::array<double, 3>> out;
  for (const Vector3d& x : shape) {
    const Vector3d v = x - shape[origin];
    out.push_back({v[0], v[1], v[2]});
  }
  return out;
}

std::vector<Vector3d> Points(const std::vector<std::array<double, 3>>& shape) {
  std::vector<Vector3d> out;
  for (const auto& p : shape) out.emplace_back(p[0], p[1], p[2]);
  return out;
}

}  // namespace

Result<HeadModel> BuildHeadModel(const std::vector<const devices::Take*>& takes,
                                 const HeadModelOptions& o) {
  EFASE_RETURN_IF_ERROR(o.Check());
  if (takes.empty()) return Status::Error("head model: no takes");
  const SharedMarkers shared = FindSharedMarkers(takes);
  const int m = static_cast<int>(shared.names.size());
  if (m < o.min_rigid) {
    return Status::Error("head model: the takes share " + std::to_string(m) +
                         " markers, fewer than the " + std::to_string(o.min_rigid) +
                         " a head pose needs");
  }
  int64_t total = 0;
  for (const devices::Take* t : takes) total += t->frames();
  if (total == 0) return Status::Error("head model: the takes have no frames");
  const int64_t step = std::max<int64_t>(1, total / o.max_frames);
  const Samples samples = SampleFrames(takes, shared, step);
  // Each actor's frames apart: distances within one face, and a shape of their own.
  std::vector<std::string> names;
  const std::vector<std::vector<const devices::Take*>> actors = ByActor(takes, names);
  std::vector<Samples> own;
  std::vector<PairSpreads> spreads;
  for (const std::vector<const devices::Take*>& group : actors) {
    own.push_back(actors.size() == 1 ? samples
                                     : SampleFrames(group, Subset(shared, takes, group), step));
    spreads.push_back(MeasurePairSpreads(own.back()));
  }
  const PairSpreads pair = LargestSpreads(spreads);
  double seed = std::numeric_limits<double>::infinity();
  for (int i = 0; i < m; ++i) {
    for (int j = i + 1; j < m; ++j) seed = std::min(seed, pair(i, j));
  }
  if (!std::isfinite(seed)) {
    return Status::Error("head model: no two markers are seen together often enough");
  }
  const double limit = std::min(o.max_spread_mm, std::max(o.rigid_ratio * seed, o.rigid_floor_mm));
  const std::vector<int> set =
      SteadiestOf(SkullGroup(samples, pair, limit), samples, pair, o.max_rigid);
  if (static_cast<int>(set.size()) < o.min_rigid) {
    return Status::Error("head model: only " + std::to_string(set.size()) +
                         " markers move rigidly together (distance spread within " +
                         std::to_string(limit) + " mm); a head pose needs " +
                         std::to_string(o.min_rigid));
  }
  HeadModel model;
  for (int i : set) {
    model.rigid.push_back(shared.names[static_cast<size_t>(i)]);
    double worst = 0;
    for (int j : set) {
      if (j != i) worst = std::max(worst, pair(i, j));
    }
    model.spread_mm.push_back(worst);
  }
  const Result<int> origin = ChooseOrigin(set, model.rigid, pair, o.origin);
  if (!origin.ok()) return origin.status();
  model.origin = model.rigid[static_cast<size_t>(*origin)];
  // The first actor's shape is the head frame; every other actor's is turned onto it. An actor
  // whose frames never show every rigid marker at once keeps to the first one's shape.
  std::vector<Vector3d> first;
  for (size_t g = 0; g < actors.size(); ++g) {
    auto shape = MeanShape(own[g], set, model.rigid, o.gpa_iterations);
    if (!shape.ok()) {
      if (g == 0) {
        return names[0].empty() ? shape.status()
                                : shape.status().WithContext("actor \"" + names[0] + "\"");
      }
      continue;
    }
    if (g == 0) first = shape->first;
    std::vector<std::array<double, 3>> placed =
        PlacedOnto(shape->first, g == 0 ? nullptr : &first, static_cast<size_t>(*origin));
    if (g == 0) model.reference = placed;
    if (!names[g].empty()) model.actors[names[g]] = std::move(placed);
    model.frames_used += shape->second;
  }
  return model;
}

Status AddActorShape(HeadModel& model,
                     const std::string& actor,
                     const std::vector<const devices::Take*>& takes,
                     const HeadModelOptions& o) {
  EFASE_RETURN_IF_ERROR(o.Check());
  const int r = static_cast<int>(model.rigid.size());
  if (takes.empty() || r < 3 || model.reference.size() != model.rigid.size()) {
    return Status::Error("head model: no takes, or a model without its rigid markers");
  }
  SharedMarkers rigid;
  rigid.names = model.rigid;
  int64_t total = 0;
  for (const devices::Take* t : takes) {
    std::vector<int> where;
    for (const std::string& name : model.rigid) {
      const std::optional<int> at = t->layout.Find(name);
      if (!at) {
        return Status::Error("actor \"" + actor + "\": rigid marker \"" + name +
                             "\" of the head model is not in take \"" + t->meta.id + "\"");
      }
      where.push_back(*at);
    }
    rigid.where.push_back(std::move(where));
    total += t->frames();
  }
  const Samples samples = SampleFrames(takes, rigid, std::max<int64_t>(1, total / o.max_frames));
  std::vector<int> set(static_cast<size_t>(r));
  std::iota(set.begin(), set.end(), 0);
  auto shape = MeanShape(samples, set, model.rigid, o.gpa_iterations);
  if (!shape.ok()) return shape.status().WithContext("actor \"" + actor + "\"");
  const size_t origin = static_cast<size_t>(
      std::find(model.rigid.begin(), model.rigid.end(), model.origin) - model.rigid.begin());
  if (origin >= model.rigid.size()) return Status::Error("head model: its origin is not rigid");
  const std::vector<Vector3d> onto = Points(model.reference);
  model.actors[actor] = PlacedOnto(shape->first, &onto, origin);
  return Status::Ok();
}

const std::vector<std::array<double, 3>>& HeadModel::ReferenceOf(const std::string& actor) const {
  auto it = actors.find(actor);
  return it != actors.end() ? it->second : reference;
}

namespace {

// Frames without a pose of their own (`fitted` 0): interpolated between the fitted ones around
// them, each run recorded as an edit.
void InterpolateMissingPoses(const std::vector<char>& fitted,
                             std::vector<HeadPose>& poses,
                             std::vector<SampleEdit>& edits,
                             PoseFitStats& st) {
  const int64_t frames = static_cast<int64_t>(poses.size());
  for (int64_t f = 0; f < frames;) {
    if (fitted[static_cast<size_t>(f)]) {
      ++f;
      continue;
    }
    int64_t end = f;
    while (end < frames && !fitted[static_cast<size_t>(end)]) ++end;
    const int64_t before = f - 1;
    for (int64_t g = f; g < end; ++g) {
      if (before < 0) {
        poses[static_cast<size_t>(g)] = poses[static_cast<size_t>(end)];
      } else if (end >= frames) {
        poses[static_cast<size_t>(g)] = poses[static_cast<size_t>(before)];
      } else {
        const double s = static_cast<double>(g - before) / static_cast<double>(end - before);
        poses[static_cast<size_t>(g)] =
            Interpolate(poses[static_cast<size_t>(before)], poses[static_cast<size_t>(end)], s);
      }
    }
    edits.push_back({EditKind::kPoseInterpolated, -1, -1, f, end - 1});
    st.interpolated += end - f;
    f = end;
  }
}

// Every marker of the take into head coordinates by its frame's pose (a missing one stays NaN).
void IntoHeadCoordinates(const devices::Take& take,
                         const std::vector<HeadPose>& poses,
                         FloatBuffer& head) {
  const int64_t frames = take.frames();
  const int markers = take.markers();
  head.resize(take.xyz.size());
  for (int64_t f = 0; f < frames; ++f) {
    const Rigid pose = FromPose(poses[static_cast<size_t>(f)]);
    const Eigen::Matrix3f rt = pose.r.transpose().cast<float>();
    const Eigen::Vector3f t = pose.t.cast<float>();
    const float* in = take.frame(f);
    float* out = head.data() + f * 3 * markers;
    for (int i = 0; i < markers; ++i) {
      const float* x = in + 3 * i;
      float* y = out + 3 * i;
      if (!Present(x)) {
        y[0] = y[1] = y[2] = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      const Eigen::Vector3f v = rt * (Eigen::Vector3f(x[0], x[1], x[2]) - t);
      y[0] = v[0], y[1] = v[1], y[2] = v[2];
    }
  }
}

}  // namespace

Result<std::vector<HeadPose>> RemoveHeadMotion(const devices::Take& take,
                                               const HeadModel& model,
                                               const PoseFitOptions& o,
                                               FloatBuffer& head,
                                               std::vector<SampleEdit>& edits,
                                               PoseFitStats* stats) {
  EFASE_RETURN_IF_ERROR(o.Check());
  const int r = static_cast<int>(model.rigid.size());
  const std::vector<std::array<double, 3>>& reference = model.ReferenceOf(take.meta.actor);
  if (r < 3 || r > kMaxRigid || reference.size() != model.rigid.size()) {
    return Status::Error("head model: needs 3 to " + std::to_string(kMaxRigid) +
                         " rigid markers with reference positions");
  }
  int index[kMaxRigid];
  Vector3d ref[kMaxRigid];
  for (int i = 0; i < r; ++i) {
    const std::optional<int> at = take.layout.Find(model.rigid[static_cast<size_t>(i)]);
    if (!at) {
      return Status::Error("rigid marker \"" + model.rigid[static_cast<size_t>(i)] +
                           "\" of the head model is not in the take");
    }
    index[i] = *at;
    const auto& p = reference[static_cast<size_t>(i)];
    ref[i] = Vector3d(p[0], p[1], p[2]);
  }
  const int64_t frames = take.frames();
  std::vector<HeadPose> poses(static_cast<size_t>(frames));
  std::vector<char> fitted(static_cast<size_t>(frames), 0);
  PoseFitStats st;
  double sq = 0;
  int64_t sq_n = 0;
  Vector3d obs[kMaxRigid];
  bool valid[kMaxRigid];
  double residual[kMaxRigid];
  std::optional<Rigid> previous;
  for (int64_t f = 0; f < frames; ++f) {
    const float* row = take.frame(f);
    int k = 0;
    for (int i = 0; i < r; ++i) {
      const float* x = row + 3 * index[i];
      valid[i] = Present(x);
      if (valid[i]) obs[i] = Vector3d(x[0], x[1], x[2]), ++k;
    }
    if (k < o.min_markers) continue;
    Rigid pose;
    if (!FitRobust(ref, obs, valid, r, previous ? &*previous : nullptr, o, pose, residual)) {
      continue;
    }
    int inliers = 0, outliers = 0;
    double frame_sq = 0;
    for (int i = 0; i < r; ++i) {
      if (!valid[i]) continue;
      if (residual[i] > o.outlier_mm) {
        ++outliers;
      } else {
        ++inliers;
        frame_sq += residual[i] * residual[i];
      }
    }
    if (inliers < o.min_markers) continue;  // counted with the interpolated frames instead
    st.outliers += outliers;
    sq += frame_sq;
    sq_n += inliers;
    poses[static_cast<size_t>(f)] = ToPose(pose);
    fitted[static_cast<size_t>(f)] = 1;
    previous = pose;
    ++st.fitted;
  }
  if (st.fitted == 0) {
    return Status::Error("no frame of the take shows " + std::to_string(o.min_markers) +
                         " of the head's rigid markers");
  }
  InterpolateMissingPoses(fitted, poses, edits, st);
  IntoHeadCoordinates(take, poses, head);
  st.rms_mm = sq_n > 0 ? std::sqrt(sq / static_cast<double>(sq_n)) : 0;
  if (stats != nullptr) *stats = st;
  return poses;
}

}  // namespace efase::ingest
