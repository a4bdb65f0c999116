#include "preview/audio_views.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace efase::preview {
namespace {

// The answers' float32 are the machine's own bytes: little-endian on every target we build.
static_assert(std::endian::native == std::endian::little, "binary answers are little-endian");

constexpr double kAnalysisFloorDb = -300;

// A number for a header: nine significant digits, a float's precision and more.
std::string Number(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.9g", value);
  return buffer;
}

void Append(std::string& body, const std::vector<float>& values) {
  const size_t at = body.size();
  body.resize(at + values.size() * sizeof(float));
  if (!values.empty()) std::memcpy(&body[at], values.data(), values.size() * sizeof(float));
}

// Levels as bytes: floor_db .. floor_db + range_db onto 0 .. 255, the same row-major order.
std::string Quantize(const std::vector<float>& db, double floor_db, double range_db) {
  std::string bytes(db.size(), '\0');
  const double scale = 255 / range_db;
  for (size_t i = 0; i < db.size(); ++i) {
    const double level = std::round((db[i] - floor_db) * scale);
    bytes[i] = static_cast<char>(static_cast<uint8_t>(std::clamp(level, 0.0, 255.0)));
  }
  return bytes;
}

}  // namespace

AudioView WaveformView(const std::vector<float>& mono, int rate_hz) {
  const std::vector<align::WaveformPeaks> levels = align::ComputePeaks(mono, 16, 8);
  AudioView view;
  std::string spp;
  size_t values = 0;
  for (const align::WaveformPeaks& level : levels) {
    spp += (spp.empty() ? "" : ",") + std::to_string(level.samples_per_peak);
    values += level.min.size() + level.max.size();
  }
  view.body.reserve(values * sizeof(float));
  for (const align::WaveformPeaks& level : levels) {
    Append(view.body, level.min);
    Append(view.body, level.max);
  }
  view.headers = {{"X-Efase-Rate", std::to_string(rate_hz)},
                  {"X-Efase-Samples", std::to_string(mono.size())},
                  {"X-Efase-Levels", spp}};
  return view;
}

Status SpectrogramViewOptions::Check() const {
  if (!(max_hz > 0)) {
    return Status::Error("max_hz: expected a frequency above 0 Hz, found " + Number(max_hz));
  }
  if (!(range_db >= 10 && range_db <= 150)) {
    return Status::Error("range_db: expected 10 to 150 dB, found " + Number(range_db));
  }
  if (!(hop_ms >= 1 && hop_ms <= 50)) {
    return Status::Error("hop_ms: expected 1 to 50 ms, found " + Number(hop_ms));
  }
  return Status::Ok();
}

align::SpectrogramOptions EditorSpectrogramOptions(int rate_hz, double hop_s) {
  align::SpectrogramOptions options;
  const auto window = static_cast<int>(std::lround(0.010 * rate_hz));
  options.window = std::max(16, window + window % 2);
  options.hop = std::clamp(static_cast<int>(std::lround(hop_s * rate_hz)), 1, options.window);
  options.fft_size = static_cast<int>(std::bit_ceil(static_cast<unsigned>(2 * options.window)));
  options.floor_db = kAnalysisFloorDb;
  return options;
}

Result<AudioView> SpectrogramView(const std::vector<float>& mono,
                                  int rate_hz,
                                  const SpectrogramViewOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  align::SpectrogramOptions analysis = EditorSpectrogramOptions(rate_hz, options.hop_ms / 1000);
  analysis.max_hz = options.max_hz;
  Result<align::Spectrogram> s = align::ComputeSpectrogram(mono, rate_hz, analysis);
  if (!s.ok()) return s.status();
  // Silence throughout reads 0: the top of the range is never below the analysis floor's range.
  const double max_db =
      std::max(kAnalysisFloorDb + options.range_db,
               static_cast<double>(*std::max_element(s->db.begin(), s->db.end())));
  const double floor_db = max_db - options.range_db;
  AudioView view;
  view.body = Quantize(s->db, floor_db, options.range_db);
  view.headers = {{"X-Efase-Frames", std::to_string(s->frames)},
                  {"X-Efase-Bins", std::to_string(s->bins)},
                  {"X-Efase-Hop-S", Number(s->hop_s)},
                  {"X-Efase-Bin-Hz", Number(s->bin_hz)},
                  {"X-Efase-Window-S", Number(static_cast<double>(analysis.window) / rate_hz)},
                  {"X-Efase-Floor-Db", Number(floor_db)},
                  {"X-Efase-Max-Db", Number(max_db)}};
  return view;
}

AudioViewCache::AudioViewCache(size_t max_entries, size_t max_bytes)
    : max_entries_(max_entries), max_bytes_(max_bytes) {}

std::shared_ptr<const AudioView> AudioViewCache::Get(const std::string& key,
                                                     const std::function<AudioView()>& make,
                                                     bool* hit) {
  {
    std::lock_guard lock(mu_);
    for (auto it = entries_.begin(); it != entries_.end(); ++it) {
      if (it->first != key) continue;
      entries_.splice(entries_.begin(), entries_, it);
      if (hit != nullptr) *hit = true;
      return entries_.front().second;
    }
  }
  if (hit != nullptr) *hit = false;
  auto view = std::make_shared<const AudioView>(make());
  std::lock_guard lock(mu_);
  // Made twice at once: keep the first one kept.
  for (const Entry& e : entries_) {
    if (e.first == key) return e.second;
  }
  entries_.emplace_front(key, view);
  bytes_ += view->body.size();
  while (entries_.size() > 1 && (entries_.size() > max_entries_ || bytes_ > max_bytes_)) {
    bytes_ -= entries_.back().second->body.size();
    entries_.pop_back();
  }
  return view;
}

}  // namespace efase::preview
