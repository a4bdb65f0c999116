// efase sim session / stream: the simulated capture stage.

#include <atomic>
#include <chrono>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <thread>

#include <unistd.h>

#include "app/commands.h"
#include "base/text.h"
#include "devices/motion_file.h"
#include "sim/session.h"
#include "sim/stream_server.h"

namespace efase::app {
namespace {

std::vector<devices::Emotion> ParseEmotions(const std::string& list) {
  std::vector<devices::Emotion> out;
  for (std::string_view name : SplitFields(list, ',')) {
    Result<devices::Emotion> e = devices::ParseEmotion(Trim(name));
    if (!e.ok()) throw UsageError{"--emotions: " + e.message()};
    out.push_back(*e);
  }
  return out;
}

int RunSession(const sim::SessionOptions& options) {
  WarnIfPlotsHaveNoText("sim session");  // the preview pictures of the mouth
  const bool tty = isatty(2) != 0;
  Result<sim::SessionSummary> summary = sim::GenerateSession(options, [&](int done, int total) {
    if (tty || done == total || done % 20 == 0) {
      std::cerr << (tty ? "\r" : "") << "efase: sim session: " << done << "/" << total << " takes"
                << (tty && done < total ? "" : "\n") << std::flush;
    }
  });
  if (!summary.ok()) throw UsageError{summary.message()};
  std::cerr << "efase: sim session: wrote " << summary->takes << " takes (" << summary->frames
            << " frames, " << summary->swaps << " label swaps) to " << options.out_dir << " in "
            << summary->total_s << " s (Festival " << summary->festival_s << " s)\n";
  return 0;
}

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop = true; }

// What the stream sends: the takes of a small simulated session (one sentence in the four
// emotions) one after another, or a marker file given with --take.
devices::Take StreamTake(const std::string& file, uint64_t seed) {
  if (!file.empty()) {
    Result<devices::Take> take = devices::ReadMotionFile(file);
    if (!take.ok()) throw UsageError{take.message()};
    if (!devices::ConvertToMillimetres(*take).ok()) throw UsageError{file + ": unknown units"};
    return std::move(take).value();
  }
  Result<sim::LiveStage> stage = sim::LiveStageTake(seed);
  if (!stage.ok()) throw UsageError{stage.message()};
  return std::move(stage->take);
}

struct StreamArgs {
  sim::StreamServerOptions server;
  std::string faults;
  std::string take_file;
  double duration_s = 0;  // 0: until interrupted
};

int RunStream(const StreamArgs& args) {
  sim::StreamServerOptions options = args.server;
  Result<sim::FaultSpec> faults = sim::ParseFaultSpec(args.faults);
  if (!faults.ok()) throw UsageError{"--faults: " + faults.message()};
  options.faults = *faults;
  const devices::Take take = StreamTake(args.take_file, options.seed);
  Result<std::unique_ptr<sim::StreamServer>> server = sim::StreamServer::Start(options, take);
  if (!server.ok()) throw UsageError{"sim stream: " + server.message()};
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::cerr << "efase: sim stream: " << take.markers() << " markers at " << take.meta.rate_hz
            << " Hz on tcp://" << options.bind_address << ":" << (*server)->port()
            << " (faults: " << sim::FormatFaultSpec(options.faults) << "); Ctrl-C stops\n";
  const auto start = std::chrono::steady_clock::now();
  auto next_report = start + std::chrono::seconds(5);
  while (!g_stop && (*server)->running()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const auto now = std::chrono::steady_clock::now();
    if (args.duration_s > 0 && now - start >= std::chrono::duration<double>(args.duration_s)) break;
    if (now >= next_report) {
      std::cerr << "efase: sim stream: " << sim::FormatStats((*server)->stats(), take.meta.rate_hz)
                << "\n";
      next_report += std::chrono::seconds(5);
    }
  }
  (*server)->Stop();
  const Status status = (*server)->status();
  std::cerr << "efase: sim stream: stopped: "
            << sim::FormatStats((*server)->stats(), take.meta.rate_hz) << "\n";
  if (!status.ok()) throw UsageError{"sim stream: " + status.message()};
  return 0;
}

}  // namespace

