#include "align/textgrid.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::align {
namespace {

std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << "cannot open " << path;
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteBytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

std::string Join(const std::vector<Problem>& problems) {
  std::string out;
  for (const Problem& problem : problems) {
    out += "line " + std::to_string(problem.line) + ": " + problem.message + "\n";
  }
  return out;
}

// Parses text that must be a TextGrid; problems go to `problems`.
TextGrid MustParse(const std::string& bytes, std::vector<Problem>& problems) {
  Result<TextGrid> grid = ParseTextGrid(bytes, problems);
  EXPECT_TRUE(grid.ok()) << grid.message();
  return grid.ok() ? *grid : TextGrid{};
}

// UTF-8 to UTF-16 with a byte-order mark.
std::string ToUtf16(const std::string& utf8, bool big_endian) {
  std::string out = big_endian ? "\xFE\xFF" : "\xFF\xFE";
  auto put = [&](unsigned unit) {
    const char hi = static_cast<char>(unit >> 8), lo = static_cast<char>(unit & 0xFF);
    out += big_endian ? hi : lo;
    out += big_endian ? lo : hi;
  };
  for (size_t i = 0; i < utf8.size();) {
    const auto c = static_cast<unsigned char>(utf8[i]);
    const int length = c < 0x80 ? 1 : c < 0xE0 ? 2 : c < 0xF0 ? 3 : 4;
    unsigned code = length == 1 ? c : c & (0x7F >> length);
    for (int k = 1; k < length; ++k) code = (code << 6) | (utf8[i + k] & 0x3F);
    i += length;
    if (code >= 0x10000) {
      put(0xD800 + ((code - 0x10000) >> 10));
      put(0xDC00 + ((code - 0x10000) & 0x3FF));
    } else {
      put(code);
    }
  }
  return out;
}

const TextGridTier* FindTier(const TextGrid& grid, const std::string& name) {
  for (const TextGridTier& tier : grid.tiers) {
    if (tier.name == name) return &tier;
  }
  return nullptr;
}

void ExpectSameTiers(const TextGrid& a, const TextGrid& b) {
  ASSERT_EQ(a.tiers.size(), b.tiers.size());
  for (size_t t = 0; t < a.tiers.size(); ++t) {
    const TextGridTier& x = a.tiers[t];
    const TextGridTier& y = b.tiers[t];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.points, y.points);
    ASSERT_EQ(x.items.size(), y.items.size()) << x.name;
    for (size_t k = 0; k < x.items.size(); ++k) {
      EXPECT_EQ(x.items[k].label, y.items[k].label);
      EXPECT_NEAR(x.items[k].start, y.items[k].start, 1e-9);
      EXPECT_NEAR(x.items[k].end, y.items[k].end, 1e-9);
    }
  }
}

const char kSmall[] = R"(File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 2
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 2
        intervals: size = 2
        intervals [1]:
            xmin = 0
            xmax = 1
            text = "pau"
        intervals [2]:
            xmin = 1
            xmax = 2
            text = "aa"
    item [2]:
        class = "TextTier"
        name = "events"
        xmin = 0
        xmax = 2
        points: size = 1
        points [1]:
            number = 0.5
            mark = "x"
)";

// kSmall with one line replaced (1-based).
std::string WithLine(int line, const std::string& replacement) {
  std::istringstream in(kSmall);
  std::string out, text;
  for (int n = 1; std::getline(in, text); ++n) out += (n == line ? replacement : text) + "\n";
  return out;
}

TEST(TextGrid, Nominal) {
  std::vector<Problem> problems;
  const TextGrid grid = MustParse(kSmall, problems);
  EXPECT_TRUE(problems.empty()) << Join(problems);
  EXPECT_EQ(grid.xmin, 0);
  EXPECT_EQ(grid.xmax, 2);
  ASSERT_EQ(grid.tiers.size(), 2u);
  EXPECT_FALSE(grid.tiers[0].points);
  ASSERT_EQ(grid.tiers[0].items.size(), 2u);
  EXPECT_EQ(grid.tiers[0].items[1].label, "aa");
  EXPECT_EQ(grid.tiers[0].items[1].start, 1);
  EXPECT_EQ(grid.tiers[0].items[1].end, 2);
  EXPECT_EQ(grid.tiers[0].items[1].line, 20);
  EXPECT_TRUE(grid.tiers[1].points);
  ASSERT_EQ(grid.tiers[1].items.size(), 1u);
  EXPECT_EQ(grid.tiers[1].items[0].start, 0.5);
  EXPECT_EQ(grid.tiers[1].items[0].end, 0.5);
  EXPECT_EQ(grid.tiers[1].items[0].line, 30);
  EXPECT_TRUE(LooksLikeTextGrid(kSmall));
}

