// The alignment editor's views of a take's audio on a real server over loopback: the phone set,
// the waveform and the spectrogram against the align module's own analysis, the cache, and the
// time a minute-long take takes.

#include <cmath>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "align/audio.h"
#include "align/phone_set.h"
#include "align/spectrogram.h"
#include "preview/editor_routes.h"

#include "tests/preview/preview_fixture.h"
#include "tests/support/model_fixture.h"

namespace efase::preview {
namespace {

using nlohmann::json;

constexpr const char* kTake = "s002_sad";

std::vector<float> FloatsAt(const std::string& body, size_t first, size_t count) {
  std::vector<float> out(count);
  if (count > 0) std::memcpy(out.data(), body.data() + first * sizeof(float), count * 4);
  return out;
}

std::vector<float> MonoOfTake(httplib::Client& c, const std::string& id, int& rate_hz) {
  auto wav = c.Get("/api/takes/" + id + "/audio");
  EXPECT_TRUE(wav && wav->status == 200);
  if (!wav || wav->status != 200) return {};
  Result<align::Audio> audio =
      align::ReadWavBytes(std::vector<uint8_t>(wav->body.begin(), wav->body.end()));
  EXPECT_TRUE(audio.ok()) << audio.message();
  rate_hz = audio.ok() ? audio->rate_hz : 0;
  return audio.ok() ? audio->Mono() : std::vector<float>();
}

TEST(EditorRoutes, PhoneSet) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const json phones = Json(c.Get("/api/phones"));
  EXPECT_EQ(phones["phones"].get<std::vector<std::string>>(), align::FestivalPhones());
  EXPECT_EQ(phones["silence"], "pau");
}

TEST(EditorRoutes, WaveformHoldsThePeaksOfTheAudio) {
  const std::string db = CopyOfDatabase(pipeline::TestDir());
  CopyTake(db, kTake, "silent_take", {});
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  int rate_hz = 0;
  const std::vector<float> mono = MonoOfTake(c, kTake, rate_hz);
  ASSERT_FALSE(mono.empty());
  auto r = c.Get(std::string("/api/takes/") + kTake + "/waveform");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/octet-stream");
  EXPECT_EQ(r->get_header_value("X-Efase-Rate"), std::to_string(rate_hz));
  EXPECT_EQ(r->get_header_value("X-Efase-Samples"), std::to_string(mono.size()));
  EXPECT_EQ(r->get_header_value("X-Efase-Levels"), "16,32,64,128,256,512,1024,2048");
  const std::vector<align::WaveformPeaks> peaks = align::ComputePeaks(mono, 16, 8);
  size_t at = 0;
  for (const align::WaveformPeaks& level : peaks) {
    const size_t count = (mono.size() + level.samples_per_peak - 1) / level.samples_per_peak;
    ASSERT_EQ(level.min.size(), count);
    ASSERT_LE((at + 2 * count) * sizeof(float), r->body.size());
    EXPECT_EQ(FloatsAt(r->body, at, count), level.min) << level.samples_per_peak;
    EXPECT_EQ(FloatsAt(r->body, at + count, count), level.max) << level.samples_per_peak;
    at += 2 * count;
  }
  EXPECT_EQ(r->body.size(), at * sizeof(float));
  ExpectError(c.Get("/api/takes/silent_take/waveform"), 404, "take \"silent_take\" has no audio");
  ExpectError(c.Get("/api/takes/silent_take/spectrogram"), 404, "has no audio");
  ExpectError(c.Get("/api/takes/nosuch/waveform"), 404, "nosuch");
}

TEST(EditorRoutes, SpectrogramIsTheAnalysisInBytes) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  int rate_hz = 0;
  const std::vector<float> mono = MonoOfTake(c, kTake, rate_hz);
  ASSERT_EQ(rate_hz, 16000);
  auto r = c.Get(std::string("/api/takes/") + kTake + "/spectrogram");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("X-Efase-Cache"), "miss");
  // 10 ms window (160 samples) padded to 512, 2 ms hop, 0 .. 5000 Hz in 31.25 Hz bins.
  const int frames = std::stoi(r->get_header_value("X-Efase-Frames"));
  const int bins = std::stoi(r->get_header_value("X-Efase-Bins"));
  EXPECT_EQ(frames, static_cast<int>(1 + (mono.size() - 160) / 32));
  EXPECT_EQ(bins, 161);
  EXPECT_DOUBLE_EQ(std::stod(r->get_header_value("X-Efase-Hop-S")), 0.002);
  EXPECT_DOUBLE_EQ(std::stod(r->get_header_value("X-Efase-Bin-Hz")), 31.25);
  EXPECT_DOUBLE_EQ(std::stod(r->get_header_value("X-Efase-Window-S")), 0.01);
  const double max_db = std::stod(r->get_header_value("X-Efase-Max-Db"));
  const double floor_db = std::stod(r->get_header_value("X-Efase-Floor-Db"));
  EXPECT_NEAR(max_db - floor_db, 70, 1e-6);
  ASSERT_EQ(r->body.size(), static_cast<size_t>(frames) * bins);

  align::SpectrogramOptions options;
  options.window = 160;
  options.hop = 32;
  options.fft_size = 512;
  options.floor_db = -300;
  options.max_hz = 5000;
  const Result<align::Spectrogram> s = align::ComputeSpectrogram(mono, rate_hz, options);
  ASSERT_TRUE(s.ok()) << s.message();
  ASSERT_EQ(s->frames, frames);
  ASSERT_EQ(s->bins, bins);
  double loudest = -1e9;
  size_t exact = 0, checked = 0;
  for (int f = 0; f < frames; ++f) {
    for (int b = 0; b < bins; ++b) {
      const double db = s->db[static_cast<size_t>(f) * s->bins + b];
      loudest = std::max(loudest, db);
      const double want = std::clamp(std::round(255 * (db - floor_db) / 70), 0.0, 255.0);
      const int got = static_cast<uint8_t>(r->body[static_cast<size_t>(f) * bins + b]);
      ASSERT_LE(std::abs(got - want), 1) << "frame " << f << " bin " << b;
      exact += got == want;
      ++checked;
    }
  }
  EXPECT_NEAR(loudest, max_db, 1e-5);
  EXPECT_GT(static_cast<double>(exact), 0.999 * static_cast<double>(checked));

  auto again = c.Get(std::string("/api/takes/") + kTake + "/spectrogram");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->get_header_value("X-Efase-Cache"), "hit");
  EXPECT_TRUE(again->body == r->body);
  EXPECT_EQ(again->get_header_value("X-Efase-Max-Db"), r->get_header_value("X-Efase-Max-Db"));
  auto low = c.Get(std::string("/api/takes/") + kTake + "/spectrogram?max_hz=1000&range_db=40");
  ASSERT_TRUE(low);
  EXPECT_EQ(low->get_header_value("X-Efase-Bins"), "33");
  EXPECT_EQ(low->get_header_value("X-Efase-Cache"), "miss");
  auto nyquist = c.Get(std::string("/api/takes/") + kTake + "/spectrogram?max_hz=1e6");
  ASSERT_TRUE(nyquist);
  EXPECT_EQ(nyquist->get_header_value("X-Efase-Bins"), "257");
  // A coarser first picture: 8 ms between frames, the same window.
  auto coarse = c.Get(std::string("/api/takes/") + kTake + "/spectrogram?hop_ms=8");
  ASSERT_TRUE(coarse);
  ASSERT_EQ(coarse->status, 200) << coarse->body;
  EXPECT_EQ(coarse->get_header_value("X-Efase-Cache"), "miss");
  EXPECT_DOUBLE_EQ(std::stod(coarse->get_header_value("X-Efase-Hop-S")), 0.008);
  EXPECT_EQ(std::stoi(coarse->get_header_value("X-Efase-Frames")),
            static_cast<int>(1 + (mono.size() - 160) / 128));
  EXPECT_EQ(coarse->get_header_value("X-Efase-Window-S"), r->get_header_value("X-Efase-Window-S"));
  for (const char* bad :
       {"max_hz=abc", "max_hz=0", "max_hz=-5", "max_hz=", "range_db=5", "hop_ms=0", "hop_ms=51"}) {
    ExpectError(c.Get(std::string("/api/takes/") + kTake + "/spectrogram?" + bad),
                400,
                std::string(bad).substr(0, std::string(bad).find('=')));
  }
}

