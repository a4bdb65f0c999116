// efase align check / convert: phoneme-alignment files, without a database.

#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "align/formats.h"
#include "app/commands.h"

namespace efase::app {
namespace {

using align::AlignFormat;

nlohmann::json IntervalsJson(const std::vector<align::Interval>& intervals, const char* key) {
  nlohmann::json out = nlohmann::json::array();
  for (const align::Interval& i : intervals) {
    out.push_back({{key, i.label}, {"start", i.start}, {"end", i.end}});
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

AlignFormat FormatFor(const std::string& out, const std::string& format) {
  if (!format.empty()) return OrFail(align::ParseAlignFormat(format));
  std::string ext = std::filesystem::path(out).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".textgrid") return AlignFormat::kTextGrid;
  if (ext == ".json") return AlignFormat::kJson;
  if (ext == ".lab") return AlignFormat::kFestival;
  throw UsageError{out + ": give --format textgrid|festival|htk|json (the extension does not say)"};
}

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

}  // namespace

CommandSpec AlignCommand() {
  return {"align",
          "phoneme alignments: check and convert files (Festival, HTK, TextGrid, JSON)",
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
          "  words.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            cmd.require_subcommand(1);
            CLI::App* check = cmd.add_subcommand("check", "parse and validate a file");
            auto file = std::make_shared<std::string>();
            auto tier = std::make_shared<std::string>();
            auto json = std::make_shared<bool>(false);
            check->add_option("file", *file)->required();
            check->add_option("--tier", *tier);
            check->add_flag("--json", *json);
            CLI::App* convert = cmd.add_subcommand("convert", "convert a file");
            auto in = std::make_shared<std::string>();
            auto out = std::make_shared<std::string>();
            auto format = std::make_shared<std::string>();
            convert->add_option("in", *in)->required();
            convert->add_option("out", *out)->required();
            convert->add_option("--format", *format);
            return [=] {
              if (check->parsed()) return RunCheck(*file, *tier, *json);
              return RunConvert(*in, *out, *format);
            };
          }};
}

}  // namespace efase::app