TEST(TextGrid, ReadsEveryRealFile) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const nlohmann::json expected = testing::LoadExpected("textgrid");
  const std::filesystem::path dir = testing::SharedDataDir() / "textgrid";
  size_t files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() == ".TextGrid") {
      EXPECT_TRUE(expected.contains(entry.path().filename().string())) << entry.path();
      ++files;
    }
  }
  EXPECT_EQ(files, expected.size());
  for (const auto& [file, want] : expected.items()) {
    SCOPED_TRACE(file);
    const std::string bytes = ReadBytes(dir / file);
    EXPECT_TRUE(LooksLikeTextGrid(bytes));
    std::vector<Problem> problems;
    const TextGrid grid = MustParse(bytes, problems);
    EXPECT_TRUE(problems.empty()) << Join(problems);
    std::vector<std::string> names;
    for (const TextGridTier& tier : grid.tiers) names.push_back(tier.name);
    EXPECT_EQ(names, want["tiers"].get<std::vector<std::string>>());
    for (const char* name : {"phones", "words"}) {
      const TextGridTier* tier = FindTier(grid, name);
      ASSERT_NE(tier, nullptr) << name;
      EXPECT_FALSE(tier->points);
      const nlohmann::json& rows = want[name];
      ASSERT_EQ(tier->items.size(), rows.size()) << name;
      for (size_t k = 0; k < rows.size(); ++k) {
        EXPECT_EQ(tier->items[k].label, rows[k][0].get<std::string>()) << name << " " << k;
        EXPECT_NEAR(tier->items[k].start, rows[k][1].get<double>(), 1e-9);
        EXPECT_NEAR(tier->items[k].end, rows[k][2].get<double>(), 1e-9);
        EXPECT_GT(tier->items[k].line, 0);
      }
    }
    const TextGridTier* events = FindTier(grid, "events");
    ASSERT_NE(events, nullptr);
    EXPECT_TRUE(events->points);
    const nlohmann::json& rows = want["events"];
    ASSERT_EQ(events->items.size(), rows.size());
    for (size_t k = 0; k < rows.size(); ++k) {
      EXPECT_NEAR(events->items[k].start, rows[k][0].get<double>(), 1e-9);
      EXPECT_EQ(events->items[k].label, rows[k][1].get<std::string>());
    }
  }
}

TEST(TextGrid, RoundTripsEveryRealFile) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = testing::SharedDataDir() / "textgrid";
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".TextGrid") continue;
    SCOPED_TRACE(entry.path().filename().string());
    std::vector<Problem> problems;
    const TextGrid grid = MustParse(ReadBytes(entry.path()), problems);
    const TextGrid again = MustParse(WriteTextGrid(grid), problems);
    EXPECT_TRUE(problems.empty()) << Join(problems);
    EXPECT_EQ(again.xmin, grid.xmin);
    EXPECT_EQ(again.xmax, grid.xmax);
    ExpectSameTiers(grid, again);
  }
}

TEST(TextGrid, WriterQuotesAndRoundTripsNumbersExactly) {
  TextGrid grid;
  grid.xmax = 0.1 + 0.2;
  TextGridTier words{"say \"hi\"", false, {}};
  words.items = {{"", 0, 1.0 / 30}, {"\"naïve\"", 1.0 / 30, 0.1 + 0.2}};
  TextGridTier events{"events", true, {{"mid \"quoted\" point", 0.123456789012345678, 0}}};
  events.items[0].end = events.items[0].start;
  grid.tiers = {words, events};
  const std::string text = WriteTextGrid(grid);
  EXPECT_THAT(text, HasSubstr("name = \"say \"\"hi\"\"\"")) << text;
  EXPECT_THAT(text, HasSubstr("class = \"TextTier\""));
  EXPECT_THAT(text, HasSubstr("points: size = 1"));
  EXPECT_EQ(text.find('\r'), std::string::npos);
  std::vector<Problem> problems;
  const TextGrid again = MustParse(text, problems);
  EXPECT_TRUE(problems.empty()) << Join(problems);
  ExpectSameTiers(grid, again);
  EXPECT_EQ(again.xmax, 0.1 + 0.2);  // bit for bit
  EXPECT_EQ(again.tiers[0].items[0].end, 1.0 / 30);
  EXPECT_EQ(again.tiers[1].items[0].start, 0.123456789012345678);
}

