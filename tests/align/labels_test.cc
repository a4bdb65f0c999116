#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "align/festival_labels.h"
#include "align/formats.h"
#include "align/htk_labels.h"
#include "align/json_alignment.h"
#include "align/phone_set.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::align {
namespace {

namespace fs = std::filesystem;

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

bool AnyMentions(const std::vector<Problem>& problems, const std::string& text) {
  for (const Problem& p : problems) {
    if (p.message.find(text) != std::string::npos) return true;
  }
  return false;
}

Alignment Sample() {
  Alignment a;
  a.phones = {{"pau", 0, 0.22},
              {"hh", 0.22, 0.2871},
              {"ax", 0.2871, 0.3294},
              {"l", 0.3294, 0.4111},
              {"ow", 0.4111, 0.5615},
              {"pau", 0.5615, 0.9}};
  a.words = {{"", 0, 0.22}, {"hello", 0.22, 0.5615}, {"", 0.5615, 0.9}};
  return a;
}

void ExpectSamePhones(const std::vector<Interval>& expected,
                      const std::vector<Interval>& actual,
                      double tolerance) {
  ASSERT_EQ(expected.size(), actual.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(expected[i].label, actual[i].label) << i;
    EXPECT_NEAR(expected[i].start, actual[i].start, tolerance) << i;
    EXPECT_NEAR(expected[i].end, actual[i].end, tolerance) << i;
  }
}

TEST(FestivalLabels, Nominal) {
  std::vector<Problem> problems;
  const Result<std::vector<Interval>> labels =
      ParseFestivalLabels("#\n0.2200 100 pau\n0.3819 100 ay\n", problems);
  ASSERT_TRUE(labels.ok()) << labels.message();
  EXPECT_TRUE(problems.empty());
  ASSERT_EQ(labels->size(), 2u);
  EXPECT_EQ((*labels)[1].label, "ay");
  EXPECT_DOUBLE_EQ((*labels)[1].start, 0.22);
  EXPECT_DOUBLE_EQ((*labels)[1].end, 0.3819);
  EXPECT_EQ((*labels)[1].line, 3);
}

TEST(FestivalLabels, MatchesFestivalFiles) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const nlohmann::json expected = testing::LoadExpected("festival");
  ASSERT_FALSE(expected.empty());
  for (const auto& [file, entry] : expected.items()) {
    SCOPED_TRACE(file);
    const Result<ReadResult> read =
        ReadAlignmentFile((testing::SharedDataDir() / "festival" / file).string());
    ASSERT_TRUE(read.ok()) << read.message();
    EXPECT_EQ(read->format, AlignFormat::kFestival);
    EXPECT_TRUE(read->problems.empty()) << FormatProblems(file, read->problems);
    std::vector<Interval> phones;
    for (const nlohmann::json& p : entry["phones"]) {
      phones.push_back({p[0].get<std::string>(), p[1].get<double>(), p[2].get<double>()});
    }
    ExpectSamePhones(phones, read->alignment.phones, 1e-9);
    EXPECT_EQ(read->alignment.phones.front().line, 2);
  }
}

TEST(FestivalLabels, ReadsWordsFiles) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const nlohmann::json expected = testing::LoadExpected("festival");
  for (const auto& [file, entry] : expected.items()) {
    const std::string words_file = file.substr(0, file.size() - 4) + ".words.lab";
    SCOPED_TRACE(words_file);
    const fs::path path = testing::SharedDataDir() / "festival" / words_file;
    std::vector<Problem> problems;
    const Result<std::vector<Interval>> words =
        ParseFestivalLabels(ReadBytes(path), problems, /*words=*/true);
    ASSERT_TRUE(words.ok()) << words.message();
    EXPECT_TRUE(problems.empty()) << FormatProblems(words_file, problems);
    // One interval per word of the text; the last word ends with the last spoken phone.
    std::istringstream text(entry["text"].get<std::string>());
    size_t count = 0;
    for (std::string word; text >> word;) ++count;
    EXPECT_EQ(words->size(), count);
    const nlohmann::json& phones = entry["phones"];
    EXPECT_NEAR(words->back().end, phones[phones.size() - 2][2].get<double>(), 1e-9);

    // As a file: the words tier, no phones (a words file alone is no take's alignment).
    const Result<ReadResult> read = ReadAlignmentFile(path.string());
    ASSERT_TRUE(read.ok()) << read.message();
    EXPECT_EQ(read->alignment.words.size(), count);
    EXPECT_TRUE(read->alignment.phones.empty());
    EXPECT_TRUE(AnyMentions(read->problems, "no phones"));
  }
}

