#pragma once

// Synthesis for the stage server's requests: one synthesizer per model generation, so its
// transition matrices are kept between requests (another emotion or constraint only searches
// again) and dropped when a rebuild changes the model; the latest results are kept, with their
// input, for the pages to fetch their frames and speech, ask for recommendations, synthesize
// again from them with other emotions or constraints, and export them.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "base/status.h"
#include "synth/actors.h"
#include "synth/synthesizer.h"

#include "store/store.h"

namespace efase::preview {

// What a request asks for. The phrase is one of: `text` (Festival speaks it, `emotion` over the
// whole of it), `phonemes` (an alignment file's text), `take` (a captured take's latest
// alignment and its speech) or `from` (the phrase and speech of a kept result). `emotions` and
// `constraints` are their files' text, `weights` as `efase synth --weights` takes them. Without
// `emotions`, `emotion` holds over the whole phrase (for a take, its own emotion when `emotion`
// is empty).
// Whose nodes synthesize, in a database of several actors (synth/actors.h): `actor` (empty: the
// database's only one), `library` "own", "combined" or "others".
struct LibraryChoice {
  std::string actor;
  std::string library = "own";
  bool operator==(const LibraryChoice&) const = default;
};

struct SynthRequest {
  std::string text, emotion = "neutral", phonemes, emotions, constraints, weights;
  std::string take;
  LibraryChoice nodes;
  bool pause_nodes = false;  // pauses searched among the captured ones (efase synth --pause-nodes)
  int64_t from = 0;
  // A recorded line (WAV bytes) with `text`: the automatic aligner aligns it to the text, and it
  // is the result's speech.
  std::vector<uint8_t> recording;
  // Asked while Festival works: true when nobody waits for the answer any more (the client went
  // away), which stops it.
  std::function<bool()> cancelled;
};

// Bounds on what one request may cost and on what the session keeps.
struct SynthLimits {
  size_t max_text_chars = 2000;           // a text to speak or align (characters, not bytes)
  double festival_time_limit_s = 30;      // each Festival process a request starts
  size_t keep = 16;                       // results kept
  size_t keep_bytes = size_t{512} << 20;  // their markers, coefficients and speech together
  // Plans of more transitions than this are searched with the pruned search
  // (synth::SynthesisOptions::dense_pairs), and their other emotions prepared after them.
  int64_t dense_pairs = synth::SynthesisOptions{}.dense_pairs;
};

// A speech file the session wrote; removed with the last result that plays it. `id`: the result
// that made it (its /api/synth/ID/audio serves it while any result plays it).
struct SpeechFile {
  int64_t id = 0;
  std::string path;
  ~SpeechFile();
};

// A kept result: its input and what came of it.
struct SynthResult {
  int64_t id = 0;
  synth::SynthesisInput input;  // audio_path as speech->path
  std::shared_ptr<const SpeechFile> speech;
  synth::Synthesis synthesis;       // take: the markers (frames × markers × 3, mm, head frame)
  synth::SynthesisOptions options;  // its cost weights, for its recommendations
  LibraryChoice nodes;              // whose nodes, for its recommendations
};

// Recommendations with the phone of every candidate (a substitute may have another).
struct Recommended {
  synth::Recommendations recommendations;
  std::vector<std::string> phones;  // per recommendations.nodes entry
  // The actor whose own map shows them (a result of one actor's own nodes in a database of
  // several); "" for the stored map.
  std::string map_actor;
};

class SynthSession {
 public:
  // Speech files go to a folder of the session's own under `temp` (removed with the session).
  SynthSession(std::string db, std::filesystem::path temp, SynthLimits limits = {});
  ~SynthSession();
  SynthSession(const SynthSession&) = delete;
  SynthSession& operator=(const SynthSession&) = delete;

