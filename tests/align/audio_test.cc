#include "align/audio.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <sndfile.h>

#include "align/spectrogram.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::align {
namespace {

std::vector<uint8_t> ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

std::vector<float> Sine(double hz, double amplitude, int rate_hz, int samples) {
  std::vector<float> out(samples);
  for (int i = 0; i < samples; ++i) {
    out[i] = static_cast<float>(amplitude * std::sin(2 * std::numbers::pi * hz * i / rate_hz));
  }
  return out;
}

// Writes interleaved `samples` with libsndfile in `format` (SF_FORMAT_WAV | subtype).
void WriteWav(const std::filesystem::path& path,
              int format,
              int rate_hz,
              int channels,
              const std::vector<float>& samples) {
  SF_INFO info{};
  info.samplerate = rate_hz;
  info.channels = channels;
  info.format = format;
  SNDFILE* file = sf_open(path.c_str(), SFM_WRITE, &info);
  ASSERT_NE(file, nullptr) << sf_strerror(nullptr);
  const sf_count_t frames = static_cast<sf_count_t>(samples.size()) / channels;
  EXPECT_EQ(sf_writef_float(file, samples.data(), frames), frames);
  sf_close(file);
}

// Left: a 440 Hz sine at 0.5; right: its negation at 0.25.
std::vector<float> StereoSine(int rate_hz, int frames) {
  const std::vector<float> mono = Sine(440, 0.5, rate_hz, frames);
  std::vector<float> stereo(2 * frames);
  for (int i = 0; i < frames; ++i) {
    stereo[2 * i] = mono[i];
    stereo[2 * i + 1] = -0.5f * mono[i];
  }
  return stereo;
}

TEST(Audio, ReadsFestivalWav) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = testing::SharedDataDir() / "festival";
  const Result<Audio> audio = ReadWav((dir / "s01.wav").string());
  ASSERT_TRUE(audio.ok()) << audio.message();
  EXPECT_EQ(audio->rate_hz, 16000);
  EXPECT_EQ(audio->channels, 1);
  // The labels' last boundary (s01.lab: "1.7095 100 pau") ends the utterance.
  EXPECT_NEAR(audio->seconds(), 1.7095, 0.05);
  EXPECT_TRUE(std::all_of(
      audio->samples.begin(), audio->samples.end(), [](float s) { return s >= -1 && s <= 1; }));
  EXPECT_TRUE(std::any_of(
      audio->samples.begin(), audio->samples.end(), [](float s) { return std::abs(s) > 0.01; }));

  const Result<Audio> from_bytes = ReadWavBytes(ReadBytes(dir / "s01.wav"));
  ASSERT_TRUE(from_bytes.ok()) << from_bytes.message();
  EXPECT_EQ(from_bytes->samples, audio->samples);
}

TEST(Audio, ReadsStereo24BitAndMixesDown) {
  const std::filesystem::path path = testing::CreateTestDir() / "stereo24.wav";
  const std::vector<float> stereo = StereoSine(44100, 4410);
  WriteWav(path, SF_FORMAT_WAV | SF_FORMAT_PCM_24, 44100, 2, stereo);

  const Result<Audio> audio = ReadWav(path.string());
  ASSERT_TRUE(audio.ok()) << audio.message();
  EXPECT_EQ(audio->rate_hz, 44100);
  EXPECT_EQ(audio->channels, 2);
  EXPECT_DOUBLE_EQ(audio->seconds(), 0.1);
  ASSERT_EQ(audio->samples.size(), stereo.size());
  for (size_t i = 0; i < stereo.size(); ++i) {
    ASSERT_NEAR(audio->samples[i], stereo[i], 1e-6) << "sample " << i;
  }
  const std::vector<float> mono = audio->Mono();
  ASSERT_EQ(mono.size(), 4410u);
  for (size_t i = 0; i < mono.size(); ++i) {
    ASSERT_NEAR(mono[i], (stereo[2 * i] + stereo[2 * i + 1]) / 2, 1e-6) << "frame " << i;
  }
}