// A minute-long take (the editor's speed is measured by tests/bench/editor_perf.mjs): both views
// are made once, then served from the cache unchanged.
TEST(EditorRoutes, ALongTakeIsAnalysedOnce) {
  const std::string db = CopyOfDatabase(pipeline::TestDir());
  // A minute at 16 kHz: a gliding tone over noise.
  align::Audio audio;
  audio.rate_hz = 16000;
  audio.channels = 1;
  audio.samples.resize(60 * 16000);
  uint32_t noise = 1;
  for (size_t i = 0; i < audio.samples.size(); ++i) {
    const double t = static_cast<double>(i) / 16000;
    noise = noise * 1664525u + 1013904223u;
    audio.samples[i] =
        static_cast<float>(0.4 * std::sin(2 * std::numbers::pi * (200 + 30 * t) * t) +
                           0.05 * (noise / 4294967296.0 - 0.5));
  }
  CopyTake(db, kTake, "long_take", align::EncodeWav(audio));
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  for (const char* view : {"waveform", "spectrogram"}) {
    std::string bodies[2];
    for (int i = 0; i < 2; ++i) {
      auto r = c.Get(std::string("/api/takes/long_take/") + view);
      ASSERT_TRUE(r);
      ASSERT_EQ(r->status, 200) << r->body;
      EXPECT_EQ(r->get_header_value("X-Efase-Cache"), i == 0 ? "miss" : "hit");
      bodies[i] = r->body;
    }
    EXPECT_TRUE(bodies[0] == bodies[1]);
  }
}

}  // namespace
}  // namespace efase::preview
