#include "tests/ingest/session_metrics.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <Eigen/Geometry>

#include "sim/face.h"

namespace efase::ingest::testing {

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double at = p / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(at));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (at - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

double Rms(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return v.empty() ? NAN : std::sqrt(s / static_cast<double>(v.size()));
}

namespace {
Eigen::Matrix3d Rotation(const HeadPose& p) {
  return Eigen::Quaterniond(p.q[0], p.q[1], p.q[2], p.q[3]).normalized().toRotationMatrix();
}
Eigen::Matrix3d NearestRotation(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) d(2, 2) = -1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}
}  // namespace

std::vector<double> RotationErrorsDeg(const std::vector<const std::vector<HeadPose>*>& estimated,
                                      const std::vector<const std::vector<HeadPose>*>& truth) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (size_t k = 0; k < estimated.size(); ++k) {
    for (size_t f = 0; f < estimated[k]->size(); ++f) {
      sum += Rotation((*truth[k])[f]).transpose() * Rotation((*estimated[k])[f]);
    }
  }
  const Eigen::Matrix3d g = NearestRotation(sum);
  std::vector<double> errors;
  for (size_t k = 0; k < estimated.size(); ++k) {
    for (size_t f = 0; f < estimated[k]->size(); ++f) {
      const Eigen::Matrix3d e =
          Rotation((*truth[k])[f]).transpose() * Rotation((*estimated[k])[f]) * g.transpose();
      errors.push_back(Eigen::AngleAxisd(e).angle() * 180.0 / M_PI);
    }
  }
  return errors;
}

Alignment AlignToTruth(const std::vector<const FloatBuffer*>& estimated,
                       const devices::MarkerLayout& layout,
                       const std::vector<const devices::Take*>& truth) {
  // Kabsch over every 7th frame of the reliable markers.
  std::vector<Eigen::Vector3d> p, q;
  for (size_t k = 0; k < estimated.size(); ++k) {
    const devices::Take& t = *truth[k];
    const int64_t frames = t.frames();
    for (int m = 0; m < layout.size(); ++m) {
      if (!Reliable(layout.names[static_cast<size_t>(m)])) continue;
      const std::optional<int> tm = t.layout.Find(layout.names[static_cast<size_t>(m)]);
      if (!tm) continue;
      for (int64_t f = 0; f < frames; f += 7) {
        const float* a = estimated[k]->data() + (f * layout.size() + m) * 3;
        const float* b = t.frame(f) + 3 * *tm;
        if (std::isnan(a[0]) || std::isnan(b[0])) continue;
        p.emplace_back(a[0], a[1], a[2]);
        q.emplace_back(b[0], b[1], b[2]);
      }
    }
  }
  Eigen::Vector3d pc = Eigen::Vector3d::Zero(), qc = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) pc += p[i], qc += q[i];
  pc /= static_cast<double>(p.size());
  qc /= static_cast<double>(p.size());
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < p.size(); ++i) h += (p[i] - pc) * (q[i] - qc).transpose();
  const Eigen::Matrix3d r = NearestRotation(h).transpose();
  const Eigen::Vector3d t = qc - r * pc;
  Alignment a;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) a.r[i * 3 + j] = r(i, j);
    a.t[i] = t[i];
  }
  return a;
}

double ErrorMm(const Alignment& a,
               const FloatBuffer& estimated,
               const devices::MarkerLayout& layout,
               int64_t frame,
               int marker,
               const devices::Take& truth) {
  const std::optional<int> tm = truth.layout.Find(layout.names[static_cast<size_t>(marker)]);
  if (!tm) return NAN;
  const float* x = estimated.data() + (frame * layout.size() + marker) * 3;
  const float* y = truth.frame(frame) + 3 * *tm;
  if (std::isnan(x[0]) || std::isnan(y[0])) return NAN;
  double s = 0;
  for (int i = 0; i < 3; ++i) {
    const double v = a.r[i * 3] * x[0] + a.r[i * 3 + 1] * x[1] + a.r[i * 3 + 2] * x[2] + a.t[i];
    s += (v - y[i]) * (v - y[i]);
  }
  return std::sqrt(s);
}

bool Reliable(const std::string& name) {
  const sim::FaceModel& face = sim::DefaultFace();
  const int i = face.Index(name);
  if (i < 0) return false;
  const devices::MarkerRole role = face.markers[static_cast<size_t>(i)].role;
  return role == devices::MarkerRole::kFace || role == devices::MarkerRole::kRigid;
}

}  // namespace efase::ingest::testing
