// efase align auto: automatic alignment of speech to its text, of a file or of stored takes.

#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "align/auto_align.h"
#include "align/formats.h"
#include "app/commands.h"

#include "pipeline/auto_alignments.h"

namespace efase::app {
namespace {

nlohmann::json ReportJson(const align::AutoAlignment& a) {
  nlohmann::json phones = nlohmann::json::array(), words = nlohmann::json::array();
  for (size_t i = 0; i < a.alignment.phones.size(); ++i) {
    const align::Interval& p = a.alignment.phones[i];
    phones.push_back({{"phone", p.label},
                      {"start", p.start},
                      {"end", p.end},
                      {"confidence", p.confidence.value_or(0)}});
    if (p.frames_start) phones.back()["frames_start"] = *p.frames_start;
  }
  for (const align::Interval& w : a.alignment.words) {
    words.push_back({{"word", w.label}, {"start", w.start}, {"end", w.end}});
  }
  return {{"phones", phones},
          {"words", words},
          {"problems", a.warnings},
          {"audio_s", a.audio_s},
          {"match_per_frame", a.match_per_frame},
          {"timings",
           {{"resample_ms", a.timings.resample_ms},
            {"features_ms", a.timings.features_ms},
            {"scores_ms", a.timings.scores_ms},
            {"search_ms", a.timings.search_ms},
            {"align_ms", a.timings.total_ms}}}};
}

int RunFile(const std::string& wav, const std::string& text, const std::string& out, bool json) {
  if (text.empty()) throw UsageError{"align auto: give the text that was spoken with --text"};
  const align::AlignFormat format = FormatFor(out, "");
  const align::AudioInfo info = OrFail(align::ProbeWav(wav));
  const align::AutoAlignOptions options;
  if (info.seconds() > options.max_audio_s) {
    throw UsageError{wav + ": " + std::to_string(info.seconds()).substr(0, 6) +
                     " s of audio; the aligner takes at most " +
                     std::to_string(static_cast<int>(options.max_audio_s)) +
                     " s at a time (one take or line): cut it at its pauses"};
  }
  const align::Audio audio = OrFail(align::ReadWav(wav));
  Result<align::AutoAlignment> aligned = align::AutoAlignText(audio, text, options);
  if (!aligned.ok()) throw UsageError{wav + ": " + aligned.message()};
  OrFail(align::WriteAlignmentFile(out, aligned->alignment, format));
  if (json) {
    std::cout << ReportJson(*aligned).dump(2) << "\n";
  } else {
    for (const std::string& w : aligned->warnings)
      std::cerr << "efase: " << wav << ": " << w << "\n";
    std::cerr << "efase: align auto: " << aligned->alignment.words.size() << " words in "
              << aligned->audio_s
              << " s of audio: " << align::DescribeConfidence(aligned->alignment) << "; written to "
              << out << " (" << static_cast<int>(aligned->timings.total_ms) << " ms)\n";
  }
  return 0;
}

const char* WhatName(pipeline::AutoAlignOutcome::What what) {
  switch (what) {
    case pipeline::AutoAlignOutcome::What::kAligned:
      return "aligned";
    case pipeline::AutoAlignOutcome::What::kLeft:
      return "left";
    case pipeline::AutoAlignOutcome::What::kFailed:
      return "failed";
  }
  return "?";
}

int RunStore(const std::string& db,
             const std::string& take,
             bool all,
             const std::string& text,
             bool force,
             bool no_corrections,
             bool json) {
  if (take.empty() == !all) throw UsageError{"align auto: give --take ID or --all with --db"};
  if (all && !text.empty()) throw UsageError{"align auto: --text goes with --take ID, not --all"};
  std::unique_ptr<store::Store> store = OpenExistingStore(db);
  std::vector<std::string> ids;
  if (all) {
    for (const store::TakeSummary& t : OrFail(store->ListTakes())) ids.push_back(t.meta.id);
  } else {
    ids.push_back(take);
  }
  pipeline::AutoAlignTakesOptions options;
  options.force = force;
  options.text = text;
  options.learn_corrections = !no_corrections;
  const pipeline::AutoAlignReport report = OrFail(pipeline::AutoAlignTakes(
      *store, ids, options, [&](int done, int total, const pipeline::AutoAlignOutcome& o) {
        if (json || !all) return;  // one take: its outcome is the answer
        std::cerr << "[" << done << "/" << total << "] " << o.take << ": " << WhatName(o.what);
        if (o.what == pipeline::AutoAlignOutcome::What::kAligned) {
          std::cerr << " as revision " << o.revision;
        }
        std::cerr << ": " << o.message << "\n";
      }));
  if (all && !json) std::cerr << "efase: align auto: " << report.corrections << "\n";
  if (!all && report.failed > 0) throw UsageError{take + ": " + report.takes.front().message};
  if (!all && !json) {
    const pipeline::AutoAlignOutcome& o = report.takes.front();
    std::cout << "take " << o.take << ": " << WhatName(o.what)
              << (o.revision > 0 ? " as revision " + std::to_string(o.revision) : "") << ": "
              << o.message << "\n";
    return 0;
  }
  if (json) {
    nlohmann::json takes = nlohmann::json::array();
    for (const pipeline::AutoAlignOutcome& o : report.takes) {
      nlohmann::json t = {{"take", o.take}, {"what", WhatName(o.what)}, {"message", o.message}};
      if (o.revision > 0) t["revision"] = o.revision;
      takes.push_back(t);
    }
    std::cout << nlohmann::json{{"takes", takes},
                                {"aligned", report.aligned},
                                {"left", report.left},
                                {"failed", report.failed},
                                {"corrections", report.corrections},
                                {"timings",
                                 {{"pronounce_s", report.pronounce_s},
                                  {"align_s", report.align_s},
                                  {"total_s", report.total_s}}}}
                     .dump(2)
              << "\n";
  } else {
    std::cout << "aligned " << report.aligned << " takes, left " << report.left << ", failed "
              << report.failed << " (" << report.total_s << " s: Festival " << report.pronounce_s
              << " s, aligning " << report.align_s << " s)\n";
  }
  return 0;
}

}  // namespace

SubcommandAction AddAlignAuto(CLI::App& align) {
  CLI::App* cmd = align.add_subcommand("auto", "align speech to its text automatically");
  auto wav = std::make_shared<std::string>();
  auto text = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  auto db = std::make_shared<std::string>();
  auto take = std::make_shared<std::string>();
  auto all = std::make_shared<bool>(false);
  auto force = std::make_shared<bool>(false);
  auto no_corrections = std::make_shared<bool>(false);
  cmd->add_option("--db", *db);
  cmd->add_flag("--no-corrections", *no_corrections);
  cmd->add_option("--take", *take);
  cmd->add_flag("--all", *all);
  cmd->add_flag("--force", *force);
  cmd->add_option("wav", *wav);
  cmd->add_option("--text", *text);
  cmd->add_option("--out", *out);
  cmd->add_flag("--json", *json);
  return {cmd, [=] {
            if (!db->empty()) {
              if (!wav->empty() || !out->empty()) {
                throw UsageError{"align auto: WAV and --out go without --db"};
              }
              return RunStore(*db, *take, *all, *text, *force, *no_corrections, *json);
            }
            if (wav->empty() || out->empty()) {
              throw UsageError{"align auto: give WAV --text \"...\" --out FILE"};
            }
            if (*no_corrections) throw UsageError{"align auto: --no-corrections goes with --db"};
            return RunFile(*wav, *text, *out, *json);
          }};
}

}  // namespace efase::app
