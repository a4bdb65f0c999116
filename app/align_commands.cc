// efase align check / convert: phoneme-alignment files, without a database.

#include <cstdio>
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "align/audio.h"
#include "align/formats.h"
#include "align/spectrogram.h"
#include "app/commands.h"

#include "store/alignments.h"
#include "store/store.h"

namespace efase::app {
namespace {

using align::AlignFormat;

nlohmann::json IntervalsJson(const std::vector<align::Interval>& intervals, const char* key) {
  nlohmann::json out = nlohmann::json::array();
  for (const align::Interval& i : intervals) {
    nlohmann::json item = {{key, i.label}, {"start", i.start}, {"end", i.end}};
    if (i.confidence) item["confidence"] = *i.confidence;
    out.push_back(std::move(item));
  }
  return out;
}

// Problems go to stderr, one line each, "efase: FILE:LINE: what".
void PrintProblems(const std::string& path, const std::vector<align::Problem>& problems) {
  for (const align::Problem& p : problems) {
    std::cerr << "efase: " << path << (p.line > 0 ? ":" + std::to_string(p.line) : "") << ": "
              << p.message << "\n";
  }
}

int RunCheck(const std::string& path, const std::string& tier, bool json) {
  align::ReadOptions options;
  options.tier = tier;
  const align::ReadResult r = OrFail(align::ReadAlignmentFile(path, options));
  if (json) {
    nlohmann::json problems = nlohmann::json::array();
    for (const align::Problem& p : r.problems) {
      problems.push_back({{"line", p.line}, {"message", p.message}});
    }
    nlohmann::json out = {{"format", std::string(align::AlignFormatName(r.format))},
                          {"phones", IntervalsJson(r.alignment.phones, "phone")},
                          {"problems", problems}};
    if (!r.alignment.words.empty()) out["words"] = IntervalsJson(r.alignment.words, "word");
    std::cout << out.dump(2) << "\n";
  } else if (r.problems.empty()) {
    const double end = r.alignment.phones.empty() ? 0 : r.alignment.phones.back().end;
    std::cout << path << ": " << align::AlignFormatName(r.format) << ", "
              << r.alignment.phones.size() << " phones, " << r.alignment.words.size() << " words, "
              << end << " s; valid\n";
  }
  PrintProblems(path, r.problems);
  return r.problems.empty() ? 0 : 2;
}

}  // namespace

AlignFormat FormatFor(const std::string& out, const std::string& format) {
  if (!format.empty()) return OrFail(align::ParseAlignFormat(format));
  std::string ext = std::filesystem::path(out).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".textgrid") return AlignFormat::kTextGrid;
  if (ext == ".json") return AlignFormat::kJson;
  if (ext == ".lab") return AlignFormat::kFestival;
  if (ext == ".htk" || ext == ".mlf") return AlignFormat::kHtk;
  throw UsageError{out + ": give --format textgrid|festival|htk|json (the extension does not say)"};
}

