#pragma once

#include <array>
#include <cmath>
#include <random>

namespace efase::sim {

// A smooth random signal: three sinusoids of `low_hz`..`high_hz` whose amplitudes add up to
// `peak`.
class SmoothSignal {
 public:
  SmoothSignal(double peak, std::mt19937_64& rng, double low_hz = 0.08, double high_hz = 0.7) {
    std::uniform_real_distribution<double> freq(low_hz, high_hz), phase(0, 2 * M_PI),
        share(0.2, 1.0);
    double total = 0;
    for (auto& c : parts_) {
      c = {freq(rng), phase(rng), share(rng)};
      total += c[2];
    }
    for (auto& c : parts_) c[2] *= peak / total;
  }
  double At(double t) const {
    double v = 0;
    for (const auto& c : parts_) v += c[2] * std::sin(2 * M_PI * c[0] * t + c[1]);
    return v;
  }

 private:
  std::array<std::array<double, 3>, 3> parts_{};
};

// A smooth bump: 1 at `center`, falling to 0 at `half_width` either side (a raised cosine).
inline double Bump(double t, double center, double half_width) {
  const double x = (t - center) / half_width;
  return std::fabs(x) >= 1 ? 0.0 : 0.5 * (1 + std::cos(M_PI * x));
}

}  // namespace efase::sim