TEST(TextGrid, ReadsShortFormatWithCommentsAndMultilineStrings) {
  const std::string text =
      "File type = \"ooTextFile\"\nObject class = \"TextGrid\"\n\n0 ! start\n1.5\n<exists>\n1\n"
      "\"IntervalTier\"\n\"w\"\n0\n1.5\n1\n0\n1.5\n\"two\nlines \"\"q\"\"\"\n";
  std::vector<Problem> problems;
  const TextGrid grid = MustParse(text, problems);
  EXPECT_TRUE(problems.empty()) << Join(problems);
  ASSERT_EQ(grid.tiers.size(), 1u);
  ASSERT_EQ(grid.tiers[0].items.size(), 1u);
  EXPECT_EQ(grid.tiers[0].items[0].label, "two\nlines \"q\"");
  EXPECT_EQ(grid.tiers[0].items[0].line, 13);
}

TEST(TextGrid, DecodesUtf8BomAndUtf16BothEndians) {
  const std::string text = WithLine(18, "            text = \"naïve 😀\"");
  for (const std::string& bytes :
       {"\xEF\xBB\xBF" + text, ToUtf16(text, false), ToUtf16(text, true)}) {
    std::vector<Problem> problems;
    const TextGrid grid = MustParse(bytes, problems);
    EXPECT_TRUE(problems.empty()) << Join(problems);
    EXPECT_TRUE(LooksLikeTextGrid(bytes));
    ASSERT_EQ(grid.tiers.size(), 2u);
    EXPECT_EQ(grid.tiers[0].items[0].label, "naïve 😀");
    EXPECT_EQ(grid.tiers[0].items[1].line, 20);
  }
}

TEST(TextGrid, RecognizesUtf16WhatEverItsFirstKilobyteEndsIn) {
  // Labels of emoji (surrogate pairs) and "é" at every alignment across the sniffed prefix.
  for (int shift = 0; shift < 4; ++shift) {
    std::string labels(shift, 'e');
    for (int i = 0; i < 200; ++i) labels += "😀é";
    const std::string text = WithLine(18, "text = \"" + labels + "\"");
    for (const bool big_endian : {false, true}) {
      EXPECT_TRUE(LooksLikeTextGrid(ToUtf16(text, big_endian))) << shift << " " << big_endian;
    }
  }
}

TEST(TextGrid, ReadsLatin1AsPraatDoes) {
  std::vector<Problem> problems;
  const TextGrid grid = MustParse(WithLine(18, "text = \"na\xEFve\""), problems);
  ASSERT_EQ(grid.tiers.size(), 2u);
  EXPECT_EQ(grid.tiers[0].items[0].label, "naïve");
}

TEST(TextGrid, RejectsBinaryJunk) {
  std::string junk;
  for (int i = 0; i < 300; ++i) junk += static_cast<char>((i * 7919 + 13) & 0xFF);
  std::vector<Problem> problems;
  const Result<TextGrid> grid = ParseTextGrid(junk, problems);
  ASSERT_FALSE(grid.ok());
  EXPECT_THAT(grid.message(), HasSubstr("not a TextGrid")) << grid.message();
  EXPECT_FALSE(LooksLikeTextGrid(junk));
  EXPECT_FALSE(ParseTextGrid("", problems).ok());
  const Result<TextGrid> other =
      ParseTextGrid("File type = \"ooTextFile\"\nObject class = \"Sound 2\"\n", problems);
  ASSERT_FALSE(other.ok());
  EXPECT_THAT(other.message(), HasSubstr("Sound 2")) << other.message();
}

TEST(TextGrid, RejectsOddLengthUtf16) {
  std::vector<Problem> problems;
  const std::string bytes = ToUtf16(kSmall, false) + "x";
  const Result<TextGrid> grid = ParseTextGrid(bytes, problems);
  ASSERT_FALSE(grid.ok());
  EXPECT_THAT(grid.message(), HasSubstr("odd byte count " + std::to_string(bytes.size())))
      << grid.message();
}

TEST(TextGrid, RejectsUnpairedSurrogate) {
  std::vector<Problem> problems;
  // BOM, 'F', then a high surrogate followed by 'i': offset 4.
  const Result<TextGrid> grid = ParseTextGrid(std::string("\xFE\xFF\0F\xD8\x01\0i", 8), problems);
  ASSERT_FALSE(grid.ok());
  EXPECT_THAT(grid.message(), HasSubstr("surrogate at byte offset 4")) << grid.message();
  const Result<TextGrid> low = ParseTextGrid(std::string("\xFF\xFE\x00\xDC", 4), problems);
  ASSERT_FALSE(low.ok());
  EXPECT_THAT(low.message(), HasSubstr("byte offset 2")) << low.message();
}

