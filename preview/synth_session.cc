#include "preview/synth_session.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "align/festival_limits.h"
#include "align/phone_set.h"
#include "base/text.h"
#include "database/map_image.h"
#include "synth/export.h"
#include "synth/input.h"

#include "pipeline/actor_maps.h"
#include "store/store.h"

namespace efase::preview {

using nlohmann::json;

SpeechFile::~SpeechFile() {
  std::error_code ignored;
  if (!path.empty()) std::filesystem::remove(path, ignored);
}

SynthSession::SynthSession(std::string db, std::filesystem::path temp, SynthLimits limits)
    : db_(std::move(db)), temp_(std::move(temp)), limits_(limits) {
  preparer_ = std::thread([this] { Prepare(); });
}

SynthSession::~SynthSession() {
  {
    const std::unique_lock lock = Lock();
    stopping_ = true;
  }
  prepare_cv_.notify_all();
  preparer_.join();
  results_.clear();
  std::error_code ignored;
  if (!scratch_.empty()) std::filesystem::remove_all(scratch_, ignored);
}

namespace {

// Counts a request waiting for the session's lock while it lives.
struct Waiting {
  explicit Waiting(std::atomic<int>& count) : count(count) { ++count; }
  ~Waiting() { --count; }
  std::atomic<int>& count;
};

}  // namespace

std::unique_lock<std::mutex> SynthSession::Lock() const {
  const Waiting waiting(waiting_);
  return std::unique_lock(mu_);
}

void SynthSession::Relock(std::unique_lock<std::mutex>& lock) const {
  const Waiting waiting(waiting_);
  lock.lock();
}

void SynthSession::Prepare() {
  std::unique_lock lock(mu_);
  while (true) {
    prepare_cv_.wait(lock, [&] { return stopping_ || to_prepare_.has_value(); });
    if (stopping_) return;
    const synth::SynthesisInput input = std::move(*to_prepare_);
    to_prepare_.reset();
    // Once the requests pause: while the animator clicks through a map, each click's search
    // would make this one's work moot (and take the cores the page draws with).
    if (prepare_cv_.wait_for(lock, std::chrono::milliseconds(400), [&] {
          return stopping_ || to_prepare_.has_value();
        })) {
      continue;
    }
    const std::shared_ptr<synth::Synthesizer> synthesizer = synthesizer_;
    if (synthesizer == nullptr) continue;
    preparing_ = true;
    steps_prepared_ += synthesizer->PrepareEmotions(input, [&] {
      lock.unlock();
      while (waiting_.load() > 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
      lock.lock();
      return !stopping_ && !to_prepare_.has_value() && synthesizer_ == synthesizer;
    });
    preparing_ = to_prepare_.has_value();
  }
}

Result<std::filesystem::path> SynthSession::Scratch() {
  if (scratch_.empty()) {
    std::string dir = (temp_ / "efase_synth_XXXXXX").string();
    if (mkdtemp(dir.data()) == nullptr) {
      return Status::Error(temp_.string() + ": cannot make a folder for speech");
    }
    scratch_ = dir;
  }
  return scratch_;
}

namespace {

// Checks a choice against the database's actors: 400 for an unknown library or actor, or no
// actor where there are several.
Status CheckChoice(const LibraryChoice& choice,
                   const std::vector<std::string>& actors,
                   synth::ActorChoice& out) {
  out.actor = choice.actor;
  if (Status s = synth::ParseLibraryKind(choice.library, out); !s.ok()) {
    return Status::Error("library " + s.message());
  }
  const std::string names = Join(actors, ", ");
  if (choice.actor.empty() && actors.size() > 1) {
    return Status::Error("the motion database holds " + std::to_string(actors.size()) +
                         " actors (" + names + "): say whose nodes synthesize (\"actor\")");
  }
  return synth::CheckActor(choice.actor, actors);
}

}  // namespace

Result<store::Store*> SynthSession::Current(const LibraryChoice& choice, int& http_status) {
  http_status = 500;
  if (!store_) {
    auto store = store::Store::Open(db_);
    if (!store.ok()) return store.status();
    store_ = std::move(store).value();
  }
  Result<int64_t> generation = store_->ModelGeneration();
  if (!generation.ok()) return generation.status();
  if (generation_ != *generation) {  // a rebuild: every library goes
    loaded_.clear();
    synthesizer_.reset();
    current_ = nullptr;
    generation_ = *generation;
  }
  const std::string key = choice.actor + "\n" + choice.library;
  auto it = loaded_.find(key);
  if (it == loaded_.end()) {
    Result<std::vector<std::string>> actors = synth::ModelActors(*store_);
    if (!actors.ok()) return actors.status();
    synth::ActorChoice actor_choice;
    if (Status s = CheckChoice(choice, *actors, actor_choice); !s.ok()) {
      http_status = 400;
      return s;
    }
    auto library = synth::LoadActorLibrary(*store_, actor_choice);
    if (!library.ok()) {
      http_status = 409;  // no model yet, or one to rebuild
      return library.status();
    }
    // A few libraries are kept (two pages on two actors, say); past four, the first other by
    // actor and library goes.
    while (loaded_.size() >= 4) {
      auto old = loaded_.begin();
      if (&old->second == current_) ++old;
      loaded_.erase(old);
    }
    Loaded entry;
    entry.library = std::move(library).value();
    entry.synthesizer = std::make_shared<synth::Synthesizer>(entry.library.library);
    it = loaded_.emplace(key, std::move(entry)).first;
  }
  current_ = &it->second;
  synthesizer_ = current_->synthesizer;
  return store_.get();
}

Result<SynthSession::PauseMap> SynthSession::Pauses(const LibraryChoice& choice,
                                                    int& http_status,
                                                    const store::PhonemeMap* previous,
                                                    const std::vector<uint64_t>& previous_keys) {
  // The library under the lock; the embedding after it (synthesis does not wait for a map).
  std::shared_ptr<const synth::NodeLibrary> library;
  int64_t generation = 0;
  {
    const std::unique_lock lock = Lock();
    Result<store::Store*> store = Current(choice, http_status);
    if (!store.ok()) return store.status();
    library = current_->library.own_library;
    generation = generation_;
  }
  const synth::NodeLibrary& lib = *library;
  const int dims = lib.dims();
  PauseMap out;
  pipeline::MapFrames frames(dims);
  std::vector<int> slots = lib.Candidates("pau");
  std::sort(slots.begin(), slots.end(), [&](int a, int b) {
    const database::MotionNode& x = lib.node(a).node;
    const database::MotionNode& y = lib.node(b).node;
    return x.take != y.take ? x.take < y.take : x.first_frame < y.first_frame;
  });
  for (const int slot : slots) {
    const synth::LibraryNode& ln = lib.node(slot);
    for (int64_t j = 0; j < ln.node.frames; ++j) {
      frames.Add(ln.node, ln.node.first_frame + j, ln.coefficients + j * dims);
    }
    out.nodes.push_back(ln.node);
  }
  Result<store::PhonemeMap> map = pipeline::EmbedFrames(
      "pau", frames, lib.basis().version, generation, {}, previous, previous_keys);
  if (!map.ok()) {
    http_status = 404;
    return map.status();
  }
  out.map = std::move(map).value();
  return out;
}

Result<json> SynthSession::Library(const LibraryChoice& choice, int& http_status) {
  const std::unique_lock lock = Lock();
  Result<store::Store*> store = Current(choice, http_status);
  if (!store.ok()) {
    // Several actors and none chosen: their names, for the page to offer.
    if (http_status != 400 || !choice.actor.empty() || !store_) return store.status();
    Result<std::vector<std::string>> actors = synth::ModelActors(*store_);
    if (!actors.ok() || actors->size() <= 1) return store.status();
    return json{{"actors", *actors},
                {"actor", nullptr},
                {"others", json::array()},
                {"own", true},
                {"candidates", 0},
                {"nonspeech", json::array()}};
  }
  const synth::NodeLibrary& lib = *current_->library.library;
  json nonspeech = json::array();
  for (const std::string& phone : lib.Phones()) {
    if (!align::IsNonSpeechLabel(phone)) continue;
    for (const int slot : lib.Candidates(phone)) {
      const database::MotionNode& n = lib.node(slot).node;
      nonspeech.push_back({{"id", n.id},
                           {"phone", n.phone},
                           {"take", n.take},
                           {"emotion", n.emotion},
                           {"seconds", n.end_s - n.start_s}});
    }
  }
  const synth::ActorLibrary& loaded = current_->library;
  return json{{"actors", loaded.actors},
              {"actor", loaded.actor},
              {"others", loaded.others},
              {"own", loaded.own},
              {"candidates", lib.candidates()},
              {"nonspeech", nonspeech}};
}

Result<std::shared_ptr<SpeechFile>> SynthSession::NewSpeech(const std::string& stem,
                                                            int64_t id,
                                                            const std::vector<uint8_t>* bytes) {
  Result<std::filesystem::path> dir = Scratch();
  if (!dir.ok()) return dir.status();
  auto speech = std::make_shared<SpeechFile>();
  speech->id = id;
  speech->path = (*dir / (stem + "_" + std::to_string(id) + ".wav")).string();
  if (bytes != nullptr) {
    std::ofstream file(speech->path, std::ios::binary);
    file.write(reinterpret_cast<const char*>(bytes->data()),
               static_cast<std::streamsize>(bytes->size()));
    if (!file.flush()) return Status::Error(speech->path + ": cannot write the speech");
  }
  return speech;
}

Status SynthSession::PhraseFromResult(int64_t from, SynthResult& out, int& http_status) {
  std::shared_ptr<const SynthResult> base;
  for (const auto& r : results_) {
    if (r->id == from) base = r;
  }
  if (!base) {
    http_status = 404;
    return Status::Error("from: synthesis " + std::to_string(from) +
                         ": no such result (the latest " + std::to_string(limits_.keep) +
                         " are kept)");
  }
  out.input.phones = base->input.phones;
  out.input.text = base->input.text;
  out.input.audio_path = base->input.audio_path;
  out.speech = base->speech;
  return Status::Ok();
}

Status SynthSession::PhraseFromSpeech(const SynthRequest& request,
                                      int64_t id,
                                      SynthResult& out,
                                      std::unique_lock<std::mutex>& lock,
                                      int& http_status) {
  // A new speech file, kept as the result's speech (removed when anything after this fails): the
  // uploaded recording aligned to its text, or the text spoken by Festival. Either takes a second
  // or so, so other requests (frames, speech, exports) go on meanwhile.
  const bool recorded = !request.recording.empty();
  Result<std::shared_ptr<SpeechFile>> speech =
      recorded ? NewSpeech("line", id, &request.recording) : NewSpeech("synth", id);
  if (!speech.ok()) {
    http_status = 500;
    return speech.status();
  }
  out.speech = *speech;
  const std::string& path = (*speech)->path;
  lock.unlock();
  Result<synth::SynthesisInput> made = Status::Error("");
  {
    align::ScopedFestivalLimits bounded({limits_.festival_time_limit_s, request.cancelled});
    made = recorded ? synth::InputFromRecording(request.text, request.emotion, path)
                    : synth::InputFromText(request.text, request.emotion, path);
  }
  Relock(lock);
  if (!made.ok() && made.message().find("festival stopped") != std::string::npos) {
    http_status = request.cancelled && request.cancelled() ? 499 : 503;
    return made.status();
  }
  if (!made.ok() && recorded) {
    // The file name means nothing to the page: the message starts with the recording.
    std::string message = made.message();
    if (message.rfind(path, 0) == 0) message = "the recording" + message.substr(path.size());
    http_status = 422;
    return Status::Error(message);
  }
  if (!made.ok()) return made.status();
  out.input = std::move(made).value();
  return Status::Ok();
}

Status SynthSession::PhraseFromTake(const std::string& take,
                                    int64_t id,
                                    store::Store& store,
                                    SynthResult& out,
                                    std::string& emotion,
                                    int& http_status) {
  const std::string name = "take \"" + take + "\"";
  Result<bool> has = store.HasTake(take);
  if (!has.ok() || !*has) {
    http_status = has.ok() ? 404 : 500;
    return has.ok() ? Status::Error(name + ": no such take") : has.status();
  }
  Result<std::optional<store::AlignmentRevision>> revision = store.LoadAlignment(take);
  if (!revision.ok() || !*revision) {
    http_status = revision.ok() ? 409 : 500;
    return revision.ok() ? Status::Error(name + " has no alignment") : revision.status();
  }
  auto phones = synth::ParsePhonemes((*revision)->alignment, name);
  if (!phones.ok()) return phones.status();
  out.input.phones = std::move(phones).value();
  store::LoadParts parts;
  parts.raw = parts.clean = parts.poses = false;
  Result<store::TakeRecord> record = store.LoadTake(take, parts);
  if (!record.ok()) {
    http_status = 500;
    return record.status();
  }
  out.input.text = record->meta.text;
  if (emotion.empty() && record->meta.emotion) {
    emotion = std::string(devices::EmotionName(*record->meta.emotion));
  }
  for (const store::Attachment& a : record->attachments) {
    if (a.kind != store::AttachmentKind::kAudio) continue;
    Result<std::shared_ptr<SpeechFile>> speech = NewSpeech("take", id, &a.bytes);
    if (!speech.ok()) {
      http_status = 500;
      return speech.status();
    }
    out.speech = *speech;
  }
  return Status::Ok();
}

Status SynthSession::Phrase(const SynthRequest& request,
                            int64_t id,
                            store::Store& store,
                            SynthResult& out,
                            std::unique_lock<std::mutex>& lock,
                            int& http_status) {
  http_status = 400;
  const int given = !request.text.empty() + !request.phonemes.empty() + !request.take.empty() +
                    (request.from != 0);
  if (given != 1) {
    return Status::Error(
        "give one of text (Festival speaks it, or a recording of it is aligned), phonemes (a "
        "label file's text), take (a captured take's alignment and speech) or from (a result's "
        "phrase)");
  }
  if (!request.recording.empty() && request.text.empty()) {
    return Status::Error("recording: give the text that was spoken with it");
  }
  if (const size_t chars = Utf8Length(request.text); chars > limits_.max_text_chars) {
    return Status::Error("text: " + std::to_string(chars) + " characters; at most " +
                         std::to_string(limits_.max_text_chars) + " are spoken at once");
  }
  std::string emotion = request.emotion;
  if (request.from != 0) {
    EFASE_RETURN_IF_ERROR(PhraseFromResult(request.from, out, http_status));
  } else if (!request.recording.empty() || !request.text.empty()) {
    EFASE_RETURN_IF_ERROR(PhraseFromSpeech(request, id, out, lock, http_status));
  } else if (!request.phonemes.empty()) {
    auto phones = synth::ParsePhonemes(request.phonemes, "phonemes");
    if (!phones.ok()) return phones.status();
    out.input.phones = std::move(phones).value();
  } else {
    EFASE_RETURN_IF_ERROR(PhraseFromTake(request.take, id, store, out, emotion, http_status));
  }
  if (out.speech) out.input.audio_path = out.speech->path;
  out.input.emotions.clear();
  if (!request.emotions.empty()) {
    auto emotions = synth::ParseEmotions(request.emotions, "emotions");
    if (!emotions.ok()) return emotions.status();
    out.input.emotions = std::move(emotions).value();
  } else if (!out.input.phones.empty()) {
    out.input.emotions.push_back(
        {emotion.empty() ? "neutral" : emotion, 0.0, out.input.phones.back().end});
  }
  if (!request.constraints.empty()) {
    auto constraints = synth::ParseConstraints(request.constraints, "constraints");
    if (!constraints.ok()) return constraints.status();
    out.input.constraints = std::move(constraints).value();
  }
  return Status::Ok();
}

Result<json> SynthSession::Synthesize(const SynthRequest& request,
                                      int& http_status,
                                      std::shared_ptr<const SynthResult>* kept) {
  http_status = 400;
  synth::SynthesisOptions options;
  options.dense_pairs = limits_.dense_pairs;
  if (!request.weights.empty()) {
    if (Status s = synth::ParseCostWeights(request.weights, options.costs); !s.ok()) {
      return Status::Error("weights: " + s.message());
    }
  }
  options.pause_nodes = request.pause_nodes;
  std::unique_lock lock = Lock();
  Result<store::Store*> store = Current(request.nodes, http_status);
  if (!store.ok()) return store.status();
  auto result = std::make_shared<SynthResult>();
  result->id = next_id_++;
  result->options = options;
  result->nodes = request.nodes;
  EFASE_RETURN_IF_ERROR(Phrase(request, result->id, **store, *result, lock, http_status));
  // Festival ran without the lock: a rebuild (or another request's library) may have moved on.
  store = Current(request.nodes, http_status);
  if (!store.ok()) return store.status();
  http_status = 400;
  synthesizer_->SetOptions(options);
  Result<synth::Synthesis> s = synthesizer_->Synthesize(result->input);
  if (!s.ok()) return s.status();
  result->synthesis = std::move(s).value();
  if (result->synthesis.timings.search == "pruned") {
    to_prepare_ = result->input;
    preparing_ = true;
    prepare_cv_.notify_one();
  }
  json report = json::parse(synth::SynthesisJson(result->synthesis, ""));
  report.erase("out");
  const std::string url = "/api/synth/" + std::to_string(result->id);
  report["id"] = result->id;
  report["from"] = request.from ? json(request.from) : json(nullptr);
  report["text"] = result->input.text;
  report["markers"] = result->synthesis.take.layout.names;
  report["frames_url"] = url + "/frames";
  // The speech by the id of the result that made it: one URL for every result of the phrase.
  report["audio_url"] = result->speech
                            ? json("/api/synth/" + std::to_string(result->speech->id) + "/audio")
                            : json(nullptr);
  if (kept) *kept = result;
  results_.push_back(std::move(result));
  auto bytes = [](const SynthResult& r) {
    std::error_code ec;
    const auto speech = r.speech ? std::filesystem::file_size(r.speech->path, ec) : 0;
    return r.synthesis.take.xyz.size() * sizeof(float) +
           r.synthesis.coefficients.size() * sizeof(float) + (ec ? 0 : speech);
  };
  size_t held = 0;
  for (const auto& r : results_) held += bytes(*r);
  while (results_.size() > 1 && (results_.size() > limits_.keep || held > limits_.keep_bytes)) {
    held -= bytes(*results_.front());
    results_.pop_front();
  }
  return report;
}

std::shared_ptr<const SynthResult> SynthSession::Find(int64_t id) const {
  const std::unique_lock lock = Lock();
  for (const auto& r : results_) {
    if (r->id == id) return r;
  }
  return nullptr;
}

std::shared_ptr<const SpeechFile> SynthSession::FindSpeech(int64_t id) const {
  const std::unique_lock lock = Lock();
  for (const auto& r : results_) {
    if (r->speech && r->speech->id == id) return r->speech;
  }
  return nullptr;
}

Result<Recommended> SynthSession::Recommend(int64_t id,
                                            int index,
                                            double relative_time,
                                            int& http_status) {
  std::shared_ptr<const SynthResult> result = Find(id);
  if (!result) {
    http_status = 404;
    return Status::Error("synthesis " + std::to_string(id) + ": no such result");
  }
  const std::unique_lock lock = Lock();
  Result<store::Store*> store = Current(result->nodes, http_status);
  if (!store.ok()) return store.status();
  http_status = 400;
  // Every candidate of the utterance, also when it is constrained now; the result's own weights.
  synth::SynthesisInput input = result->input;
  input.constraints.erase(index);
  synthesizer_->SetOptions(result->options);
  Result<synth::Recommendations> recs = synthesizer_->Recommend(input, index, relative_time);
  if (!recs.ok()) return recs.status();
  Recommended out;
  out.recommendations = std::move(recs).value();
  const synth::NodeLibrary& library = synthesizer_->library();
  for (const synth::Recommendation& n : out.recommendations.nodes) {
    const int slot = library.SlotOf(n.node);
    out.phones.push_back(slot < 0 ? "" : library.node(slot).node.phone);
  }
  const synth::ActorLibrary& loaded = current_->library;
  if (loaded.actors.size() > 1 && loaded.others.empty()) out.map_actor = loaded.actor;
  return out;
}

Result<std::string> SynthSession::Export(int64_t id, const std::string& format, int& http_status) {
  std::shared_ptr<const SynthResult> result = Find(id);
  http_status = 404;
  if (!result) return Status::Error("synthesis " + std::to_string(id) + ": no such result");
  http_status = 400;
  if (format != "c3d" && format != "trc" && format != "csv") {
    return Status::Error("format " + format + ": expected c3d, trc or csv");
  }
  // A folder per export, so the file has a plain name (a TRC writes it into its header).
  std::filesystem::path folder;
  {
    const std::unique_lock lock = Lock();
    Result<std::filesystem::path> dir = Scratch();
    http_status = 500;
    if (!dir.ok()) return dir.status();
    folder = *dir / ("export_" + std::to_string(next_export_++));
  }
  std::error_code ec;
  std::filesystem::create_directory(folder, ec);
  if (ec) return Status::Error(folder.string() + ": " + ec.message());
  struct Folder {
    std::filesystem::path path;
    ~Folder() {
      std::error_code ignored;
      std::filesystem::remove_all(path, ignored);
    }
  } written{folder};
  const std::filesystem::path path = folder / ("synthesis_" + std::to_string(id) + "." + format);
  EFASE_RETURN_IF_ERROR(synth::WriteSynthesis(path.string(), result->synthesis));
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

}  // namespace efase::preview
