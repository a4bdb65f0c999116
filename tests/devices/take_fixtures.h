#pragma once

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "devices/take.h"

namespace efase::devices {

// A take with smooth, distinct values, every 7th sample missing, and `channels` analog channels
// at 4 samples per frame.
inline Take MakeTake(int markers, int64_t frames, int channels) {
  Take take;
  take.meta.rate_hz = 120;
  for (int m = 0; m < markers; ++m) take.layout.names.push_back("M" + std::to_string(m + 1));
  take.xyz.resize(static_cast<size_t>(frames * markers * 3));
  for (int64_t f = 0; f < frames; ++f) {
    for (int m = 0; m < markers; ++m) {
      float* p = take.frame(f) + 3 * m;
      const bool missing = (f * markers + m) % 7 == 3;
      for (int k = 0; k < 3; ++k) {
        p[k] = missing ? NAN : static_cast<float>(100 * m + 10 * k + std::sin(0.01 * f + k));
      }
    }
  }
  if (channels > 0) {
    take.analog.samples_per_frame = 4;
    take.analog.rate_hz = 480;
    for (int c = 0; c < channels; ++c) {
      take.analog.labels.push_back("A" + std::to_string(c + 1));
      take.analog.units.push_back("V");
    }
    take.analog.samples.resize(static_cast<size_t>(frames * 4 * channels));
    for (size_t i = 0; i < take.analog.samples.size(); ++i) {
      take.analog.samples[i] = static_cast<float>(std::cos(0.003 * static_cast<double>(i)));
    }
  }
  return take;
}

// Labels, rate, units, first frame and every sample bit-identical (or both missing).
inline void ExpectSameTake(const Take& want, const Take& got) {
  EXPECT_EQ(got.layout.names, want.layout.names);
  EXPECT_EQ(got.units, want.units);
  EXPECT_EQ(got.first_frame, want.first_frame);
  EXPECT_FLOAT_EQ(static_cast<float>(got.meta.rate_hz), static_cast<float>(want.meta.rate_hz));
  ASSERT_EQ(got.xyz.size(), want.xyz.size());
  for (size_t i = 0; i < want.xyz.size(); ++i) {
    if (std::isnan(want.xyz[i])) {
      ASSERT_TRUE(std::isnan(got.xyz[i])) << "sample " << i << " should be missing";
    } else {
      ASSERT_EQ(got.xyz[i], want.xyz[i]) << "sample " << i;
    }
  }
}

// Channel labels, layout, and samples within `tolerance` (0: identical).
inline void ExpectSameAnalog(const AnalogData& want, const AnalogData& got, float tolerance) {
  EXPECT_EQ(got.labels, want.labels);
  EXPECT_EQ(got.samples_per_frame, want.samples_per_frame);
  EXPECT_FLOAT_EQ(static_cast<float>(got.rate_hz), static_cast<float>(want.rate_hz));
  ASSERT_EQ(got.samples.size(), want.samples.size());
  for (size_t i = 0; i < want.samples.size(); ++i) {
    if (tolerance == 0) {
      ASSERT_EQ(got.samples[i], want.samples[i]) << "analog sample " << i;
    } else {
      ASSERT_NEAR(got.samples[i], want.samples[i], tolerance) << "analog sample " << i;
    }
  }
}

}  // namespace efase::devices