TEST(Audio, ReadsFloatWavFromBytes) {
  const std::filesystem::path path = testing::CreateTestDir() / "float.wav";
  const std::vector<float> sine = Sine(1000, 0.9, 22050, 2205);
  WriteWav(path, SF_FORMAT_WAV | SF_FORMAT_FLOAT, 22050, 1, sine);

  const Result<Audio> audio = ReadWavBytes(ReadBytes(path));
  ASSERT_TRUE(audio.ok()) << audio.message();
  EXPECT_EQ(audio->rate_hz, 22050);
  EXPECT_EQ(audio->channels, 1);
  EXPECT_EQ(audio->samples, sine);  // float storage is exact
  EXPECT_EQ(audio->Mono(), sine);
}

// Our WAV encoder read back by libsndfile: the same rate, channels and samples to 16 bits.
TEST(Audio, EncodedWavReadsBack) {
  Audio a;
  a.rate_hz = 16000;
  a.channels = 2;
  for (int i = 0; i < 16000; ++i) {
    a.samples.push_back(
        static_cast<float>(0.5 * std::sin(2 * std::numbers::pi * 440 * i / 16000.0)));
    a.samples.push_back(i % 2 == 0 ? 1.5f : -0.25f);  // 1.5 clips to full scale
  }
  const std::vector<uint8_t> bytes = EncodeWav(a);
  EXPECT_EQ(bytes.size(), 44u + a.samples.size() * 2);
  Result<Audio> back = ReadWavBytes(bytes);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->rate_hz, 16000);
  EXPECT_EQ(back->channels, 2);
  ASSERT_EQ(back->samples.size(), a.samples.size());
  for (size_t i = 0; i < a.samples.size(); ++i) {
    EXPECT_NEAR(back->samples[i], std::clamp(a.samples[i], -1.0f, 1.0f), 1.0 / 32000) << i;
  }
}

TEST(Audio, RejectsJunkBytes) {
  const std::vector<uint8_t> junk(1000, 0x5a);
  const Result<Audio> audio = ReadWavBytes(junk);
  ASSERT_FALSE(audio.ok());
  EXPECT_THAT(audio.message(), HasSubstr("<memory>")) << audio.message();
  EXPECT_THAT(audio.message(), HasSubstr("libsndfile")) << audio.message();

  const std::filesystem::path path = testing::CreateTestDir() / "junk.wav";
  std::ofstream(path, std::ios::binary) << std::string(1000, 'Z');
  const Result<Audio> file = ReadWav(path.string());
  ASSERT_FALSE(file.ok());
  EXPECT_THAT(file.message(), HasSubstr("junk.wav")) << file.message();
  EXPECT_THAT(file.message(), HasSubstr("libsndfile")) << file.message();
}

TEST(Audio, RejectsMissingFile) {
  const std::string path = (testing::CreateTestDir() / "absent.wav").string();
  const Result<Audio> audio = ReadWav(path);
  ASSERT_FALSE(audio.ok());
  EXPECT_THAT(audio.message(), HasSubstr("absent.wav")) << audio.message();
}

TEST(Audio, RejectsTruncatedFile) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::vector<uint8_t> bytes = ReadBytes(testing::SharedDataDir() / "festival" / "s01.wav");
  ASSERT_GT(bytes.size(), 1000u);
  // Inside the header.
  const Result<Audio> header(ReadWavBytes({bytes.begin(), bytes.begin() + 30}));
  ASSERT_FALSE(header.ok());
  EXPECT_THAT(header.message(), HasSubstr("libsndfile")) << header.message();
  EXPECT_THAT(header.message(), HasSubstr("30 bytes")) << header.message();
  // Inside the sample data.
  const std::filesystem::path path = testing::CreateTestDir() / "cut.wav";
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size() / 2));
  const Result<Audio> data = ReadWav(path.string());
  ASSERT_FALSE(data.ok());
  EXPECT_THAT(data.message(), HasSubstr("cut.wav")) << data.message();
  EXPECT_THAT(data.message(), HasSubstr("truncated")) << data.message();
}

