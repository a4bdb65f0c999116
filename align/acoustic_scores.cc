#include "align/acoustic_scores.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Core>

namespace efase::align {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr int kDims = AcousticModel::kStreamDims;
// Densities further than this below the best of their codebook (natural log) add nothing that
// float precision keeps.
constexpr float kDensityRange = 30.f;

// For stream `stream`, the features as rows [x, x², 1] (frames × 27).
RowMatrix StreamRows(const Features& features, int stream) {
  RowMatrix a(features.frames, 2 * kDims + 1);
  for (int t = 0; t < features.frames; ++t) {
    const float* x = features.values.data() + static_cast<size_t>(t) * AcousticModel::kFeatureDims +
                     stream * kDims;
    for (int d = 0; d < kDims; ++d) {
      a(t, d) = x[d];
      a(t, kDims + d) = x[d] * x[d];
    }
    a(t, 2 * kDims) = 1.f;
  }
  return a;
}

// The log density of every Gaussian of `codebooks` in `stream` is [x, x², 1] times its column
// [μ/σ², −1/(2σ²), −½ Σ (μ²/σ² + log 2πσ²)].
Eigen::MatrixXf GaussianColumns(const AcousticModel& model,
                                const std::vector<int>& codebooks,
                                int stream) {
  const int k_count = model.densities();
  Eigen::MatrixXf b(2 * kDims + 1, static_cast<Eigen::Index>(codebooks.size()) * k_count);
  for (size_t c = 0; c < codebooks.size(); ++c) {
    for (int k = 0; k < k_count; ++k) {
      const size_t base =
          ((static_cast<size_t>(codebooks[c]) * AcousticModel::kStreams + stream) * k_count + k) *
          kDims;
      double constant = 0;
      const Eigen::Index col = static_cast<Eigen::Index>(c) * k_count + k;
      for (int d = 0; d < kDims; ++d) {
        const double mu = model.means()[base + d], var = model.variances()[base + d];
        b(d, col) = static_cast<float>(mu / var);
        b(kDims + d, col) = static_cast<float>(-0.5 / var);
        constant += mu * mu / var + std::log(2 * std::numbers::pi * var);
      }
      b(2 * kDims, col) = static_cast<float>(-0.5 * constant);
    }
  }
  return b;
}

}  // namespace

SenoneScores ScoreSenones(const AcousticModel& model,
                          const Features& features,
                          const std::vector<int>& senones) {
  SenoneScores out;
  out.senones = senones;
  out.frames = features.frames;
  const int n = static_cast<int>(senones.size());
  out.values.assign(static_cast<size_t>(features.frames) * n, 0.f);
  if (features.frames == 0 || n == 0) return out;

  // The codebooks needed, and each one's senone columns.
  std::vector<int> codebooks;
  std::vector<std::vector<int>> columns(model.phone_count());
  for (int j = 0; j < n; ++j) {
    EFASE_CHECK(senones[j] >= 0 && senones[j] < model.senone_count()) << "senone " << senones[j];
    const int cb = model.SenoneCodebook(senones[j]);
    if (columns[cb].empty()) codebooks.push_back(cb);
    columns[cb].push_back(j);
  }
  const int k_count = model.densities();
  for (int stream = 0; stream < AcousticModel::kStreams; ++stream) {
    const RowMatrix a = StreamRows(features, stream);
    const Eigen::MatrixXf columns_all = GaussianColumns(model, codebooks, stream);
    for (size_t c = 0; c < codebooks.size(); ++c) {
      // One codebook at a time: frames × K, not frames × all densities (a long take's whole
      // matrix would be hundreds of MB).
      const RowMatrix block =
          a * columns_all.middleCols(static_cast<Eigen::Index>(c) * k_count, k_count);
      const std::vector<int>& cols = columns[codebooks[c]];
      Eigen::MatrixXf w(k_count, static_cast<Eigen::Index>(cols.size()));
      for (size_t j = 0; j < cols.size(); ++j) {
        const float* weights =
            model.mixture_weights().data() +
            (static_cast<size_t>(senones[cols[j]]) * AcousticModel::kStreams + stream) * k_count;
        for (int k = 0; k < k_count; ++k) w(k, static_cast<Eigen::Index>(j)) = weights[k];
      }
      Eigen::VectorXf best = block.rowwise().maxCoeff();
      RowMatrix e(features.frames, k_count);
      for (int t = 0; t < features.frames; ++t) {
        for (int k = 0; k < k_count; ++k) {
          const float v = block(t, k) - best(t);
          e(t, k) = v < -kDensityRange ? 0.f : std::exp(v);
        }
      }
      const RowMatrix s = e * w;  // frames × senones of this codebook
      for (int t = 0; t < features.frames; ++t) {
        float* row = out.values.data() + static_cast<size_t>(t) * n;
        for (size_t j = 0; j < cols.size(); ++j) {
          row[cols[j]] += best(t) + std::log(std::max(s(t, static_cast<Eigen::Index>(j)), 1e-30f));
        }
      }
    }
  }
  return out;
}

}  // namespace efase::align
