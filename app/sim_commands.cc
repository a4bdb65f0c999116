// efase sim session / stream: the simulated capture stage.

#include <iostream>
#include <sstream>

#include <unistd.h>

#include "app/commands.h"
#include "base/text.h"
#include "sim/session.h"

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

}  // namespace

CommandSpec SimCommand() {
  return {"sim",
          "the simulated capture stage: sessions of takes, a live marker stream",
          "usage: efase sim session --out DIR [--sentences N] [--emotions LIST] [--seed S]\n"
          "  --out DIR        where session.json, takes/ and truth/ are written\n"
          "  --sentences N    sentences, each spoken once in every emotion (default 4)\n"
          "  --emotions LIST  comma-separated: neutral,happy,angry,sad (default all four)\n"
          "  --seed S         the same seed gives the same files (default 1)\n"
          "Takes: 102-marker 120 Hz C3D (raw: head motion, noise, occlusions, label swaps),\n"
          "16 kHz WAV from Festival, and the automatic alignment; truth/ holds the clean\n"
          "head-motion-free markers, the head pose per frame and Festival's true alignment.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            cmd.require_subcommand(1);
            CLI::App* session = cmd.add_subcommand("session", "generate a simulated session");
            auto options = std::make_shared<sim::SessionOptions>();
            auto emotions = std::make_shared<std::string>("neutral,happy,angry,sad");
            session->add_option("--out", options->out_dir)->required();
            session->add_option("--sentences", options->sentences);
            session->add_option("--emotions", *emotions);
            session->add_option("--seed", options->seed);
            return [=] {
              options->emotions = ParseEmotions(*emotions);
              const Status check = options->Check();
              if (!check.ok()) throw UsageError{"sim session: " + check.message()};
              return RunSession(*options);
            };
          }};
}

}  // namespace efase::app