CommandSpec SimCommand() {
  return {"sim",
          "the simulated capture stage: sessions of takes, a live marker stream",
          "usage: efase sim session --out DIR [--sentences N] [--sentences-per-take K]\n"
          "                         [--emotions LIST] [--repetitions R] [--actors A]\n"
          "                         [--nonspeech] [--seed S] [--stage-alignment]\n"
          "  --out DIR        where session.json, takes/ and truth/ are written\n"
          "  --sentences N    sentences (paragraphs with K > 1), each spoken once in every\n"
          "                   emotion (default 4)\n"
          "  --sentences-per-take K\n"
          "                   generated sentences a take speaks as one paragraph, 1..100\n"
          "                   (default 1; 24 make a take of about a minute)\n"
          "  --emotions LIST  comma-separated: neutral,happy,angry,sad (default all four)\n"
          "  --repetitions R  each sentence spoken R times in each emotion, each time a little\n"
          "                   differently (pace, amplitude, targets), 1..20 (default 1);\n"
          "                   above 1 take ids end in _r1, _r2, ...\n"
          "  --actors A       actors with faces, speaking styles and resting expressions of\n"
          "                   their own, each speaking every take, 1..10 (default 1); above 1\n"
          "                   take ids start with a1_, a2_, ... and each take names its actor\n"
          "  --nonspeech      every actor also smiles, sighs, yawns and listens without words:\n"
          "                   takes ns_smile, ns_sigh, ns_yawn, ns_listening, tagged\n"
          "                   \"nonspeech\" in session.json, with their sound and no text\n"
          "  a session holds at most 20000 takes ((sentences x emotions + non-speech takes)\n"
          "  x repetitions x actors)\n"
          "  --seed S         the same seed gives the same files (default 1)\n"
          "  --stage-alignment also write the stage's alignment (the truth with jitter) as\n"
          "                   takes/ID.lab and \"lab\" in session.json\n"
          "Takes: 102-marker 120 Hz C3D (raw: head motion, noise, occlusions, label swaps),\n"
          "16 kHz WAV from Festival and the text, as a real stage delivers them (ingest aligns\n"
          "the speech itself); truth/ holds the clean head-motion-free markers, the head pose\n"
          "per frame and Festival's true alignment.\n"
          "\n"
          "usage: efase sim stream [--port P] [--bind 127.0.0.1] [--seed S] [--faults SPEC]\n"
          "                        [--take FILE] [--duration SECONDS]\n"
          "  sends a simulated face (or FILE, looped) live at its rate over TCP in the efase\n"
          "  marker stream format (devices/STREAM.md); port 0 picks a free one. SPEC: e.g.\n"
          "  drop:5,stall:2@10,jitter:3,burst:0.5@3,missing:0.05 (see devices/STREAM.md)\n",
          [](CLI::App& cmd) -> std::function<int()> {
            cmd.require_subcommand(1);
            CLI::App* session = cmd.add_subcommand("session", "generate a simulated session");
            auto options = std::make_shared<sim::SessionOptions>();
            auto emotions = std::make_shared<std::string>("neutral,happy,angry,sad");
            session->add_option("--out", options->out_dir)->required();
            session->add_option("--sentences", options->sentences);
            session->add_option("--sentences-per-take", options->sentences_per_take);
            session->add_option("--emotions", *emotions);
            session->add_option("--repetitions", options->repetitions);
            session->add_option("--actors", options->actors);
            session->add_flag("--nonspeech", options->nonspeech);
            session->add_option("--seed", options->seed);
            session->add_flag("--stage-alignment", options->stage_alignment);
            CLI::App* stream = cmd.add_subcommand("stream", "send a live marker stream");
            auto stream_args = std::make_shared<StreamArgs>();
            stream_args->server.port = 8765;
            stream->add_option("--port", stream_args->server.port);
            stream->add_option("--bind", stream_args->server.bind_address);
            stream->add_option("--seed", stream_args->server.seed);
            stream->add_option("--faults", stream_args->faults);
            stream->add_option("--take", stream_args->take_file);
            stream->add_option("--duration", stream_args->duration_s);
            return [=] {
              if (stream->parsed()) return RunStream(*stream_args);
              options->emotions = ParseEmotions(*emotions);
              const Status check = options->Check();
              if (!check.ok()) throw UsageError{"sim session: " + check.message()};
              return RunSession(*options);
            };
          }};
}

}  // namespace efase::app