namespace {

int RunConvert(const std::string& in, const std::string& out, const std::string& format) {
  const AlignFormat to = FormatFor(out, format);
  const align::ReadResult r = OrFail(align::ReadAlignmentFile(in));
  if (!r.problems.empty()) {
    PrintProblems(in, r.problems);
    return 2;
  }
  OrFail(align::WriteAlignmentFile(out, r.alignment, to));
  std::cerr << "efase: align convert: " << in << " (" << align::AlignFormatName(r.format) << ", "
            << r.alignment.phones.size() << " phones) written to " << out << " ("
            << align::AlignFormatName(to) << ")\n";
  return 0;
}

std::unique_ptr<store::Store> Open(const std::string& db) { return OrFail(store::Store::Open(db)); }

int RunImport(const std::string& db,
              const std::string& take,
              const std::string& file,
              const std::string& format,
              const std::string& author) {
  std::unique_ptr<store::Store> store = Open(db);
  if (!format.empty() && format != "auto") {
    const AlignFormat want = OrFail(align::ParseAlignFormat(format));
    const align::ReadResult r = OrFail(align::ReadAlignmentFile(file));
    if (r.format != want) {
      throw UsageError{file + ": is a " + std::string(align::AlignFormatName(r.format)) +
                       " file, not " + format};
    }
  }
  const int64_t revision = OrFail(store::ImportAlignmentFile(*store, take, file, author));
  std::cout << "take " << take << ": alignment revision " << revision << " imported from " << file
            << "\n";
  return 0;
}

int RunExport(const std::string& db,
              const std::string& take,
              const std::string& out,
              const std::string& format,
              int64_t revision) {
  const AlignFormat to = FormatFor(out, format);
  std::unique_ptr<store::Store> store = Open(db);
  const align::Alignment a = OrFail(store::LoadAlignmentRevision(*store, take, revision));
  OrFail(align::WriteAlignmentFile(out, a, to));
  std::cerr << "efase: align export: take " << take << " (" << a.phones.size()
            << " phones) written to " << out << " (" << align::AlignFormatName(to) << ")\n";
  return 0;
}

int RunShow(const std::string& db, const std::string& take, int64_t revision, bool json) {
  std::unique_ptr<store::Store> store = Open(db);
  const align::Alignment a = OrFail(store::LoadAlignmentRevision(*store, take, revision));
  const std::vector<store::AlignmentRevision> history = OrFail(store->AlignmentHistory(take));
  if (json) {
    nlohmann::json h = nlohmann::json::array();
    for (const store::AlignmentRevision& r : history) {
      h.push_back({{"revision", r.revision},
                   {"parent", r.parent ? nlohmann::json(*r.parent) : nlohmann::json(nullptr)},
                   {"author", r.author},
                   {"created", r.created},
                   {"description", r.description}});
    }
    nlohmann::json out = {{"take", take},
                          {"revision", revision > 0 ? revision : history.back().revision},
                          {"intervals", IntervalsJson(a.phones, "phone")},
                          {"history", h}};
    if (!a.words.empty()) out["words"] = IntervalsJson(a.words, "word");
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  for (const store::AlignmentRevision& r : history) {
    std::printf("revision %lld%s  %s  %s  %s\n",
                static_cast<long long>(r.revision),
                r.parent ? (" (on " + std::to_string(*r.parent) + ")").c_str() : "",
                r.created.c_str(),
                r.author.c_str(),
                r.description.c_str());
  }
  for (const align::Interval& i : a.phones) {
    std::printf("%9.4f %9.4f  %s\n", i.start, i.end, i.label.c_str());
  }
  return 0;
}

int RunRestore(const std::string& db,
               const std::string& take,
               int64_t revision,
               const std::string& author) {
  std::unique_ptr<store::Store> store = Open(db);
  const std::optional<store::AlignmentRevision> latest = OrFail(store->LoadAlignment(take));
  if (!latest) throw UsageError{"take \"" + take + "\" has no alignment yet"};
  const int64_t made = OrFail(store->RestoreAlignment(take, revision, latest->revision, author));
  std::cout << "take " << take << ": revision " << revision << " restored as revision " << made
            << "\n";
  return 0;
}

int RunSpectrogram(const std::string& wav,
                   const std::string& db,
                   const std::string& take,
                   const std::string& out,
                   const align::SpectrogramOptions& options) {
  align::Audio audio;
  std::string source = wav;
  if (!wav.empty()) {
    audio = OrFail(align::ReadWav(wav));
  } else {
    if (db.empty() || take.empty())
      throw UsageError{"align spectrogram: give a WAV or --db and --take"};
    std::unique_ptr<store::Store> store = Open(db);
    store::LoadParts parts;
    parts.raw = parts.clean = parts.poses = false;
    const store::TakeRecord r = OrFail(store->LoadTake(take, parts));
    const store::Attachment* a = nullptr;
    for (const store::Attachment& x : r.attachments) {
      if (x.kind == store::AttachmentKind::kAudio) a = &x;
    }
    if (a == nullptr) throw UsageError{"take \"" + take + "\" has no audio"};
    audio = OrFail(align::ReadWavBytes(a->bytes));
    source = "take " + take;
  }
  const align::Spectrogram sg =
      OrFail(align::ComputeSpectrogram(audio.Mono(), audio.rate_hz, options));
  OrFail(align::WriteSpectrogramPng(out, sg));
  std::cerr << "efase: align spectrogram: " << source << " (" << audio.seconds() << " s at "
            << audio.rate_hz << " Hz): " << sg.frames << " frames x " << sg.bins
            << " bins written to " << out << "\n";
  return 0;
}

}  // namespace

namespace {

// `efase align --help`.
constexpr const char* kAlignUsage =
    "usage: efase align check FILE [--tier NAME] [--json]\n"
    "  parses and validates an alignment file, no database. The format (festival, htk,\n"
    "  textgrid, json) is found from the content. Phones are mapped onto Festival's US\n"
    "  English set (ARPAbet with stress digits, any case; silence as pau). JSON: format,\n"
    "  phones [{phone, start, end}], words [{word, start, end}] where the file has them,\n"
    "  problems [{line, message}]. An invalid file exits 2 and lists its problems on\n"
    "  stderr, one line each (FILE:LINE: what).\n"
    "  --tier NAME: the TextGrid tier holding the phones (default \"phones\", else the\n"
    "  last interval tier)\n"
    "\n"
    "usage: efase align convert IN OUT [--format textgrid|festival|htk|json]\n"
    "  writes IN (any format, valid) as OUT; the format from --format or OUT's extension\n"
    "  (.TextGrid, .lab: Festival, .json). TextGrid: long text format, tiers phones and\n"
    "  words.\n"
    "\n"
    "usage: efase align import --db DB --take ID FILE [--format "
    "auto|festival|htk|textgrid|json]\n"
    "                          [--author NAME]\n"
    "  validates FILE against the take (its phones, its duration) and saves it as the\n"
    "  take's next alignment revision; a problem stores nothing\n"
    "usage: efase align export --db DB --take ID --out FILE [--format textgrid|festival|json]\n"
    "                          [--revision R]\n"
    "usage: efase align show --db DB --take ID [--revision R] [--json]\n"
    "  the revision's intervals and the take's revision history; JSON: take, revision,\n"
    "  intervals [{phone, start, end, confidence (the aligner's revisions)}], words,\n"
    "  history [{revision, parent, author,\n"
    "  created, description}]\n"
    "usage: efase align restore --db DB --take ID --revision R [--author NAME]\n"
    "  saves a copy of revision R as the take's newest revision\n"
    "usage: efase align auto WAV --text \"...\" --out FILE [--json]\n"
    "  aligns the speech in WAV (any rate, channels, 16/24-bit or float) to its text,\n"
    "  no database: Festival's pronunciations, the pocketsphinx-en-us acoustic model.\n"
    "  FILE by extension (.TextGrid .lab .json .htk). JSON: phones [{phone, start, end,\n"
    "  confidence}], words [{word, start, end}], problems, audio_s, match_per_frame,\n"
    "  timings. A text that does not match the speech, silence or noise, audio too short or\n"
    "  too long for the text: exit 2 with one line saying so.\n"
    "usage: efase align auto --db DB (--take ID | --all) [--text \"...\"] [--force]\n"
    "                        [--no-corrections] [--json]\n"
    "  aligns stored takes' speech to their texts and saves each as a new revision by\n"
    "  \"efase align auto\"; takes whose latest revision is someone else's (a linguist's, an\n"
    "  imported file) are left unless --force. --text: say this instead (one take). Once a\n"
    "  person has corrected 3 or more takes after the aligner, the boundaries are moved as\n"
    "  those corrections teach (this speaker's habits); --no-corrections: not.\n"
    "usage: efase align spectrogram (WAV | --db DB --take ID) --out FILE.png\n"
    "                               [--window N] [--hop N]\n"
    "  a picture of the audio's spectrogram (Hann window, default 512 samples, hop 128;\n"
    "  dB, low frequencies at the bottom)\n";

// Each subcommand's options and what it runs.
SubcommandAction AddCheck(CLI::App& cmd) {
  auto file = std::make_shared<std::string>();
  auto tier = std::make_shared<std::string>();
  auto json = std::make_shared<bool>(false);
  CLI::App* check = cmd.add_subcommand("check", "parse and validate a file");
  check->add_option("file", *file)->required();
  check->add_option("--tier", *tier);
  check->add_flag("--json", *json);
  return {check, [=] { return RunCheck(*file, *tier, *json); }};
}

SubcommandAction AddConvert(CLI::App& cmd) {
  auto in = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto format = std::make_shared<std::string>();
  CLI::App* convert = cmd.add_subcommand("convert", "convert a file");
  convert->add_option("in", *in)->required();
  convert->add_option("out", *out)->required();
  convert->add_option("--format", *format);
  return {convert, [=] { return RunConvert(*in, *out, *format); }};
}

SubcommandAction AddImport(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto take = std::make_shared<std::string>();
  auto file = std::make_shared<std::string>();
  auto format = std::make_shared<std::string>();
  auto author = std::make_shared<std::string>("efase align import");
  CLI::App* import = cmd.add_subcommand("import", "import a file as a new revision");
  import->add_option("--db", *db)->required();
  import->add_option("--take", *take)->required();
  import->add_option("file", *file)->required();
  import->add_option("--format", *format);
  import->add_option("--author", *author);
  return {import, [=] { return RunImport(*db, *take, *file, *format, *author); }};
}

SubcommandAction AddExport(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto take = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto format = std::make_shared<std::string>();
  auto revision = std::make_shared<int64_t>(0);
  CLI::App* exp = cmd.add_subcommand("export", "write a revision to a file");
  exp->add_option("--db", *db)->required();
  exp->add_option("--take", *take)->required();
  exp->add_option("--out", *out)->required();
  exp->add_option("--format", *format);
  exp->add_option("--revision", *revision);
  return {exp, [=] { return RunExport(*db, *take, *out, *format, *revision); }};
}

SubcommandAction AddShow(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto take = std::make_shared<std::string>();
  auto revision = std::make_shared<int64_t>(0);
  auto json = std::make_shared<bool>(false);
  CLI::App* show = cmd.add_subcommand("show", "show a revision and the history");
  show->add_option("--db", *db)->required();
  show->add_option("--take", *take)->required();
  show->add_option("--revision", *revision);
  show->add_flag("--json", *json);
  return {show, [=] { return RunShow(*db, *take, *revision, *json); }};
}

SubcommandAction AddRestore(CLI::App& cmd) {
  auto db = std::make_shared<std::string>();
  auto take = std::make_shared<std::string>();
  auto revision = std::make_shared<int64_t>(0);
  auto author = std::make_shared<std::string>("efase align import");
  CLI::App* restore = cmd.add_subcommand("restore", "restore an old revision");
  restore->add_option("--db", *db)->required();
  restore->add_option("--take", *take)->required();
  restore->add_option("--revision", *revision)->required();
  restore->add_option("--author", *author);
  return {restore, [=] { return RunRestore(*db, *take, *revision, *author); }};
}

SubcommandAction AddSpectrogram(CLI::App& cmd) {
  auto wav = std::make_shared<std::string>();
  auto db = std::make_shared<std::string>();
  auto take = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto sg = std::make_shared<align::SpectrogramOptions>();
  CLI::App* spectrogram = cmd.add_subcommand("spectrogram", "a picture of the audio");
  spectrogram->add_option("wav", *wav);
  spectrogram->add_option("--db", *db);
  spectrogram->add_option("--take", *take);
  spectrogram->add_option("--out", *out)->required();
  spectrogram->add_option("--window", sg->window);
  spectrogram->add_option("--hop", sg->hop);
  return {spectrogram, [=] { return RunSpectrogram(*wav, *db, *take, *out, *sg); }};
}

}  // namespace

CommandSpec AlignCommand() {
  return {"align",
          "phoneme alignments: automatic alignment, files (Festival, HTK, TextGrid, JSON), "
          "revisions",
          kAlignUsage,
          [](CLI::App& cmd) -> std::function<int()> {
            cmd.require_subcommand(1);
            return RunGiven({AddCheck(cmd),
                             AddConvert(cmd),
                             AddImport(cmd),
                             AddExport(cmd),
                             AddShow(cmd),
                             AddRestore(cmd),
                             AddSpectrogram(cmd),
                             AddAlignAuto(cmd)});
          }};
}

}  // namespace efase::app