TEST(FestivalLabels, JoinsWordsWithoutSegments) {
  const std::string text = "#\n1.7 100 because\n2.1 100 Jeff\n0.0000 100 's\n2.5 100 father\n";
  std::vector<Problem> problems;
  const Result<std::vector<Interval>> words = ParseFestivalLabels(text, problems, true);
  ASSERT_TRUE(words.ok()) << words.message();
  EXPECT_TRUE(problems.empty()) << FormatProblems("w.lab", problems);
  ExpectSamePhones({{"because", 0, 1.7}, {"Jeff's", 1.7, 2.1}, {"father", 2.1, 2.5}}, *words, 0);
  // In a phones file the same line is a decreasing time.
  problems.clear();
  ASSERT_TRUE(ParseFestivalLabels(text, problems).ok());
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].line, 4);
}

TEST(FestivalLabels, ReadsTwoColumnForm) {
  const Result<ReadResult> read =
      ReadAlignment("0.22 pau\n0.38 ay\n\n# a comment\n0.70 pau\n", "table1.txt");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kFestival);
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("table1.txt", read->problems);
  ExpectSamePhones(
      {{"pau", 0, 0.22}, {"ay", 0.22, 0.38}, {"pau", 0.38, 0.70}}, read->alignment.phones, 1e-12);
  EXPECT_EQ(read->alignment.phones[2].line, 5);
}