TEST(Spectrogram, PeakOfSineAtItsFrequency) {
  const std::vector<float> sine = Sine(1000, 0.5, 16000, 16000);
  const Result<Spectrogram> spectrogram = ComputeSpectrogram(sine, 16000, {});
  ASSERT_TRUE(spectrogram.ok()) << spectrogram.message();
  EXPECT_EQ(spectrogram->bins, 257);
  EXPECT_EQ(spectrogram->frames, 1 + (16000 - 512) / 128);
  EXPECT_DOUBLE_EQ(spectrogram->bin_hz, 31.25);
  EXPECT_DOUBLE_EQ(spectrogram->hop_s, 0.008);
  ASSERT_EQ(spectrogram->db.size(), static_cast<size_t>(spectrogram->frames) * spectrogram->bins);
  for (int f = 0; f < spectrogram->frames; f += 10) {
    const auto row = spectrogram->db.begin() + static_cast<std::ptrdiff_t>(f) * spectrogram->bins;
    const auto peak = std::max_element(row, row + spectrogram->bins);
    EXPECT_NEAR((peak - row) * spectrogram->bin_hz, 1000, spectrogram->bin_hz) << "frame " << f;
    EXPECT_NEAR(*peak, 20 * std::log10(0.5), 1.5) << "frame " << f;  // amplitude 0.5: -6 dB
  }
  EXPECT_TRUE(std::all_of(
      spectrogram->db.begin(), spectrogram->db.end(), [](float db) { return db >= -100; }));
}

TEST(Spectrogram, ZeroPaddingRefinesTheBins) {
  // A 10 ms window at 16 kHz padded to 512 points: 31.25 Hz bins, 1000 Hz on bin 32.
  SpectrogramOptions options;
  options.window = 160;
  options.hop = 32;
  options.fft_size = 512;
  for (const double hz : {1000.0, 1010.0, 2500.0}) {
    const Result<Spectrogram> spectrogram =
        ComputeSpectrogram(Sine(hz, 0.5, 16000, 4000), 16000, options);
    ASSERT_TRUE(spectrogram.ok()) << spectrogram.message();
    EXPECT_EQ(spectrogram->bins, 257);
    EXPECT_EQ(spectrogram->frames, 1 + (4000 - 160) / 32);
    EXPECT_DOUBLE_EQ(spectrogram->bin_hz, 31.25);
    EXPECT_DOUBLE_EQ(spectrogram->hop_s, 0.002);
    for (int f = 0; f < spectrogram->frames; f += 7) {
      const auto row = spectrogram->db.begin() + static_cast<std::ptrdiff_t>(f) * spectrogram->bins;
      const auto peak = std::max_element(row, row + spectrogram->bins);
      EXPECT_EQ(peak - row, std::lround(hz / 31.25)) << hz << " Hz, frame " << f;
      // Full-scale scaling survives the padding: amplitude 0.5 reads -6 dB (a sine between two
      // bins loses a little to the window's scalloping).
      EXPECT_NEAR(*peak, 20 * std::log10(0.5), hz == 1010 ? 0.3 : 0.05) << hz << " Hz, frame " << f;
    }
  }
}

TEST(Spectrogram, KeepsTheBinsUpToMaxHz) {
  SpectrogramOptions options;
  options.window = 160;
  options.hop = 32;
  options.fft_size = 512;
  const std::vector<float> sine = Sine(1000, 0.5, 16000, 2000);
  const Result<Spectrogram> all = ComputeSpectrogram(sine, 16000, options);
  ASSERT_TRUE(all.ok()) << all.message();
  // 5000 Hz is bin 160 exactly, 5001 Hz rounds up to bin 161; past Nyquist keeps them all.
  for (const auto& [max_hz, bins] : {std::pair{5000.0, 161}, {5001.0, 162}, {1e6, 257}}) {
    options.max_hz = max_hz;
    const Result<Spectrogram> some = ComputeSpectrogram(sine, 16000, options);
    ASSERT_TRUE(some.ok()) << some.message();
    ASSERT_EQ(some->bins, bins) << max_hz;
    ASSERT_EQ(some->frames, all->frames);
    for (int f = 0; f < all->frames; ++f) {
      for (int b = 0; b < bins; ++b) {
        ASSERT_EQ(some->db[static_cast<size_t>(f) * bins + b],
                  all->db[static_cast<size_t>(f) * all->bins + b]);
      }
    }
  }
  options.max_hz = -1;
  EXPECT_THAT(options.Check().message(), HasSubstr("max_hz"));
}

TEST(Spectrogram, RejectsBadFftSizes) {
  SpectrogramOptions options;
  options.window = 160;
  options.hop = 32;
  options.fft_size = 160;
  EXPECT_TRUE(options.Check().ok());
  for (const int bad : {158, 511, -2, 1 << 22}) {
    options.fft_size = bad;
    EXPECT_THAT(options.Check().message(), HasSubstr("fft_size")) << bad;
  }
}

