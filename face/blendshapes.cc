#include "face/blendshapes.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <Eigen/Dense>

#include "base/text.h"

namespace efase::face {

const std::vector<std::string>& ArkitShapeNames() {
  static const std::vector<std::string> names = {"EyeBlinkLeft",
                                                 "EyeLookDownLeft",
                                                 "EyeLookInLeft",
                                                 "EyeLookOutLeft",
                                                 "EyeLookUpLeft",
                                                 "EyeSquintLeft",
                                                 "EyeWideLeft",
                                                 "EyeBlinkRight",
                                                 "EyeLookDownRight",
                                                 "EyeLookInRight",
                                                 "EyeLookOutRight",
                                                 "EyeLookUpRight",
                                                 "EyeSquintRight",
                                                 "EyeWideRight",
                                                 "JawForward",
                                                 "JawRight",
                                                 "JawLeft",
                                                 "JawOpen",
                                                 "MouthClose",
                                                 "MouthFunnel",
                                                 "MouthPucker",
                                                 "MouthRight",
                                                 "MouthLeft",
                                                 "MouthSmileLeft",
                                                 "MouthSmileRight",
                                                 "MouthFrownLeft",
                                                 "MouthFrownRight",
                                                 "MouthDimpleLeft",
                                                 "MouthDimpleRight",
                                                 "MouthStretchLeft",
                                                 "MouthStretchRight",
                                                 "MouthRollLower",
                                                 "MouthRollUpper",
                                                 "MouthShrugLower",
                                                 "MouthShrugUpper",
                                                 "MouthPressLeft",
                                                 "MouthPressRight",
                                                 "MouthLowerDownLeft",
                                                 "MouthLowerDownRight",
                                                 "MouthUpperUpLeft",
                                                 "MouthUpperUpRight",
                                                 "BrowDownLeft",
                                                 "BrowDownRight",
                                                 "BrowInnerUp",
                                                 "BrowOuterUpLeft",
                                                 "BrowOuterUpRight",
                                                 "CheekPuff",
                                                 "CheekSquintLeft",
                                                 "CheekSquintRight",
                                                 "NoseSneerLeft",
                                                 "NoseSneerRight",
                                                 "TongueOut"};
  return names;
}

int ArkitShapeIndex(std::string_view name) {
  const std::string lower = Lower(name);
  const std::vector<std::string>& names = ArkitShapeNames();
  for (size_t i = 0; i < names.size(); ++i) {
    if (Lower(names[i]) == lower) return static_cast<int>(i);
  }
  return -1;
}

Result<std::vector<double>> FitBlendshapeWeights(const BlendshapeSet& set,
                                                 const std::vector<float>& displacement) {
  const int k = static_cast<int>(set.names.size());
  const size_t rows = static_cast<size_t>(set.vertices) * 3;
  if (set.deltas.size() != rows * k || displacement.size() != rows) {
    return Status::Error("blendshapes: " + std::to_string(k) + " shapes of " +
                         std::to_string(set.vertices) + " vertices and a displacement of " +
                         std::to_string(displacement.size() / 3) + " do not agree");
  }
  // The normal equations are small (shapes × shapes): A^T A and A^T d once, then the active
  // set method works on them alone.
  const Eigen::Map<const Eigen::MatrixXf> a(set.deltas.data(), static_cast<Eigen::Index>(rows), k);
  const Eigen::Map<const Eigen::VectorXf> d(displacement.data(), static_cast<Eigen::Index>(rows));
  const Eigen::MatrixXd ata = (a.transpose() * a).cast<double>();
  const Eigen::VectorXd atd = (a.transpose() * d).cast<double>();
  Eigen::VectorXd x = Eigen::VectorXd::Zero(k);
  std::vector<bool> passive(k, false);
  const double tolerance = 1e-10 * std::max(1.0, ata.diagonal().maxCoeff());
  // Solves the passive set's unconstrained problem.
  const auto solve_passive = [&](Eigen::VectorXd& z) {
    std::vector<int> p;
    for (int i = 0; i < k; ++i) {
      if (passive[i]) p.push_back(i);
    }
    z = Eigen::VectorXd::Zero(k);
    if (p.empty()) return;
    Eigen::MatrixXd sub(p.size(), p.size());
    Eigen::VectorXd rhs(p.size());
    for (size_t r = 0; r < p.size(); ++r) {
      rhs(r) = atd(p[r]);
      for (size_t c = 0; c < p.size(); ++c) sub(r, c) = ata(p[r], p[c]);
    }
    const Eigen::VectorXd s = sub.ldlt().solve(rhs);
    for (size_t r = 0; r < p.size(); ++r) z(p[r]) = s(r);
  };
  for (int outer = 0; outer < 3 * k + 10; ++outer) {
    const Eigen::VectorXd gradient = atd - ata * x;  // the negative gradient
    int best = -1;
    for (int i = 0; i < k; ++i) {
      if (!passive[i] && gradient(i) > tolerance && (best < 0 || gradient(i) > gradient(best))) {
        best = i;
      }
    }
    if (best < 0) break;  // optimal: no shape would lower the error
    passive[best] = true;
    for (int inner = 0; inner < 3 * k + 10; ++inner) {
      Eigen::VectorXd z;
      solve_passive(z);
      bool feasible = true;
      for (int i = 0; i < k; ++i) feasible = feasible && (!passive[i] || z(i) > 0);
      if (feasible) {
        x = z;
        break;
      }
      // Step towards z until a weight reaches 0; that shape leaves the passive set.
      double alpha = 1;
      for (int i = 0; i < k; ++i) {
        if (passive[i] && z(i) <= 0) alpha = std::min(alpha, x(i) / (x(i) - z(i)));
      }
      x += alpha * (z - x);
      for (int i = 0; i < k; ++i) {
        if (passive[i] && x(i) <= 1e-12) {
          passive[i] = false;
          x(i) = 0;
        }
      }
    }
  }
  std::vector<double> w(k);
  for (int i = 0; i < k; ++i) w[i] = std::clamp(x(i), 0.0, 1.0);
  return w;
}

Result<std::string> WriteLiveLinkCsv(const std::vector<LiveLinkFrame>& frames, double rate_hz) {
  if (!(rate_hz > 0 && rate_hz <= 1000)) {
    return Status::Error("Live Link CSV: the frame rate must be in (0, 1000]");
  }
  std::string out = "Timecode,BlendShapeCount";
  for (const std::string& n : ArkitShapeNames()) out += "," + n;
  out +=
      ",HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,"
      "RightEyeRoll\n";
  const int per_second = static_cast<int>(std::lround(rate_hz));
  char cell[64];
  for (size_t f = 0; f < frames.size(); ++f) {
    const LiveLinkFrame& frame = frames[f];
    if (frame.weights.size() != ArkitShapeNames().size()) {
      return Status::Error("Live Link CSV: frame " + std::to_string(f) + " has " +
                           std::to_string(frame.weights.size()) + " weights, not 52");
    }
    // HH:MM:SS:FF.mmm: whole frames within the second, then the fraction of a frame.
    const double t = static_cast<double>(f) / rate_hz;
    const long long whole = static_cast<long long>(std::floor(t + 1e-9));
    const double in_second = (t - static_cast<double>(whole)) * per_second;
    const int ff = std::min(per_second - 1, static_cast<int>(std::floor(in_second + 1e-6)));
    const int fraction = std::clamp(static_cast<int>(std::lround((in_second - ff) * 1000)), 0, 999);
    std::snprintf(cell,
                  sizeof cell,
                  "%02lld:%02lld:%02lld:%02d.%03d",
                  whole / 3600,
                  whole / 60 % 60,
                  whole % 60,
                  ff,
                  fraction);
    out += cell;
    out += ",61";
    for (double w : frame.weights) {
      std::snprintf(cell, sizeof cell, ",%.6f", std::clamp(w, 0.0, 1.0));
      out += cell;
    }
    for (double r :
         {frame.head_yaw, frame.head_pitch, frame.head_roll, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0}) {
      std::snprintf(cell, sizeof cell, ",%.6f", r);
      out += cell;
    }
    out += "\n";
  }
  return out;
}

}  // namespace efase::face
