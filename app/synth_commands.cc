// efase synth: new animation from phonemes (or text), emotion modifiers and constraints.
// efase eval: synthesis of held-out takes measured against their captured motion.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/commands.h"
#include "base/text.h"
#include "devices/motion_file.h"
#include "synth/actors.h"
#include "synth/evaluate.h"
#include "synth/export.h"
#include "synth/input.h"
#include "synth/library.h"
#include "synth/synthesizer.h"

#include "store/store.h"

namespace efase::app {
namespace {

// Whose nodes synthesize, as synth and eval take it: --actor, --library, --with.
struct ActorArgs {
  std::string actor, library = "own", with;
};

void AddActorOptions(CLI::App& cmd, ActorArgs& a, const char* actor_help) {
  cmd.add_option("--actor", a.actor, actor_help);
  cmd.add_option("--library", a.library, "own (default), combined or others");
  cmd.add_option("--with", a.with, "the other actors of combined/others (default all)");
}

struct SynthArgs {
  std::string db, phonemes, emotions, constraints, text, emotion = "neutral", out, audio;
  std::string recording;  // a recorded line to align (--recording, or --audio naming a file)
  std::string method = "best";
  std::string weights;
  ActorArgs nodes;
  double rate = 0;
  uint64_t seed = 1;
  bool json = false;
  bool pause_nodes = false;
};

synth::SearchMethod MethodOf(const std::string& name) {
  if (name == "best") return synth::SearchMethod::kBest;
  if (name == "greedy") return synth::SearchMethod::kGreedy;
  if (name == "random") return synth::SearchMethod::kRandom;
  throw UsageError{"--method " + name + ": expected best, greedy or random"};
}

// Whose nodes synthesize: --actor, --library own|combined|others and --with A,B. `held_out`:
// for eval, where the target is the held-out takes' actor unless --actor says.
synth::ActorChoice ActorChoiceOf(const ActorArgs& a, bool held_out = false) {
  synth::ActorChoice choice;
  choice.actor = a.actor;
  if (Status s = synth::ParseLibraryKind(a.library, choice); !s.ok()) {
    throw UsageError{"--library " + s.message()};
  }
  if (!a.with.empty() && !choice.combined) {
    throw UsageError{"--with names the other actors of --library combined or others"};
  }
  if (choice.combined && a.actor.empty() && !held_out) {
    throw UsageError{"--library " + a.library + ": give the target actor with --actor"};
  }
  for (std::string_view name : SplitFields(a.with, ',')) {
    if (!Trim(name).empty()) choice.others.emplace_back(Trim(name));
  }
  return choice;
}

// What a library of several actors holds, for the summary ("" in a database of one actor).
std::string LibraryLine(const synth::ActorLibrary& l) {
  if (l.actors.size() <= 1) return "";
  const std::string count = std::to_string(l.library->candidates()) + " nodes";
  if (l.others.empty()) {
    return "library: " + l.actor + "'s own " + count + " (" + std::to_string(l.actors.size()) +
           " actors in the database; --library combined adds the others')";
  }
  return "library: " + (l.own ? l.actor + "'s own nodes and those of " : "the nodes of ") +
         Join(l.others, ", ") + " retargeted into " + l.actor + "'s face (" + count + ")";
}

// Usage errors of `efase synth` that need no database.
void CheckSynthArgs(const SynthArgs& a) {
  if (a.phonemes.empty() == a.text.empty()) {
    throw UsageError{"give either --phonemes FILE or --text \"...\""};
  }
  if (a.out.empty()) throw UsageError{"--out: give the file to write (.c3d, .trc or .csv)"};
  if (auto f = devices::FormatFromExtension(a.out); !f.ok()) throw UsageError{f.message()};
  if (!a.phonemes.empty() && (!a.audio.empty() || !a.recording.empty())) {
    throw UsageError{"--audio and --recording go with --text"};
  }
  if (!a.recording.empty() && !a.audio.empty()) {
    throw UsageError{"--recording LINE.wav is the speech: --audio goes without it"};
  }
  if (!(a.rate == 0 || (std::isfinite(a.rate) && a.rate > 0 && a.rate <= 10000))) {
    throw UsageError{"--rate " + std::to_string(a.rate) + ": expected a frame rate in Hz (> 0)"};
  }
}

// The phrase to synthesize: a recorded line aligned to its text (`recording`: its path), the
// text spoken by Festival, or a phoneme file with its emotions.
synth::SynthesisInput SynthInput(const SynthArgs& a, std::string& recording) {
  synth::SynthesisInput input;
  std::error_code ec;
  recording = a.recording;
  // --audio naming a file that exists is a recorded line too (said when it is done, and in the
  // error when the aligner refuses it).
  const bool audio_is_recording = recording.empty() && !a.text.empty() && !a.audio.empty() &&
                                  std::filesystem::exists(a.audio, ec);
  if (audio_is_recording) recording = a.audio;
  if (!recording.empty()) {
    // A recorded line: aligned to its text, and kept as the result's speech.
    Result<synth::SynthesisInput> aligned = synth::InputFromRecording(a.text, a.emotion, recording);
    if (!aligned.ok()) {
      throw UsageError{aligned.message() +
                       (audio_is_recording ? " (--audio names a file that exists, which is read as "
                                             "the recorded line; --recording says so)"
                                           : "")};
    }
    input = std::move(aligned).value();
  } else if (!a.text.empty()) {
    const std::string wav =
        a.audio.empty() ? std::filesystem::path(a.out).replace_extension(".wav").string() : a.audio;
    input = OrFail(synth::InputFromText(a.text, a.emotion, wav));
  } else {
    input.phones = OrFail(synth::ReadPhonemeFile(a.phonemes));
    if (!a.emotions.empty()) input.emotions = OrFail(synth::ReadEmotionFile(a.emotions));
  }
  return input;
}

// The one line `efase synth` ends with.
std::string SynthSummary(const synth::Synthesis& s,
                         double load_ms,
                         double wall,
                         const std::string& out) {
  int spoken = 0, constrained = 0;
  for (const auto& c : s.path) {
    spoken += c.node != 0;
    constrained += c.constrained;
  }
  char line[512];
  std::snprintf(
      line,
      sizeof line,
      "synthesized %zu phones (%d with motion nodes, %d constrained; %lld candidates): "
      "%lld frames at %g Hz, cost %.3f (transition %.3f, observation %.3f, emotion "
      "%.3f); search %.1f ms, synthesis %.1f ms, database load %.0f ms, all %.0f ms, peak "
      "memory %.0f MB -> %s",
      s.path.size(),
      spoken,
      constrained,
      static_cast<long long>(s.candidates),
      static_cast<long long>(s.take.frames()),
      s.rate_hz,
      s.cost.total,
      s.cost.transition,
      s.cost.observation,
      s.cost.emotion,
      s.timings.search_ms,
      s.timings.total_ms,
      load_ms,
      wall,
      s.timings.peak_rss_mb,
      out.c_str());
  return line;
}

int RunSynth(const SynthArgs& a) {
  CheckSynthArgs(a);
  const auto start = std::chrono::steady_clock::now();
  std::unique_ptr<store::Store> store = OpenExistingStore(a.db);
  // The database first, so that a database without a model writes no speech file.
  const auto load_start = std::chrono::steady_clock::now();
  const synth::ActorLibrary actors =
      OrFail(synth::LoadActorLibrary(*store, ActorChoiceOf(a.nodes)));
  const std::shared_ptr<const synth::NodeLibrary> library = actors.library;
  const double load_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - load_start)
          .count();
  std::string recording;
  synth::SynthesisInput input = SynthInput(a, recording);
  if (!a.constraints.empty()) input.constraints = OrFail(synth::ReadConstraintFile(a.constraints));
  synth::SynthesisOptions options;
  options.method = MethodOf(a.method);
  options.pause_nodes = a.pause_nodes;
  options.seed = a.seed;
  options.concat.rate_hz = a.rate;
  if (auto w = synth::ParseCostWeights(a.weights, options.costs); !w.ok()) {
    throw UsageError{"--weights: " + w.message()};
  }
  synth::Synthesizer synthesizer(library, options);
  synth::Synthesis s = OrFail(synthesizer.Synthesize(input));
  s.timings.load_ms = load_ms;
  OrFail(synth::WriteSynthesis(a.out, s));
  for (const std::string& w : s.warnings) std::cerr << "efase: synth: " << w << "\n";
  if (a.json) {
    std::cout << synth::SynthesisJson(s, a.out) << "\n";
    return 0;
  }
  const double wall =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  std::cout << SynthSummary(s, load_ms, wall, a.out) << "\n";
  if (const std::string line = LibraryLine(actors); !line.empty()) std::cout << line << "\n";
  if (!input.audio_path.empty()) {
    std::cout << "speech: " << input.audio_path
              << (recording.empty() ? "" : " (the recorded line, aligned to the text)") << "\n";
  }
  return 0;
}

struct EvalArgs {
  std::string db, session, takes, plot, markers, weights;
  ActorArgs nodes;
  double own_share = 1;
  bool json = false;
};

// Which nodes an evaluation drew on, when that is not simply the whole database's: other
// actors' nodes, or a share of the actor's own.
void PrintEvalLibrary(const synth::EvalReport& r) {
  if (r.others.empty() && r.own_sentences >= r.own_sentences_total) return;
  const std::string actor = r.actor.empty() ? "the actor" : r.actor;
  const std::string others = Join(r.others, ", ");
  std::string what = r.own ? actor + "'s own nodes" : "";
  if (!others.empty()) {
    what += (r.own ? " and the nodes of " : "the nodes of ") + others + " retargeted into " +
            actor + "'s face";
  }
  if (!r.own) {
    std::printf("library: %s\n", what.c_str());
    return;
  }
  std::printf("library: %s; own data: %d of %d sentences (%lld nodes)\n",
              what.c_str(),
              r.own_sentences,
              r.own_sentences_total,
              static_cast<long long>(r.own_nodes));
}

int RunEval(const EvalArgs& a) {
  std::unique_ptr<store::Store> store = OpenExistingStore(a.db);
  synth::EvalOptions options;
  options.session_path = a.session;
  for (std::string_view id : SplitFields(a.takes, ',')) {
    if (!Trim(id).empty()) options.takes.emplace_back(Trim(id));
  }
  if (!a.markers.empty()) {
    const std::vector<std::string_view> m = SplitFields(a.markers, ',');
    if (m.size() != 2) throw UsageError{"--markers: give CHEEK,LIP (two marker names)"};
    options.cheek_marker = std::string(Trim(m[0]));
    options.lip_marker = std::string(Trim(m[1]));
  }
  options.plot_dir = a.plot;
  options.actors = ActorChoiceOf(a.nodes, /*held_out=*/true);
  options.own_share = a.own_share;
  if (!(a.own_share > 0 && a.own_share <= 1)) {
    throw UsageError{"--own-share: expected a share of the actor's data in (0, 1]"};
  }
  if (!a.plot.empty()) WarnIfPlotsHaveNoText("eval");
  if (auto w = synth::ParseCostWeights(a.weights, options.synthesis.costs); !w.ok()) {
    throw UsageError{"--weights: " + w.message()};
  }
  const synth::EvalReport r = OrFail(synth::Evaluate(*store, options));
  if (a.json) {
    std::cout << synth::EvalJson(r) << "\n";
    return 0;
  }
  std::printf("held out %zu takes (%zu sentences left out, %lld nodes searched) in %.1f s\n",
              r.takes.size(),
              r.excluded_sentences.size(),
              static_cast<long long>(r.library_nodes),
              r.seconds);
  PrintEvalLibrary(r);
  std::printf("%-13s %9s %9s %9s %8s %12s %14s %16s\n",
              "method",
              "rmse mm",
              "speech",
              "pauses",
              "x floor",
              "lip rmse mm",
              "lip vert corr",
              "cheek vert corr");
  auto row = [](const synth::MethodScore& s, bool floor) {
    char ratio[16] = "-";
    if (floor) std::snprintf(ratio, sizeof ratio, "%.2f", s.floor_ratio);
    std::printf("%-13s %9.3f %9.3f %9.3f %8s %12.3f %14.3f %16.3f\n",
                s.method.c_str(),
                s.rmse_mm,
                s.speech_rmse_mm,
                s.pause_rmse_mm,
                ratio,
                s.lip_rmse_mm,
                s.lip_vertical_correlation,
                s.cheek_vertical_correlation);
  };
  for (const synth::MethodScore& s : r.mean) row(s, r.floor.has_value());
  if (r.floor) {
    row(*r.floor, false);
    std::printf(
        "floor: another capture of the same line (sentence, emotion, actor) on the take's phone "
        "times, over the %d takes that have one; x floor: each method's rmse over those takes "
        "as a multiple of it\n",
        r.floor_takes);
  }
  bool plots = false;
  for (const synth::TakeEval& t : r.takes) {
    if (!t.plot.empty()) std::printf("plot: %s\n", t.plot.c_str());
    plots = plots || !t.plot.empty();
  }
  if (plots) {
    std::printf(
        "plots: vertical trajectories of %s (top) and %s (bottom) in mm over seconds, captured "
        "in gray, synthesized (dp) in red, as each picture's legend says; pauses shaded, phone "
        "starts as lines\n",
        options.cheek_marker.c_str(),
        options.lip_marker.c_str());
  }
  return 0;
}

}  // namespace

