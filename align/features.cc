#include "align/features.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <mutex>
#include <random>
#include <string>

#include <sphinxbase/cmd_ln.h>
#include <sphinxbase/err.h>
#include <sphinxbase/fe.h>

namespace efase::align {
namespace {

constexpr int kRate = 16000;
constexpr int kCepstra = AcousticModel::kStreamDims;

struct FrontEndFree {
  void operator()(fe_t* fe) const { fe_free(fe); }
};
using FrontEnd = std::unique_ptr<fe_t, FrontEndFree>;

// The front end's settings: feat.params' values for the options `fe` knows, and ours for what
// must not differ (rate, no silence removal, which would drop frames and break the clock).
Result<FrontEnd> MakeFrontEnd(const AcousticModel& model) {
  static std::once_flag quiet;
  std::call_once(quiet, [] { err_set_logfp(nullptr); });  // sphinxbase logs to stderr otherwise
  // The front end's own dither draws from one generator shared by every thread; ours is per call.
  std::vector<std::string> args = {
      "-samprate", std::to_string(kRate), "-remove_silence", "no", "-dither", "no"};
  for (const char* key : {"lowerf",
                          "upperf",
                          "nfilt",
                          "transform",
                          "lifter",
                          "alpha",
                          "wlen",
                          "nfft",
                          "ncep",
                          "remove_dc",
                          "remove_noise",
                          "round_filters"}) {
    auto it = model.feature_params().find(key);
    if (it != model.feature_params().end()) {
      args.push_back(std::string("-") + key);
      args.push_back(it->second);
    }
  }
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  cmd_ln_t* config =
      cmd_ln_parse_r(nullptr, fe_get_args(), static_cast<int32>(argv.size()), argv.data(), TRUE);
  if (config == nullptr)
    return Status::Error(model.dir() + "/feat.params: settings the front end refuses");
  FrontEnd fe(fe_init_auto_r(config));  // keeps its own reference to the config
  cmd_ln_free_r(config);
  if (fe == nullptr)
    return Status::Error(model.dir() + "/feat.params: the front end refuses its settings");
  if (fe_get_output_size(fe.get()) != kCepstra) {
    return Status::Error(model.dir() + "/feat.params: the front end makes " +
                         std::to_string(fe_get_output_size(fe.get())) +
                         " cepstra a frame, the model wants " + std::to_string(kCepstra));
  }
  return fe;
}

// Cepstra of the int16 samples, frames × 13.
Result<std::vector<float>> Cepstra(fe_t* fe, const std::vector<int16_t>& pcm, int& frames) {
  int shift = 0, size = 0;
  fe_get_input_size(fe, &shift, &size);
  if (static_cast<int>(pcm.size()) < size) {
    return Status::Error("the audio is shorter than one analysis window");
  }
  const int expected = 1 + (static_cast<int>(pcm.size()) - size) / shift;
  std::vector<float> out(static_cast<size_t>(expected + 1) * kCepstra);
  std::vector<mfcc_t*> rows(expected + 1);
  for (int t = 0; t <= expected; ++t) rows[t] = out.data() + static_cast<size_t>(t) * kCepstra;
  fe_start_utt(fe);
  const int16_t* p = pcm.data();
  size_t left = pcm.size();
  int32 n = expected + 1;
  if (fe_process_frames(fe, &p, &left, rows.data(), &n, nullptr) < 0) {
    return Status::Error("the front end failed on the audio");
  }
  // Samples after the last whole frame are dropped: fe_end_utt would pad them with zeros into
  // one more frame that matches nothing in the audio.
  frames = n;
  out.resize(static_cast<size_t>(n) * kCepstra);
  return out;
}

}  // namespace

Result<Features> ComputeFeatures(const AcousticModel& model,
                                 const std::vector<float>& samples,
                                 const FeatureOptions& options) {
  Result<FrontEnd> fe = MakeFrontEnd(model);
  if (!fe.ok()) return fe.status();
  const size_t skip =
      static_cast<size_t>(std::lround(std::clamp(options.offset_s, 0.0, 0.01) * kRate));
  std::vector<int16_t> pcm(samples.size() > skip ? samples.size() - skip : 0);
  std::minstd_rand dither(options.seed);
  for (size_t i = 0; i < pcm.size(); ++i) {
    const long v = std::lround(std::clamp(samples[i + skip], -1.f, 1.f) * 32767.f) +
                   static_cast<long>(dither() % 3) - 1;
    pcm[i] = static_cast<int16_t>(std::clamp(v, -32768L, 32767L));
  }
  int frames = 0;
  Result<std::vector<float>> cep = Cepstra(fe->get(), pcm, frames);
  if (!cep.ok()) return cep.status();
  int shift = 0, size = 0;
  fe_get_input_size(fe->get(), &shift, &size);

  Features f;
  f.frames = frames;
  f.shift_s = static_cast<double>(shift) / kRate;
  f.first_center_s = (static_cast<double>(skip) + size / 2.0) / kRate;
  f.energy.resize(frames);
  std::array<double, kCepstra> mean{};
  for (int t = 0; t < frames; ++t) {
    for (int d = 0; d < kCepstra; ++d) mean[d] += (*cep)[t * kCepstra + d];
    f.energy[t] = (*cep)[t * kCepstra];
  }
  for (double& m : mean) m /= std::max(frames, 1);
  for (int t = 0; t < frames; ++t) {
    for (int d = 0; d < kCepstra; ++d) (*cep)[t * kCepstra + d] -= static_cast<float>(mean[d]);
  }
  auto c = [&](int t, int d) { return (*cep)[std::clamp(t, 0, frames - 1) * kCepstra + d]; };
  f.values.resize(static_cast<size_t>(frames) * AcousticModel::kFeatureDims);
  for (int t = 0; t < frames; ++t) {
    float* row = f.values.data() + static_cast<size_t>(t) * AcousticModel::kFeatureDims;
    for (int d = 0; d < kCepstra; ++d) {
      row[d] = c(t, d);
      row[kCepstra + d] = c(t + 2, d) - c(t - 2, d);
      row[2 * kCepstra + d] = (c(t + 3, d) - c(t - 1, d)) - (c(t + 1, d) - c(t - 3, d));
    }
  }
  return f;
}

}  // namespace efase::align