TEST(Spectrogram, SilenceSitsAtTheFloor) {
  SpectrogramOptions options;
  options.floor_db = -80;
  const Result<Spectrogram> spectrogram =
      ComputeSpectrogram(std::vector<float>(100, 0), 8000, options);
  ASSERT_TRUE(spectrogram.ok()) << spectrogram.message();
  EXPECT_EQ(spectrogram->frames, 1);  // shorter than a window: one zero-padded frame
  EXPECT_TRUE(std::all_of(
      spectrogram->db.begin(), spectrogram->db.end(), [](float db) { return db == -80; }));
}

TEST(Spectrogram, RejectsBadOptions) {
  EXPECT_TRUE(SpectrogramOptions{}.Check().ok());
  SpectrogramOptions options;
  options.window = 511;
  EXPECT_THAT(options.Check().message(), HasSubstr("window"));
  options.window = 8;
  EXPECT_THAT(options.Check().message(), HasSubstr("window"));
  options = {};
  options.hop = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("hop"));
  options.hop = 513;
  EXPECT_THAT(options.Check().message(), HasSubstr("hop"));
  options = {};
  options.floor_db = 0;
  EXPECT_THAT(options.Check().message(), HasSubstr("floor_db"));
  options.hop = 0;
  const Result<Spectrogram> bad = ComputeSpectrogram(std::vector<float>(1000), 16000, options);
  EXPECT_FALSE(bad.ok());
  EXPECT_FALSE(ComputeSpectrogram({}, 16000, {}).ok());
  EXPECT_FALSE(ComputeSpectrogram(std::vector<float>(1000), 0, {}).ok());
}

TEST(Spectrogram, WritesPng) {
  const std::filesystem::path path = testing::CreateTestDir() / "spectrogram.png";
  const Result<Spectrogram> spectrogram =
      ComputeSpectrogram(Sine(1000, 0.5, 16000, 8000), 16000, {});
  ASSERT_TRUE(spectrogram.ok()) << spectrogram.message();
  ASSERT_TRUE(WriteSpectrogramPng(path.string(), *spectrogram).ok());
  const std::vector<uint8_t> png = ReadBytes(path);
  ASSERT_GT(png.size(), 8u);
  EXPECT_EQ(png[1], 'P');
  EXPECT_EQ(png[2], 'N');
  EXPECT_EQ(png[3], 'G');
  EXPECT_FALSE(WriteSpectrogramPng(path.string(), Spectrogram{}).ok());
}

TEST(WaveformPeaks, BoundTheSamplesAtEachLevel) {
  std::vector<float> signal = Sine(300, 0.8, 16000, 10000);
  for (size_t i = 0; i < signal.size(); i += 37) signal[i] += 0.1f * ((i % 3) - 1.0f);
  const std::vector<WaveformPeaks> levels = ComputePeaks(signal, 64, 8);
  ASSERT_EQ(levels.size(), 8u);
  for (int k = 0; k < 8; ++k) {
    const WaveformPeaks& level = levels[k];
    const int spp = 64 << k;
    ASSERT_EQ(level.samples_per_peak, spp);
    const size_t count = (signal.size() + spp - 1) / spp;
    ASSERT_EQ(level.min.size(), count) << "level " << k;
    ASSERT_EQ(level.max.size(), count) << "level " << k;
    for (size_t p = 0; p < count; ++p) {
      const auto begin = signal.begin() + static_cast<std::ptrdiff_t>(p * spp);
      const auto end =
          signal.begin() + static_cast<std::ptrdiff_t>(std::min(signal.size(), (p + 1) * spp));
      EXPECT_EQ(level.min[p], *std::min_element(begin, end)) << "level " << k << " peak " << p;
      EXPECT_EQ(level.max[p], *std::max_element(begin, end)) << "level " << k << " peak " << p;
    }
  }
  const std::vector<WaveformPeaks> empty = ComputePeaks({}, 64, 3);
  ASSERT_EQ(empty.size(), 3u);
  EXPECT_TRUE(empty[2].min.empty());
}

}  // namespace
}  // namespace efase::align
