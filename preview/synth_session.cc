#include "preview/synth_session.h"

#include <cstdlib>

#include <nlohmann/json.hpp>

#include "database/store.h"
#include "synth/export.h"
#include "synth/input.h"

namespace efase::preview {

using nlohmann::json;

SynthSession::SynthSession(std::string db, std::filesystem::path temp, size_t keep)
    : db_(std::move(db)), temp_(std::move(temp)), keep_(keep) {}

SynthSession::~SynthSession() {
  std::error_code ignored;
  if (!scratch_.empty()) std::filesystem::remove_all(scratch_, ignored);
}

Result<json> SynthSession::Synthesize(const SynthRequest& request, int& http_status) {
  http_status = 400;
  if (request.text.empty() == request.phonemes.empty()) {
    return Status::Error("give either text (Festival speaks it) or phonemes (a label file's text)");
  }
  synth::SynthesisOptions options;
  if (!request.weights.empty()) {
    if (Status s = synth::ParseCostWeights(request.weights, options.costs); !s.ok()) {
      return Status::Error("weights: " + s.message());
    }
  }
  std::lock_guard lock(mu_);
  auto store = database::Store::Open(db_);
  if (!store.ok()) {
    http_status = 500;
    return store.status();
  }
  auto model = store.value()->LoadModel();
  if (!model.ok()) {
    http_status = 500;
    return model.status();
  }
  if (!synthesizer_ || generation_ != model->generation) {
    auto library = synth::NodeLibrary::Load(*store.value());
    if (!library.ok()) {
      http_status = 409;
      return library.status();
    }
    synthesizer_ = std::make_unique<synth::Synthesizer>(library.value());
    generation_ = model->generation;
  }
  const int64_t id = next_id_++;
  synth::SynthesisInput input;
  // The speech file of a typed line goes when anything after Festival fails.
  struct Speech {
    std::string path;
    bool keep = false;
    ~Speech() {
      std::error_code ignored;
      if (!keep && !path.empty()) std::filesystem::remove(path, ignored);
    }
  } speech;
  if (!request.text.empty()) {
    if (scratch_.empty()) {
      std::string dir = (temp_ / "efase_synth_XXXXXX").string();
      if (mkdtemp(dir.data()) == nullptr) {
        http_status = 500;
        return Status::Error(temp_.string() + ": cannot make a folder for speech");
      }
      scratch_ = dir;
    }
    speech.path = (scratch_ / ("synth_" + std::to_string(id) + ".wav")).string();
    auto spoken = synth::InputFromText(request.text, request.emotion, speech.path);
    if (!spoken.ok()) return spoken.status();
    input = std::move(spoken).value();
  } else {
    auto phones = synth::ParsePhonemes(request.phonemes, "phonemes");
    if (!phones.ok()) return phones.status();
    input.phones = std::move(phones).value();
  }
  if (!request.emotions.empty()) {
    auto emotions = synth::ParseEmotions(request.emotions, "emotions");
    if (!emotions.ok()) return emotions.status();
    input.emotions = std::move(emotions).value();
  }
  if (!request.constraints.empty()) {
    auto constraints = synth::ParseConstraints(request.constraints, "constraints");
    if (!constraints.ok()) return constraints.status();
    input.constraints = std::move(constraints).value();
  }
  synthesizer_->SetOptions(options);
  Result<synth::Synthesis> s = synthesizer_->Synthesize(input);
  if (!s.ok()) return s.status();
  auto frames = std::make_shared<SynthFrames>();
  frames->id = id;
  frames->markers = s->take.markers();
  frames->rate = s->rate_hz;
  frames->xyz.assign(s->take.xyz.begin(), s->take.xyz.end());
  frames->wav_path = input.audio_path;
  speech.keep = true;
  results_.push_back(std::move(frames));
  while (results_.size() > keep_) {
    std::error_code ignored;
    if (!results_.front()->wav_path.empty())
      std::filesystem::remove(results_.front()->wav_path, ignored);
    results_.pop_front();
  }
  json report = json::parse(synth::SynthesisJson(s.value(), ""));
  report.erase("out");
  const std::string url = "/api/synth/" + std::to_string(id);
  report["id"] = id;
  report["markers"] = s->take.layout.names;
  report["frames_url"] = url + "/frames";
  report["audio_url"] = input.audio_path.empty() ? json(nullptr) : json(url + "/audio");
  return report;
}

std::shared_ptr<const SynthFrames> SynthSession::Find(int64_t id) const {
  std::lock_guard lock(mu_);
  for (const auto& r : results_) {
    if (r->id == id) return r;
  }
  return nullptr;
}

}  // namespace efase::preview