CommandSpec EvalCommand() {
  return {"eval",
          "synthesize held-out takes and measure them against their captured motion",
          "usage: efase eval --db DB --takes ID,ID,... [--session session.json] [--plot DIR]\n"
          "                  [--markers CHEEK,LIP] [--weights NAME=V,...] [--json]\n"
          "                  [--actor NAME] [--library own|combined|others] [--with A,B]\n"
          "                  [--own-share F]\n"
          "  each take is synthesized from its own alignment and emotion with a database that\n"
          "  leaves out the takes' sentences, and compared with its captured motion (the clean\n"
          "  frames in the database; for a take only in the session, its ground truth): RMSE per\n"
          "  marker and over the lip markers, correlation of the lip and cheek markers' vertical\n"
          "  trajectories, for the search (dp), the search with pause nodes (dp_pauses) and the\n"
          "  baselines dp_no_pvc (without the position-velocity cost), greedy, random and\n"
          "  average_face (motionless); over speech and pauses; and against the repetition floor\n"
          "  (the line's other captures) where there is one. --plot: a PNG per take of the cheek\n"
          "  and lip markers (default CHK3a_R, LLO_C), synthesized against captured.\n"
          "  Several actors: the held-out takes' actor's own nodes (--library own), with every\n"
          "  other actor's retargeted into that face (combined), or the others' alone (others);\n"
          "  --with limits the others; --own-share F keeps the first F of the actor's other\n"
          "  sentences.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto a = std::make_shared<EvalArgs>();
            cmd.add_option("--db", a->db, "the motion database")->required();
            cmd.add_option("--session", a->session, "session.json (for takes not in the database)");
            cmd.add_option("--takes", a->takes, "held-out take ids, comma-separated")->required();
            cmd.add_option("--plot", a->plot, "folder for one trajectory PNG per take");
            cmd.add_option("--markers", a->markers, "the plotted cheek and lip markers");
            cmd.add_option("--weights", a->weights, "cost weights: name=value,... (synth/costs.h)");
            AddActorOptions(cmd, a->nodes, "the target actor (default: the takes')");
            cmd.add_option("--own-share", a->own_share, "share of the actor's own sentences kept");
            cmd.add_flag("--json", a->json, "print the report as JSON");
            return [a] { return RunEval(*a); };
          }};
}