TEST(FestivalLabels, ReadsEspsHeaderAndCrlf) {
  const std::string text =
      "signal s01\r\nseparator ;\r\nnfields 1\r\n#\r\n0.2200 121 pau ; extra\r\n"
      "0.3819 121 AY1\r\n0.5 121 sil\r\n";
  const Result<ReadResult> read = ReadAlignment(text, "s01.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("s01.lab", read->problems);
  ExpectSamePhones({{"pau", 0, 0.22}, {"ay", 0.22, 0.3819}, {"pau", 0.3819, 0.5}},
                   read->alignment.phones,
                   1e-12);
  EXPECT_EQ(read->alignment.phones[0].line, 5);
}

TEST(FestivalLabels, ReportsNonNumberTime) {
  const Result<ReadResult> read =
      ReadAlignment("#\n0.22 100 pau\n0,38 100 ay\n0.5 100 m\n", "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_FALSE(read->problems.empty());
  EXPECT_EQ(read->problems[0].line, 3);
  EXPECT_THAT(read->problems[0].message, HasSubstr("'0,38'"));
}

TEST(FestivalLabels, ReportsDecreasingTime) {
  const Result<ReadResult> read =
      ReadAlignment("#\n0.22 100 pau\n0.1 100 ay\n0.5 100 m\n", "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->problems.size(), 1u) << FormatProblems("a.lab", read->problems);
  EXPECT_EQ(read->problems[0].line, 3);
  EXPECT_THAT(read->problems[0].message, HasSubstr("before the previous end"));
}

TEST(FestivalLabels, ReportsMissingLabel) {
  const Result<ReadResult> read = ReadAlignment("#\n0.22 100 pau\n0.3 100\n0.5 100 m\n", "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->problems.size(), 1u) << FormatProblems("a.lab", read->problems);
  EXPECT_EQ(read->problems[0].line, 3);
  EXPECT_THAT(read->problems[0].message, HasSubstr("missing label"));
}

TEST(FestivalLabels, ReportsUnknownPhoneWithLine) {
  const Result<ReadResult> read = ReadAlignment("#\n0.22 100 pau\n0.3 100 qq\n", "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->problems.size(), 2u) << FormatProblems("a.lab", read->problems);
  EXPECT_EQ(read->problems[0].line, 3);
  EXPECT_THAT(read->problems[0].message, HasSubstr("'qq'"));
  EXPECT_TRUE(AnyMentions(read->problems, "only silence"));
}

TEST(HtkLabels, RoundTrip) {
  const Alignment sample = Sample();
  const std::string text = WriteAlignment(sample, AlignFormat::kHtk);
  EXPECT_EQ(text.substr(0, 22), "0 2200000 pau\n2200000 ");
  const Result<ReadResult> read = ReadAlignment(text, "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kHtk);
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("a.lab", read->problems);
  ExpectSamePhones(sample.phones, read->alignment.phones, 1e-9);
}

TEST(HtkLabels, RoundingNeverMakesAnIntervalTooShort) {
  // Intervals from just at the shortest length up, at boundaries anywhere between two 100 ns
  // units: each valid alignment written as HTK reads back valid, every boundary within a unit
  // or two of where it was.
  {
    // At the edge: 0.01000005 s rounds up to 100001 units, its end 9.999999995 µs later
    // (within the check's slack) rounds down to 100100: 99 units unless the writer gives one back.
    Alignment a;
    a.phones = {{"pau", 0, 0.01000005, 1},
                {"ay", 0.01000005, 0.010010049999995, 2},
                {"pau", 0.010010049999995, 0.1, 3}};
    Alignment fixed;
    ASSERT_TRUE(Validate(a, {}, &fixed).empty());
    const std::string text = WriteHtkLabels(fixed.phones);
    EXPECT_THAT(text, HasSubstr("100001 100101 ay")) << text;
    const Result<ReadResult> read = ReadAlignment(text, "a.lab");
    ASSERT_TRUE(read.ok()) << read.message();
    EXPECT_TRUE(read->problems.empty()) << FormatProblems("a.lab", read->problems) << "\n" << text;
  }
  std::mt19937_64 random(7);
  std::uniform_real_distribution<double> length(kMinIntervalSeconds * (1 - 1e-10),
                                                kMinIntervalSeconds * 1.3);
  for (int trial = 0; trial < 200; ++trial) {
    Alignment a;
    double t = std::uniform_real_distribution<double>(0.01, 0.02)(random);
    a.phones.push_back({"pau", 0, t, 1});
    for (int k = 0; k < 6; ++k) {
      const double end = t + length(random);
      a.phones.push_back({k % 2 ? "m" : "ay", t, end, k + 2});
      t = end;
    }
    a.phones.push_back({"pau", t, t + 0.1, 8});
    Alignment fixed;
    const std::vector<Problem> problems = Validate(a, {}, &fixed);
    if (!problems.empty()) continue;  // just under the shortest once its start was joined
    const std::string text = WriteHtkLabels(fixed.phones);
    const Result<ReadResult> read = ReadAlignment(text, "a.lab");
    ASSERT_TRUE(read.ok()) << read.message();
    ASSERT_TRUE(read->problems.empty()) << FormatProblems("a.lab", read->problems) << "\n" << text;
    ASSERT_EQ(read->alignment.phones.size(), fixed.phones.size());
    for (size_t k = 0; k < fixed.phones.size(); ++k) {
      EXPECT_NEAR(read->alignment.phones[k].end, fixed.phones[k].end, 1e-6) << text;
    }
  }
}

TEST(HtkLabels, IgnoresExtraColumnsAndMapsArpabet) {
  const Result<ReadResult> read =
      ReadAlignment("0 2000000 sil -12.5\n2000000 3500000 AH0 -3.1 hello\n", "x.rec");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kHtk);
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("x.rec", read->problems);
  ExpectSamePhones({{"pau", 0, 0.2}, {"ah", 0.2, 0.35}}, read->alignment.phones, 1e-12);
}

TEST(HtkLabels, ReportsOverlapWithLine) {
  const Result<ReadResult> read =
      ReadAlignment("0 2000000 pau\n2000000 4000000 ay\n3000000 5000000 m\n", "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->problems.size(), 1u) << FormatProblems("a.lab", read->problems);
  EXPECT_EQ(read->problems[0].line, 3);
  EXPECT_THAT(read->problems[0].message, HasSubstr("overlap"));
}

TEST(HtkLabels, ReportsMalformedLine) {
  std::vector<Problem> problems;
  const Result<std::vector<Interval>> labels =
      ParseHtkLabels("0 2000000 pau\n2000000 x ay\n2000000 3000000\n", problems);
  ASSERT_TRUE(labels.ok()) << labels.message();
  ASSERT_EQ(problems.size(), 2u);
  EXPECT_EQ(problems[0].line, 2);
  EXPECT_THAT(problems[0].message,
              HasSubstr("integer times in 100 ns units, found '2000000 x ay'"));
  EXPECT_EQ(problems[1].line, 3);
  EXPECT_THAT(problems[1].message, HasSubstr("missing label"));
}

TEST(JsonAlignment, RoundTrip) {
  const Alignment sample = Sample();
  const std::string text = WriteAlignment(sample, AlignFormat::kJson);
  const nlohmann::json parsed = nlohmann::json::parse(text);
  EXPECT_EQ(parsed["phones"][1]["phone"], "hh");
  EXPECT_EQ(parsed["words"][1]["word"], "hello");
  const Result<ReadResult> read = ReadAlignment(text, "a.json");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kJson);
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("a.json", read->problems);
  ExpectSamePhones(sample.phones, read->alignment.phones, 0);
  ExpectSamePhones(sample.words, read->alignment.words, 0);
}

TEST(JsonAlignment, KeepsTheSearchsStartsAndRefusesOnesThatAreNotNumbers) {
  std::vector<Problem> problems;
  const Alignment a =
      ParseJsonAlignment(
          R"({"phones": [{"phone": "pau", "start": 0, "end": 0.5, "frames_start": "early"},
                         {"phone": "a", "start": 0.5, "end": 0.8, "frames_start": 0.48},
                         {"phone": "b", "start": 0.8, "end": 1, "frames_start": null}]})",
          problems)
          .value();
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_THAT(problems[0].message, HasSubstr("phones[0]: \"frames_start\" must be a number"));
  ASSERT_EQ(a.phones.size(), 2u);
  EXPECT_EQ(a.phones[0].frames_start, 0.48);
  EXPECT_FALSE(a.phones[1].frames_start.has_value());  // null: none
  EXPECT_THAT(WriteJsonAlignment(a), HasSubstr("\"frames_start\": 0.48"));
}

TEST(JsonAlignment, RejectsNotAnAlignment) {
  EXPECT_THAT(ReadAlignment("{\"phones\": 3}", "a.json"),
              FailsWith("a.json", "expected a \"phones\" array of {phone, start, end}"));
  EXPECT_THAT(ReadAlignment("{\"phones\": [", "a.json"), FailsWith("a.json", "not valid JSON"));
  std::vector<Problem> problems;
  EXPECT_THAT(ParseJsonAlignment("[1, 2]", problems),
              FailsWith("expected a JSON object, found array"));
}

TEST(JsonAlignment, ReportsBadElement) {
  const Result<ReadResult> read = ReadAlignment(
      R"({"phones": [{"phone": "ay", "start": 0, "end": 0.2}, {"phone": "m", "start": "x"}]})",
      "a.json");
  ASSERT_TRUE(read.ok()) << read.message();
  ASSERT_EQ(read->problems.size(), 1u) << FormatProblems("a.json", read->problems);
  EXPECT_THAT(read->problems[0].message, HasSubstr("phones[1]"));
}

TEST(FestivalLabels, RoundTrip) {
  const Alignment sample = Sample();
  const std::string text = WriteAlignment(sample, AlignFormat::kFestival);
  EXPECT_EQ(text.substr(0, 17), "#\n0.22 100 pau\n0.");
  const Result<ReadResult> read = ReadAlignment(text, "a.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("a.lab", read->problems);
  ExpectSamePhones(sample.phones, read->alignment.phones, 1e-9);
}

TEST(TextGridAlignment, RoundTrip) {
  const Alignment sample = Sample();
  const std::string text = WriteAlignment(sample, AlignFormat::kTextGrid);
  const Result<ReadResult> read = ReadAlignment(text, "a.TextGrid");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kTextGrid);
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("a.TextGrid", read->problems);
  ExpectSamePhones(sample.phones, read->alignment.phones, 1e-9);
  ExpectSamePhones(sample.words, read->alignment.words, 1e-9);
}

// A Montreal Forced Aligner TextGrid: words then phones tiers, ARPAbet, "" for silence.
const char kMfaTextGrid[] = R"(File type = "ooTextFile"
Object class = "TextGrid"

xmin = 0
xmax = 0.6
tiers? <exists>
size = 2
item []:
    item [1]:
        class = "IntervalTier"
        name = "words"
        xmin = 0
        xmax = 0.6
        intervals: size = 2
        intervals [1]:
            xmin = 0
            xmax = 0.2
            text = ""
        intervals [2]:
            xmin = 0.2
            xmax = 0.6
            text = "am"
    item [2]:
        class = "IntervalTier"
        name = "phones"
        xmin = 0
        xmax = 0.6
        intervals: size = 3
        intervals [1]:
            xmin = 0
            xmax = 0.2
            text = ""
        intervals [2]:
            xmin = 0.2
            xmax = 0.4
            text = "AE1"
        intervals [3]:
            xmin = 0.4
            xmax = 0.6
            text = "QQ"
)";

TEST(TextGridAlignment, ReadsMfaTiers) {
  const Result<ReadResult> read = ReadAlignment(kMfaTextGrid, "mfa.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kTextGrid);
  ASSERT_EQ(read->alignment.phones.size(), 3u);
  EXPECT_EQ(read->alignment.phones[0].label, "pau");
  EXPECT_EQ(read->alignment.phones[1].label, "ae");
  ASSERT_EQ(read->alignment.words.size(), 2u);
  EXPECT_EQ(read->alignment.words[0].label, "");
  EXPECT_EQ(read->alignment.words[1].label, "am");
  ASSERT_EQ(read->problems.size(), 1u) << FormatProblems("mfa.lab", read->problems);
  EXPECT_THAT(read->problems[0].message, HasSubstr("'QQ'"));
  EXPECT_GT(read->problems[0].line, 30);

  ReadOptions options;
  options.tier = "Words";
  const Result<ReadResult> words = ReadAlignment(kMfaTextGrid, "mfa.TextGrid", options);
  ASSERT_TRUE(words.ok()) << words.message();
  EXPECT_EQ(words->alignment.phones.size(), 2u);
  options.tier = "syllables";
  const Result<ReadResult> missing = ReadAlignment(kMfaTextGrid, "mfa.TextGrid", options);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("'syllables'")) << missing.message();
}

TEST(DetectAlignFormat, ByContent) {
  EXPECT_EQ(DetectAlignFormat("#\n0.22 100 pau\n", "s01.txt").value(), AlignFormat::kFestival);
  EXPECT_EQ(DetectAlignFormat("0.22 pau\n0.5 ay\n", "t.txt").value(), AlignFormat::kFestival);
  EXPECT_EQ(DetectAlignFormat("0 2200000 pau\n", "s01.lab").value(), AlignFormat::kHtk);
  EXPECT_EQ(DetectAlignFormat(" {\"phones\": []}", "s01.lab").value(), AlignFormat::kJson);
  EXPECT_EQ(DetectAlignFormat(kMfaTextGrid, "s01.lab").value(), AlignFormat::kTextGrid);
  // Nothing in the content: the extension decides.
  EXPECT_EQ(DetectAlignFormat("", "a.TextGrid").value(), AlignFormat::kTextGrid);
  EXPECT_EQ(DetectAlignFormat("", "a.json").value(), AlignFormat::kJson);
  EXPECT_FALSE(DetectAlignFormat("hello there\n", "a.txt").ok());
}

TEST(DetectAlignFormat, Utf16TextGridNamedLab) {
  const std::string utf8 = WriteAlignment(Sample(), AlignFormat::kTextGrid);
  std::string utf16 = "\xFF\xFE";  // UTF-16LE with its mark, as Praat writes non-ASCII labels
  for (char c : utf8) {
    utf16 += c;
    utf16 += '\0';
  }
  EXPECT_EQ(DetectAlignFormat(utf16, "s01.lab").value(), AlignFormat::kTextGrid);
  const Result<ReadResult> read = ReadAlignment(utf16, "s01.lab");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_TRUE(read->problems.empty()) << FormatProblems("s01.lab", read->problems);
  ExpectSamePhones(Sample().phones, read->alignment.phones, 1e-9);
}

TEST(ReadAlignment, RejectsJunkBytes) {
  std::string junk;
  for (int i = 0; i < 256; ++i) junk += static_cast<char>((i * 37 + 11) % 256);
  const Result<ReadResult> read = ReadAlignment(junk, "junk.lab");
  ASSERT_FALSE(read.ok());
  EXPECT_THAT(read.message(), HasSubstr("junk.lab")) << read.message();
  EXPECT_FALSE(ReadAlignment("lorem ipsum\ndolor sit\n", "junk.lab").ok());
  EXPECT_FALSE(ReadAlignment("", "empty.lab").ok());
}

TEST(ReadAlignmentFile, RefusesLargeFile) {
  const fs::path path = testing::CreateTestDir() / "big.lab";
  WriteBytes(path, "#\n");
  fs::resize_file(path, (64u << 20) + 1);  // sparse: nothing is written
  const Result<ReadResult> read = ReadAlignmentFile(path.string());
  ASSERT_FALSE(read.ok());
  EXPECT_THAT(read.message(), HasSubstr("67108865 bytes")) << read.message();
  EXPECT_FALSE(ReadAlignmentFile((testing::CreateTestDir() / "missing.lab").string()).ok());
}

TEST(ReadAlignmentFile, WritesAndReadsNonAsciiPath) {
  const fs::path dir = testing::CreateTestDir();
  for (AlignFormat format :
       {AlignFormat::kFestival, AlignFormat::kHtk, AlignFormat::kJson, AlignFormat::kTextGrid}) {
    const std::string path = (dir / ("sätz_" + std::string(AlignFormatName(format)))).string();
    ASSERT_TRUE(WriteAlignmentFile(path, Sample(), format).ok());
    const Result<ReadResult> read = ReadAlignmentFile(path);
    ASSERT_TRUE(read.ok()) << read.message();
    EXPECT_EQ(read->format, format);
    EXPECT_TRUE(read->problems.empty()) << FormatProblems(path, read->problems);
    ExpectSamePhones(Sample().phones, read->alignment.phones, 1e-9);
  }
  EXPECT_FALSE(
      WriteAlignmentFile((dir / "no" / "such.lab").string(), Sample(), AlignFormat::kJson).ok());
}

TEST(AlignFormatName, RoundTrip) {
  for (AlignFormat format :
       {AlignFormat::kFestival, AlignFormat::kHtk, AlignFormat::kTextGrid, AlignFormat::kJson}) {
    EXPECT_EQ(ParseAlignFormat(AlignFormatName(format)).value(), format);
  }
  EXPECT_EQ(ParseAlignFormat("TextGrid").value(), AlignFormat::kTextGrid);
  EXPECT_FALSE(ParseAlignFormat("praat").ok());
}

TEST(FestivalInterop, ReadsLabelsFestivalWrites) {
  if (std::system("command -v festival > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "festival is not on PATH";
  }
  const fs::path dir = testing::CreateTestDir();
  const fs::path labels = dir / "hello.lab";
  const fs::path script = dir / "say.scm";
  WriteBytes(script,
             "(voice_kal_diphone)\n"
             "(set! u (utt.synth (eval (list 'Utterance 'Text \"Hello world.\"))))\n"
             "(utt.save.segs u \"" +
                 labels.string() + "\")\n");
  const std::string command =
      "festival --batch '" + script.string() + "' > '" + (dir / "log.txt").string() + "' 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << ReadBytes(dir / "log.txt");
  const Result<ReadResult> read = ReadAlignmentFile(labels.string());
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->format, AlignFormat::kFestival);
  EXPECT_TRUE(read->problems.empty()) << FormatProblems(labels.string(), read->problems);
  ASSERT_GE(read->alignment.phones.size(), 5u);
  for (const Interval& phone : read->alignment.phones) {
    EXPECT_TRUE(IsFestivalPhone(phone.label)) << phone.label;
  }
  EXPECT_GT(read->alignment.phones.back().end, 0.5);
}

}  // namespace
}  // namespace efase::align
