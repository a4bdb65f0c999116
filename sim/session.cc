#include "sim/session.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>

#include <nlohmann/json.hpp>
#include <unistd.h>

#include "align/audio.h"
#include "devices/c3d_writer.h"
#include "devices/motion_file.h"
#include "sim/actors.h"
#include "sim/face_mesh.h"
#include "sim/festival.h"
#include "sim/nonspeech.h"
#include "sim/plot.h"
#include "sim/sentences.h"

namespace efase::sim {
namespace {

namespace fs = std::filesystem;
using devices::Emotion;

struct TakePlan {
  std::string id, sentence_id, text;
  Emotion emotion = Emotion::kNeutral;
  int actor = 0;                       // index into the session's actors
  int repetition = 1;                  // 1..repetitions
  std::optional<NonSpeech> nonspeech;  // a performance without words, not a sentence
};

// The actor's non-speech takes (SessionOptions.nonspeech), each `repetitions` times, neutral.
void PlanNonSpeech(const SessionOptions& o,
                   int actor,
                   const std::string& prefix,
                   std::vector<TakePlan>& plans) {
  for (NonSpeech kind : AllNonSpeech()) {
    const std::string name = "ns_" + std::string(NonSpeechName(kind));
    for (int r = 1; r <= o.repetitions; ++r) {
      const std::string rep = o.repetitions > 1 ? "_r" + std::to_string(r) : "";
      plans.push_back({prefix + name + rep, name, "", Emotion::kNeutral, actor, r, kind});
    }
  }
}

// Every actor speaks every sentence in every emotion `repetitions` times.
std::vector<TakePlan> PlanTakes(const SessionOptions& o) {
  const int per_take = o.sentences_per_take;
  const std::vector<std::string> sentences = MakeSentences(o.sentences * per_take, o.seed);
  std::vector<TakePlan> plans;
  for (int a = 0; a < o.actors; ++a) {
    const std::string actor = o.actors > 1 ? "a" + std::to_string(a + 1) + "_" : "";
    for (int s = 0; s < o.sentences; ++s) {
      char sid[16];
      std::snprintf(sid, sizeof sid, "s%03d", s + 1);
      std::string text;
      for (int k = 0; k < per_take; ++k) {
        if (k > 0) text += ' ';
        text += sentences[static_cast<size_t>(s * per_take + k)];
      }
      for (Emotion e : o.emotions) {
        for (int r = 1; r <= o.repetitions; ++r) {
          const std::string rep = o.repetitions > 1 ? "_r" + std::to_string(r) : "";
          plans.push_back({actor + sid + "_" + std::string(devices::EmotionName(e)) + rep,
                           sid,
                           text,
                           e,
                           a,
                           r,
                           std::nullopt});
        }
      }
    }
    if (o.nonspeech) PlanNonSpeech(o, a, actor, plans);
  }
  return plans;
}

devices::Take MakeTake(const TakePlan& plan,
                       const SimulatedActor& actor,
                       double rate_hz,
                       FloatBuffer xyz) {
  devices::Take take;
  take.meta.id = plan.id;
  take.meta.sentence_id = plan.sentence_id;
  take.meta.text = plan.text;
  take.meta.emotion = plan.emotion;
  take.meta.actor = actor.name;
  take.meta.session = "sim";
  take.meta.rate_hz = rate_hz;
  take.layout = actor.face.Layout();
  take.xyz = std::move(xyz);
  return take;
}

// Simulates one take whose true alignment Festival wrote; returns its swaps.
// What the generator wrote into a raw take, in the layout of shared/data's EXPECTED.json
// (frames 0, middle and last; points [x, y, z] or null), so the C3D checks that run on the real
// files run on the simulator's too, against values that never went through our reader.
nlohmann::json ExpectedEntry(const FloatBuffer& raw, int64_t frames, double rate_hz) {
  const std::vector<std::string>& names = DefaultFace().Layout().names;
  const auto markers = static_cast<int64_t>(names.size());
  nlohmann::json samples = nlohmann::json::object();
  for (int64_t f : {int64_t{0}, frames / 2, frames - 1}) {
    nlohmann::json points = nlohmann::json::array();
    for (int64_t m = 0; m < markers; ++m) {
      const float* p = raw.data() + (f * markers + m) * 3;
      points.push_back(std::isnan(p[0]) ? nlohmann::json() : nlohmann::json{p[0], p[1], p[2]});
    }
    samples[std::to_string(f)] = points;
  }
  return {{"processor", "intel"},
          {"storage", "float"},
          {"points", markers},
          {"frames", frames},
          {"first_frame", 1},
          {"rate", rate_hz},
          {"analog_channels", 0},
          {"labels", names},
          {"samples", samples}};
}

// A non-speech take's timing, written as its true alignment, and its sound.
Result<std::vector<Segment>> NonSpeechTiming(NonSpeech kind,
                                             const std::string& id,
                                             const fs::path& dir,
                                             std::mt19937_64& rng) {
  std::vector<Segment> segments = NonSpeechSegments(kind, rng);
  EFASE_RETURN_IF_ERROR(WriteFestivalLabels((dir / "truth" / (id + ".lab")).string(), segments));
  align::Audio audio;
  audio.rate_hz = 16000;
  audio.channels = 1;
  audio.samples = NonSpeechAudio(kind, segments[1], segments.back().end_s, rng);
  const std::vector<uint8_t> bytes = align::EncodeWav(audio);
  const fs::path wav = dir / "takes" / (id + ".wav");
  std::ofstream out(wav, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) return Status::Error(wav.string() + ": write failed");
  return segments;
}

Result<std::vector<Swap>> SimulateTake(const SessionOptions& o,
                                       const TakePlan& plan,
                                       const SimulatedActor& actor,
                                       uint64_t take_seed,
                                       const fs::path& dir,
                                       int64_t& frames,
                                       nlohmann::json& expected) {
  std::mt19937_64 rng(take_seed);
  const std::string truth_lab = (dir / "truth" / (plan.id + ".lab")).string();
  Result<std::vector<Segment>> segments = plan.nonspeech
                                              ? NonSpeechTiming(*plan.nonspeech, plan.id, dir, rng)
                                              : ReadFestivalLabels(truth_lab);
  if (!segments.ok()) return segments.status();
  frames = static_cast<int64_t>(std::ceil(segments->back().end_s * o.rate_hz));
  ArticulationOptions articulation;
  articulation.rate_hz = o.rate_hz;
  // The emotion's amplitude, the actor's, and this repetition's own within a few per cent.
  // Drawn from a generator of its own, as the pause motion is, so that the take's other draws
  // (targets, expression, head motion, the stage's faults) are what they were before either.
  std::mt19937_64 performance(take_seed ^ 0x9e3779b97f4a7c15ULL);
  articulation.pause_seed = performance();
  std::normal_distribution<double> repetition(1.0, 0.04);
  articulation.amplitude = StyleFor(plan.emotion).amplitude * actor.amplitude *
                           std::clamp(repetition(performance), 0.9, 1.1);
  articulation.decay_per_s = actor.decay_per_s;
  // A performance without words rests while it happens; it is added to the expression after.
  std::vector<Segment> spoken = *segments;
  if (plan.nonspeech) spoken = {{"pau", 0, segments->back().end_s}};
  Result<std::vector<FaceControls>> controls = Articulate(spoken, frames, articulation, rng);
  if (!controls.ok()) return controls.status();
  AddExpression(plan.emotion, o.rate_hz, *controls, rng, actor.rest);
  if (plan.nonspeech) AddNonSpeech(*plan.nonspeech, (*segments)[1], o.rate_hz, *controls);
  const FaceModel& face = actor.face;
  const size_t per_frame = 3 * face.markers.size();
  FloatBuffer clean(static_cast<size_t>(frames) * per_frame);
  for (int64_t f = 0; f < frames; ++f) {
    DeformFace(face, (*controls)[static_cast<size_t>(f)], clean.data() + f * per_frame);
  }
  const std::vector<HeadPose> poses = MakeHeadMotion(*controls, o.rate_hz, rng);
  std::vector<Swap> swaps;
  FloatBuffer raw = RecordStage(face, clean, poses, o.faults, rng, swaps);
  if (o.stage_alignment && !plan.nonspeech) {  // last: its random numbers change nothing else
    EFASE_RETURN_IF_ERROR(WriteFestivalLabels((dir / "takes" / (plan.id + ".lab")).string(),
                                              AutomaticAlignment(*segments, rng)));
  }
  EFASE_RETURN_IF_ERROR(
      devices::WritePoseCsv((dir / "truth" / (plan.id + ".pose.csv")).string(), poses));
  // A picture of the first sentence's mouth in every emotion, for people to look at.
  if (plan.sentence_id == "s001") {
    EFASE_RETURN_IF_ERROR(PlotMouth(
        (dir / "preview" / (plan.id + ".png")).string(), plan.id, clean, *segments, o.rate_hz));
  }
  EFASE_RETURN_IF_ERROR(devices::WriteC3dFile((dir / "truth" / (plan.id + ".c3d")).string(),
                                              MakeTake(plan, actor, o.rate_hz, std::move(clean))));
  expected[plan.id + ".c3d"] = ExpectedEntry(raw, frames, o.rate_hz);
  EFASE_RETURN_IF_ERROR(devices::WriteC3dFile((dir / "takes" / (plan.id + ".c3d")).string(),
                                              MakeTake(plan, actor, o.rate_hz, std::move(raw))));
  return swaps;
}

nlohmann::json TakeJson(const TakePlan& p,
                        const std::string& actor,
                        const std::vector<Swap>& swaps,
                        bool stage_alignment) {
  nlohmann::json swap_list = nlohmann::json::array();
  for (const Swap& s : swaps) {
    swap_list.push_back({{"a", s.a}, {"b", s.b}, {"first", s.first}, {"last", s.last}});
  }
  nlohmann::json take = {{"id", p.id},
                         {"sentence", p.sentence_id},
                         {"emotion", std::string(devices::EmotionName(p.emotion))},
                         {"actor", actor},
                         {"repetition", p.repetition},
                         {"c3d", "takes/" + p.id + ".c3d"},
                         {"wav", "takes/" + p.id + ".wav"},
                         {"truth",
                          {{"c3d", "truth/" + p.id + ".c3d"},
                           {"pose", "truth/" + p.id + ".pose.csv"},
                           {"lab", "truth/" + p.id + ".lab"},
                           {"swaps", swap_list}}}};
  if (p.nonspeech) {
    take["nonspeech"] = std::string(NonSpeechName(*p.nonspeech));
  } else {
    take["text"] = p.text;
  }
  if (stage_alignment && !p.nonspeech) take["lab"] = "takes/" + p.id + ".lab";
  return take;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

}  // namespace

Status SessionOptions::Check() const {
  if (out_dir.empty()) return Status::Error("SessionOptions.out_dir is empty");
  if (sentences < 1 || sentences > 10000) {
    return Status::Error("SessionOptions.sentences must be 1..10000, got " +
                         std::to_string(sentences));
  }
  if (sentences_per_take < 1 || sentences_per_take > 100) {
    return Status::Error("SessionOptions.sentences_per_take must be 1..100, got " +
                         std::to_string(sentences_per_take));
  }
  if (static_cast<int64_t>(sentences) * sentences_per_take > 10000) {
    return Status::Error(
        "SessionOptions: sentences × sentences_per_take must be at most 10000, "
        "got " +
        std::to_string(static_cast<int64_t>(sentences) * sentences_per_take));
  }
  if (repetitions < 1 || repetitions > 20) {
    return Status::Error("SessionOptions.repetitions must be 1..20, got " +
                         std::to_string(repetitions));
  }
  if (actors < 1 || actors > 10) {
    return Status::Error("SessionOptions.actors must be 1..10, got " + std::to_string(actors));
  }
  if (emotions.empty()) return Status::Error("SessionOptions.emotions is empty");
  const int64_t takes =
      (int64_t{sentences} * static_cast<int64_t>(emotions.size()) + (nonspeech ? 4 : 0)) *
      repetitions * actors;
  if (takes > 20000) {
    return Status::Error(
        "SessionOptions: (sentences × emotions + non-speech takes) × repetitions × actors is " +
        std::to_string(takes) + " takes; a simulated session holds at most 20000");
  }
  if (!(rate_hz > 0)) return Status::Error("SessionOptions.rate_hz must be > 0");
  return Status::Ok();
}

Result<SessionSummary> GenerateSession(const SessionOptions& o,
                                       const std::function<void(int, int)>& progress) {
  EFASE_RETURN_IF_ERROR(o.Check());
  const auto start = std::chrono::steady_clock::now();
  const fs::path dir = o.out_dir;
  std::error_code ec;
  fs::create_directories(dir / "takes", ec);
  fs::create_directories(dir / "truth", ec);
  fs::create_directories(dir / "preview", ec);
  if (ec) return Status::Error(o.out_dir + ": cannot create: " + ec.message());
  const std::vector<TakePlan> plans = PlanTakes(o);
  const std::vector<SimulatedActor> actors = MakeActors(o.actors, o.seed);
  std::vector<SpeechRequest> speech;
  // Each repetition has its own pace, within a few percent.
  std::mt19937_64 tempo_rng(o.seed ^ 0x7e3a5c1du);
  std::normal_distribution<double> tempo(1.0, 0.03);
  for (const TakePlan& p : plans) {
    if (p.nonspeech) continue;  // no words: its sound is made with its motion
    speech.push_back({p.text,
                      p.emotion,
                      actors[p.actor].tempo * std::clamp(tempo(tempo_rng), 0.92, 1.08),
                      (dir / "takes" / (p.id + ".wav")).string(),
                      (dir / "truth" / (p.id + ".lab")).string()});
  }
  SessionSummary summary;
  EFASE_RETURN_IF_ERROR(SpeakAll(speech, (dir / "festival.scm").string()));
  summary.festival_s = Seconds(start);
  nlohmann::json takes = nlohmann::json::array();
  nlohmann::json expected = nlohmann::json::object();
  for (size_t i = 0; i < plans.size(); ++i) {
    int64_t frames = 0;
    // Each take's randomness depends on the seed and its place only: same seed, same bytes.
    const SimulatedActor& actor = actors[plans[i].actor];
    Result<std::vector<Swap>> swaps = SimulateTake(
        o, plans[i], actor, o.seed * 1000003u + i * 7919u + 17u, dir, frames, expected);
    if (!swaps.ok()) return swaps.status().WithContext(plans[i].id);
    takes.push_back(TakeJson(plans[i], actor.name, *swaps, o.stage_alignment));
    summary.frames += frames;
    summary.swaps += static_cast<int>(swaps->size());
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(plans.size()));
  }
  // The face the markers lie on, as a face model (efase face add).
  fs::create_directories(dir / "face", ec);
  if (ec) return Status::Error((dir / "face").string() + ": cannot create: " + ec.message());
  EFASE_RETURN_IF_ERROR(WriteDefaultFaceModel((dir / "face").string()));
  nlohmann::json session = {{"rate", o.rate_hz},
                            {"markers", DefaultFace().Layout().names},
                            {"takes", takes},
                            {"face",
                             {{"obj", "face/face.obj"},
                              {"glb", "face/face.glb"},
                              {"correspondence", "face/face.correspondence.json"}}}};
  std::ofstream(dir / "takes" / "EXPECTED.json", std::ios::trunc) << expected.dump(1) << "\n";
  std::ofstream out(dir / "session.json", std::ios::trunc);
  out << session.dump(1) << "\n";
  if (!out) return Status::Error((dir / "session.json").string() + ": write failed");
  summary.takes = static_cast<int>(plans.size());
  summary.total_s = Seconds(start);
  return summary;
}

Result<LiveStage> LiveStageTake(uint64_t seed) {
  static std::atomic<int> serial{0};
  const fs::path dir = fs::temp_directory_path() / ("efase_stage_" + std::to_string(::getpid()) +
                                                    "_" + std::to_string(serial++));
  SessionOptions options;
  options.out_dir = dir.string();
  options.sentences = 1;
  options.seed = seed;
  Result<SessionSummary> summary = GenerateSession(options);
  LiveStage stage;
  devices::Take& all = stage.take;
  Status status = summary.status();
  for (size_t i = 0; status.ok() && i < options.emotions.size(); ++i) {
    const fs::path stem =
        dir / "takes" / ("s001_" + std::string(devices::EmotionName(options.emotions[i])));
    Result<devices::Take> take = devices::ReadMotionFile(stem.string() + ".c3d");
    Result<align::Audio> audio = align::ReadWav(stem.string() + ".wav");
    if (!take.ok()) {
      status = take.status();
      break;
    }
    if (!audio.ok()) {
      status = audio.status();
      break;
    }
    // The take's speech, cut or padded to exactly its frames' time.
    stage.audio_rate_hz = audio->rate_hz;
    std::vector<float> mono = audio->Mono();
    mono.resize(static_cast<size_t>(std::llround(static_cast<double>(take->frames()) /
                                                 take->meta.rate_hz * audio->rate_hz)),
                0.0f);
    stage.audio.insert(stage.audio.end(), mono.begin(), mono.end());
    if (all.layout.names.empty()) {
      all = std::move(take).value();
    } else {
      all.xyz.insert(all.xyz.end(), take->xyz.begin(), take->xyz.end());
    }
  }
  std::error_code ignored;
  fs::remove_all(dir, ignored);
  if (!status.ok()) return status;
  all.meta.id = "live";
  return stage;
}

}  // namespace efase::sim