TEST(TextGrid, ReportsTruncatedFile) {
  const std::string text(kSmall);
  std::vector<Problem> problems;
  const TextGrid grid = MustParse(text.substr(0, text.find("text = \"aa")), problems);
  ASSERT_FALSE(problems.empty());
  EXPECT_THAT(Join(problems), HasSubstr("truncated")) << Join(problems);
  ASSERT_EQ(grid.tiers.size(), 1u);
  EXPECT_EQ(grid.tiers[0].items.size(), 1u);  // what could be read
  problems.clear();
  MustParse(text.substr(0, text.find("aa\"") + 1), problems);  // inside a string
  EXPECT_THAT(Join(problems), HasSubstr("never closed")) << Join(problems);
}

TEST(TextGrid, ReportsXmaxBeforeXmin) {
  std::vector<Problem> problems;
  const TextGrid grid = MustParse(WithLine(17, "            xmax = -1"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 17);
  EXPECT_THAT(problems[0].message, HasSubstr("xmax -1")) << problems[0].message;
  EXPECT_EQ(grid.tiers.size(), 2u);  // reading went on
  problems.clear();
  MustParse(WithLine(5, "xmax = -3"), problems);
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0].line, 5);
  EXPECT_THAT(problems[0].message, HasSubstr("grid"));
  problems.clear();
  MustParse(WithLine(13, "xmax = -3"), problems);
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0].line, 13);
}

TEST(TextGrid, ReportsCountsThatDoNotMatch) {
  std::vector<Problem> problems;
  TextGrid grid = MustParse(WithLine(14, "intervals: size = 999999999999"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 14);
  EXPECT_THAT(problems[0].message, HasSubstr("999999999999 but 2 follow"));
  EXPECT_EQ(grid.tiers.size(), 2u);
  problems.clear();
  grid = MustParse(WithLine(7, "size = 3"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 7);
  problems.clear();
  MustParse(WithLine(14, "intervals: size = 1"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 14);
}

TEST(TextGrid, ReportsOverlapsAndIntervalsOutsideTheirTier) {
  std::vector<Problem> problems;
  MustParse(WithLine(20, "xmin = 0.5"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 20);
  EXPECT_THAT(problems[0].message, HasSubstr("overlapping"));
  problems.clear();
  MustParse(WithLine(21, "xmax = 2.5"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_THAT(problems[0].message, HasSubstr("outside its tier"));
  problems.clear();
  MustParse(WithLine(30, "number = 7"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 30);
}

TEST(TextGrid, ReportsMalformedNumbers) {
  std::vector<Problem> problems;
  const TextGrid grid = MustParse(WithLine(17, "xmax = 1,0"), problems);
  ASSERT_EQ(problems.size(), 1u) << Join(problems);
  EXPECT_EQ(problems[0].line, 17);
  EXPECT_THAT(problems[0].message, HasSubstr("malformed number '1,0'"));
  EXPECT_EQ(grid.tiers.size(), 2u);
  problems.clear();
  MustParse(WithLine(17, "xmax = <exists>"), problems);
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 17);
  EXPECT_THAT(problems[0].message, HasSubstr("expected a number"));
}

// Praat reads what we write and saves it in its short format, which we read back.
TEST(TextGrid, PraatReadsWhatWeWrite) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  if (std::system("command -v praat > /dev/null 2>&1") != 0) GTEST_SKIP() << "praat not on PATH";
  const std::filesystem::path dir = testing::CreateTestDir();
  std::vector<Problem> problems;
  TextGrid grid =
      MustParse(ReadBytes(testing::SharedDataDir() / "textgrid/s01_long.TextGrid"), problems);
  grid.tiers[0].items[1].label = "two \"\" quotes ünï";
  WriteBytes(dir / "ours.TextGrid", WriteTextGrid(grid));
  WriteBytes(dir / "script.praat",
             "form Args\n  sentence In_path\n  sentence Out_path\nendform\n"
             "Read from file: in_path$\n"
             "n = Get number of intervals: 2\n"
             "start = Get start time of interval: 2, 3\n"
             "writeInfoLine: n, \" \", fixed$(start, 6)\n"
             "Save as short text file: out_path$\n");
  const std::string command = "cd '" + dir.string() + "' && praat --run script.praat " +
                              "ours.TextGrid praat.TextGrid > listing.txt 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << ReadBytes(dir / "listing.txt");
  EXPECT_EQ(ReadBytes(dir / "listing.txt"), "12 0.381900\n");
  const TextGrid again = MustParse(ReadBytes(dir / "praat.TextGrid"), problems);
  EXPECT_TRUE(problems.empty()) << Join(problems);
  ExpectSameTiers(grid, again);
}

}  // namespace
}  // namespace efase::align