  // The `efase synth --json` report with `id`, `markers`, `frames_url`, `audio_url`, `text`
  // and `from`. On an error `http_status` says whose it is: 400 the request's (a text longer
  // than the limit included), 404 an unknown result or take, 409 a database without a model,
  // 500 the store's, 503 Festival stopped by its time limit, 499 the client gone. The oldest
  // results are dropped while more than `keep` are kept or they hold more than `keep_bytes`
  // (the newest always stays).
  // `kept`, when given, receives the result.
  Result<nlohmann::json> Synthesize(const SynthRequest& request,
                                    int& http_status,
                                    std::shared_ptr<const SynthResult>* kept = nullptr);
  // The library a choice gives, as JSON: `actors` (the database's), `actor`, `others`, `own`,
  // `candidates`, and `nonspeech` [{id, phone, take, emotion, seconds}] (its non-speech nodes,
  // which a page places into pauses); with several actors and none chosen, `actor` is null and
  // the library empty (no `others`, 0 candidates, no `nonspeech`). Errors as Synthesize's (400
  // for an actor the database does not hold).
  Result<nlohmann::json> Library(const LibraryChoice& choice, int& http_status);
  // The phoneme-Isomap of the pause nodes of a choice's library (its own actor's pauses; they
  // are made when a library is read, so the rebuild has no map of them), with those nodes.
  // Errors as Library's, and 404 when there are too few pause frames for a map.
  struct PauseMap {
    store::PhonemeMap map;
    std::vector<database::MotionNode> nodes;
  };
  // Made again, it keeps the orientation of `previous` (with its points' keys, FrameKey).
  Result<PauseMap> Pauses(const LibraryChoice& choice,
                          int& http_status,
                          const store::PhonemeMap* previous = nullptr,
                          const std::vector<uint64_t>& previous_keys = {});
  // A kept result, or null.
  std::shared_ptr<const SynthResult> Find(int64_t id) const;
  // The speech made by result `id`, while a kept result plays it; null otherwise.
  std::shared_ptr<const SpeechFile> FindSpeech(int64_t id) const;
  // The recommendations (synth::Synthesizer::Recommend) for input phone `index` of result `id`
  // at `relative_time`, by the model of now, with the result's other constraints (not one on
  // the utterance itself, so that all its candidates are there). Errors as Synthesize's.
  Result<Recommended> Recommend(int64_t id, int index, double relative_time, int& http_status);
  // The result's markers as a motion file of `format` ("c3d", "trc", "csv"): its bytes.
  Result<std::string> Export(int64_t id, const std::string& format, int& http_status);
  // Steps of the search's passes computed ahead for other emotions so far, and whether that is
  // going on (for tests and the server's status).
  int64_t steps_prepared() const { return steps_prepared_.load(); }
  bool preparing() const { return preparing_.load(); }

 private:
  // The session's store, with the synthesizer of `choice` for the model's generation now (made
  // again after a rebuild; kept for a few choices). Errors: 400 a bad choice, 409 no model (or
  // one to rebuild), 500 the store's. Holds mu_.
  Result<store::Store*> Current(const LibraryChoice& choice, int& http_status);
  // The folder for speech and exports, made on first need. Holds mu_.
  Result<std::filesystem::path> Scratch();
  // A speech file "<stem>_<id>.wav" in the scratch folder, holding `bytes` when given (removed
  // with the last result that plays it). Errors: the folder or the file not written. Holds mu_.
  Result<std::shared_ptr<SpeechFile>> NewSpeech(const std::string& stem,
                                                int64_t id,
                                                const std::vector<uint8_t>* bytes = nullptr);
  // The phrase of `request` (phones, text, speech). Holds mu_.
  // Festival runs with `lock` (on mu_) released.
  Status Phrase(const SynthRequest& request,
                int64_t id,
                store::Store& store,
                SynthResult& out,
                std::unique_lock<std::mutex>& lock,
                int& http_status);
  // Phrase's sources, one each: an earlier result's phrase, a new speech file (a recording
  // aligned to its text, or the text spoken by Festival), a stored take's alignment and speech.
  // `emotion` is the request's, or the take's when the request has none.
  Status PhraseFromResult(int64_t from, SynthResult& out, int& http_status);
  Status PhraseFromSpeech(const SynthRequest& request,
                          int64_t id,
                          SynthResult& out,
                          std::unique_lock<std::mutex>& lock,
                          int& http_status);
  Status PhraseFromTake(const std::string& take,
                        int64_t id,
                        store::Store& store,
                        SynthResult& out,
                        std::string& emotion,
                        int& http_status);

  // mu_ for a request: requests waiting for it go before the preparer's next step.
  std::unique_lock<std::mutex> Lock() const;
  void Relock(std::unique_lock<std::mutex>& lock) const;
  // The preparer: after a phrase searched with the pruned search and 0.4 s without another
  // search, its passes in the other emotions (synth::Synthesizer::PrepareEmotions), one step
  // at a time under mu_, so that the animator's next emotion is read off them; a request
  // waiting goes first, and a new search or the end of the session stops it between steps.
  void Prepare();

  std::string db_;
  std::filesystem::path temp_;
  std::filesystem::path scratch_;
  SynthLimits limits_;
  mutable std::mutex mu_;
  mutable std::atomic<int> waiting_{0};  // requests waiting for mu_
  std::atomic<int64_t> steps_prepared_{0};
  std::atomic<bool> preparing_{false};
  std::condition_variable prepare_cv_;
  std::optional<synth::SynthesisInput> to_prepare_;  // under mu_
  bool stopping_ = false;                            // under mu_
  std::unique_ptr<store::Store> store_;
  int64_t generation_ = -1;
  std::shared_ptr<synth::Synthesizer> synthesizer_;
  // The libraries of the generation now, by choice, each with its synthesizer (whose transition
  // matrices are kept while it is); `current_` the last one asked for.
  struct Loaded {
    synth::ActorLibrary library;
    std::shared_ptr<synth::Synthesizer> synthesizer;
  };
  std::map<std::string, Loaded> loaded_;
  const Loaded* current_ = nullptr;
  std::deque<std::shared_ptr<const SynthResult>> results_;
  int64_t next_id_ = 1;
  int64_t next_export_ = 1;
  std::thread preparer_;  // last: it starts once everything else is there
};

}  // namespace efase::preview