CommandSpec SynthCommand() {
  return {
      "synth",
      "synthesize facial animation from phonemes or text, emotions and node constraints",
      "usage: efase synth --db DB --phonemes FILE [--emotions FILE] [--constraints FILE]\n"
      "                   --out FILE [--json] [--method best|greedy|random] [--rate HZ]\n"
      "                   [--weights NAME=V,...] [--pause-nodes]\n"
      "                   [--actor NAME] [--library own|combined|others] [--with A,B]\n"
      "usage: efase synth --db DB --text \"...\" [--emotion E] [--constraints FILE] --out FILE\n"
      "                   [--audio OUT.wav | --recording LINE.wav] [--json]\n"
      "  FILE formats: phonemes as Festival labels (\"end_time phone\" lines; HTK, TextGrid and\n"
      "  JSON alignments too), emotions as \"end_time emotion\" lines (neutral, happy, angry,\n"
      "  sad; default neutral throughout), constraints as \"phone_index node_id\" lines (phone\n"
      "  indices from 0, pauses counted). --text: Festival speaks the line (into --audio, by\n"
      "  default beside --out) and gives the phones and their timing. --recording LINE.wav (or\n"
      "  --audio naming a file that exists): a recorded line instead, which the automatic\n"
      "  aligner aligns to the text and which stays the result's speech. --out: .c3d, .trc, .csv\n"
      "  (the database's markers, mm, head motion removed). --json: path [{index, phone, node,\n"
      "  emotion, start, end, ...}], cost {total, transition, observation, emotion, ...},\n"
      "  timings {search_ms, total_ms, ...}, candidates. --method greedy|random: baselines.\n"
      "  --pause-nodes: pauses searched among the database's captured pauses (nodes with\n"
      "  negative ids) instead of relaxing towards the rest pose. A database of several actors:\n"
      "  --actor chooses whose nodes synthesize; --library combined adds the other actors'\n"
      "  (--with: some of them) retargeted into that actor's face, others uses theirs alone.\n",
      [](CLI::App& cmd) -> std::function<int()> {
        auto a = std::make_shared<SynthArgs>();
        cmd.add_option("--db", a->db, "the motion database")->required();
        cmd.add_option("--phonemes", a->phonemes, "phone file (Festival labels, ...)");
        cmd.add_option("--emotions", a->emotions, "emotion modifiers: end_time emotion lines");
        cmd.add_option("--constraints", a->constraints, "phone_index node_id lines");
        cmd.add_option("--text", a->text, "a line for Festival to speak");
        cmd.add_option("--emotion", a->emotion, "the emotion of --text (default neutral)");
        cmd.add_option("--out", a->out, "the animation: .c3d, .trc or .csv")->required();
        cmd.add_option("--audio",
                       a->audio,
                       "with --text: where Festival's speech goes; a file that exists is read "
                       "as a recorded line");
        cmd.add_option("--recording",
                       a->recording,
                       "with --text: a recorded line (WAV) to align and keep as the speech");
        cmd.add_option("--method", a->method, "best (default), greedy or random");
        cmd.add_option("--seed", a->seed, "for --method random");
        cmd.add_option("--rate", a->rate, "output frame rate (default: the database's)");
        cmd.add_option("--weights", a->weights, "cost weights: name=value,... (synth/costs.h)");
        cmd.add_flag("--pause-nodes", a->pause_nodes, "search pauses among captured ones");
        AddActorOptions(cmd, a->nodes, "whose nodes (a database of several actors)");
        cmd.add_flag("--json", a->json, "print the report as JSON");
        return [a] { return RunSynth(*a); };
      }};
}

}  // namespace efase::app
