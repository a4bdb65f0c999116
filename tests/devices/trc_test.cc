#include "devices/trc.h"

#include <bit>
#include <clocale>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <locale>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "base/text.h"

#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase::devices {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Lines 1 to 3 of a TRC file with `markers` markers, before the names line.
std::string HeaderLines(const std::string& num_frames = "2", const std::string& num_markers = "2") {
  return "PathFileType\t4\t(X/Y/Z)\ttest.trc\n"
         "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
         "OrigNumFrames\n"
         "100\t100\t" +
         num_frames + "\t" + num_markers + "\tmm\t100\t1\t" + num_frames + "\n";
}

// The five header lines and the empty sixth of a file with markers A and B, as OpenSim writes.
std::string TwoMarkerHeader(const std::string& num_frames = "2") {
  return HeaderLines(num_frames) +
         "Frame#\tTime\tA\t\t\tB\t\t\n"
         "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
         "\n";
}

Result<Take> ReadText(const std::string& text, const std::string& name = "test.trc") {
  std::istringstream in(text);
  return ReadTrc(in, name);
}

// Expects `result` to be an error whose one-line message contains every one of `parts`.
void ExpectMissing(const Take& take, int64_t frame, int marker) {
  for (int c = 0; c < 3; ++c) {
    EXPECT_TRUE(std::isnan(take.frame(frame)[3 * marker + c]))
        << "frame " << frame << " marker " << marker << " coordinate " << c;
  }
}

void ExpectPoint(const Take& take, int64_t frame, int marker, float x, float y, float z) {
  const float* p = take.frame(frame) + 3 * static_cast<ptrdiff_t>(marker);
  EXPECT_EQ(p[0], x) << "frame " << frame << " marker " << marker;
  EXPECT_EQ(p[1], y) << "frame " << frame << " marker " << marker;
  EXPECT_EQ(p[2], z) << "frame " << frame << " marker " << marker;
}

// Every sample identical bit for bit, or NaN in both.
void ExpectSameSamples(const Take& a, const Take& b) {
  ASSERT_EQ(a.xyz.size(), b.xyz.size());
  size_t differing = 0;
  for (size_t i = 0; i < a.xyz.size(); ++i) {
    const bool same = std::isnan(a.xyz[i])
                          ? std::isnan(b.xyz[i])
                          : std::bit_cast<uint32_t>(a.xyz[i]) == std::bit_cast<uint32_t>(b.xyz[i]);
    if (!same && differing++ < 5) {
      ADD_FAILURE() << "value " << i << ": " << a.xyz[i] << " became " << b.xyz[i];
    }
  }
  EXPECT_EQ(differing, 0u);
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

// A take of two markers A and B over two frames, the second sample of frame 1 missing.
Take SmallTake() {
  Take take;
  take.layout.names = {"A", "B"};
  take.units = "mm";
  take.meta.rate_hz = 100;
  take.first_frame = 1;
  take.xyz = {1, 2, 3, 4.5f, -5, 6e-7f, 7, 8, 9, kNaN, kNaN, kNaN};
  return take;
}

std::string WriteText(const Take& take, const std::string& name = "out.trc") {
  std::ostringstream out;
  const Status status = WriteTrc(out, take, name);
  EXPECT_TRUE(status.ok()) << status.message();
  return out.str();
}

// Makes a comma-decimal locale the global C++ and C locale while it lives, if one is installed.
// Changing the global locale is not thread-safe: these tests run on one thread.
class CommaDecimalLocale {
 public:
  CommaDecimalLocale()
      : previous_c_(std::setlocale(LC_ALL, nullptr)) {  // NOLINT(concurrency-mt-unsafe)
    for (const char* name :
         {"de_DE.UTF-8", "de_DE.utf8", "de_DE", "fr_FR.UTF-8", "fr_FR.utf8", "nl_NL.UTF-8"}) {
      try {
        const std::locale locale(name);
        if (std::use_facet<std::numpunct<char>>(locale).decimal_point() != ',') continue;
        // A named locale made global also becomes the C locale (setlocale) ...
        previous_ = std::locale::global(locale);
        active_ = true;
        // ... which strtod and printf would now read and write with a comma.
        EXPECT_STREQ(std::localeconv()->decimal_point, ",");  // NOLINT(concurrency-mt-unsafe)
        return;
      } catch (const std::runtime_error&) {
        // Not installed: try the next one.
      }
    }
  }
  ~CommaDecimalLocale() {
    if (!active_) return;
    std::locale::global(previous_);
    std::setlocale(LC_ALL, previous_c_.c_str());  // NOLINT(concurrency-mt-unsafe)
  }
  bool active() const { return active_; }

 private:
  std::string previous_c_;
  std::locale previous_;
  bool active_ = false;
};

// ---- Reader ----

TEST(TrcReader, Nominal) {
  const Result<Take> take = ReadText(TwoMarkerHeader() +
                                     "1\t0\t1.5\t-2\t3e2\t4\t5\t6\n"
                                     "2\t0.01\t7\t8\t9\t10\t11\t12.25\n");
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->layout.names, (std::vector<std::string>{"A", "B"}));
  EXPECT_TRUE(take->layout.roles.empty());
  EXPECT_EQ(take->units, "mm");
  EXPECT_EQ(take->meta.rate_hz, 100);
  EXPECT_EQ(take->first_frame, 1);
  EXPECT_EQ(take->frames(), 2);
  EXPECT_EQ(take->xyz.size(), 12u);
  ExpectPoint(*take, 0, 0, 1.5f, -2, 300);
  ExpectPoint(*take, 0, 1, 4, 5, 6);
  ExpectPoint(*take, 1, 0, 7, 8, 9);
  ExpectPoint(*take, 1, 1, 10, 11, 12.25f);
  EXPECT_TRUE(take->meta.source_path.empty());
  EXPECT_TRUE(take->analog.labels.empty());
  EXPECT_TRUE(take->events.empty());
  EXPECT_TRUE(Validate(*take).ok());
}

TEST(TrcReader, ReadsEveryFileInSharedData) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const nlohmann::json expected = testing::LoadExpected("trc");
  const std::filesystem::path dir = testing::SharedDataDir() / "trc";
  size_t trc_files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".trc") continue;
    ++trc_files;
    EXPECT_TRUE(expected.contains(entry.path().filename().string())) << entry.path();
  }
  EXPECT_EQ(trc_files, expected.size());
  EXPECT_GE(trc_files, 9u);
  for (const auto& [file, want] : expected.items()) {
    SCOPED_TRACE(file);
    const std::string path = (dir / file).string();
    const Result<Take> take = ReadTrcFile(path);
    if (want.value("error", false)) {
      ExpectError(take, {file + ":"});
      continue;
    }
    ASSERT_TRUE(take.ok()) << take.message();
    EXPECT_EQ(take->markers(), want.at("points").get<int>());
    EXPECT_EQ(take->layout.names, want.at("labels").get<std::vector<std::string>>());
    EXPECT_EQ(take->frames(), want.at("frames").get<int64_t>());
    EXPECT_NEAR(take->meta.rate_hz, want.at("rate").get<double>(), 1e-9);
    EXPECT_EQ(take->units, want.at("units").get<std::string>());
    EXPECT_EQ(take->first_frame, 1);  // every shared file numbers its rows from 1
    EXPECT_EQ(take->meta.source_path, path);
    EXPECT_TRUE(Validate(*take).ok());
    for (const auto& [frame_text, points] : want.at("samples").items()) {
      const int64_t frame = std::stoll(frame_text);
      ASSERT_LT(frame, take->frames());
      ASSERT_EQ(points.size(), static_cast<size_t>(take->markers()));
      for (int m = 0; m < take->markers(); ++m) {
        SCOPED_TRACE("frame " + frame_text + " marker " + take->layout.names[m]);
        if (points[m].is_null()) {
          ExpectMissing(*take, frame, m);
          continue;
        }
        for (int c = 0; c < 3; ++c) {
          const double value = points[m][c].get<double>();
          EXPECT_NEAR(
              take->frame(frame)[3 * m + c], value, std::max(1e-4, 1e-6 * std::fabs(value)));
        }
      }
    }
  }
}

TEST(TrcReader, ReadsCrlfPaddedHeaderAndTrailingTabs) {
  const std::string text =
      "PathFileType  4\t(X/Y/Z) C:\\Capture Files\\take 01\\\r\n"
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
      "OrigNumFrames\t\t\r\n"
      "  120.0\t\t  120.0\t\t    1\t\t     2\t\t mm\t  120.0\t      1\t    1\t\r\n"
      "Frame#\tTime\tA\t\t\tB\t\t\t\r\n"
      "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\t\r\n"
      "\r\n"
      "1\t0.000\t 1.0 \t2.0\t3.0\t4.0\t5.0\t6.0\t\t\t\r\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->meta.rate_hz, 120);
  EXPECT_EQ(take->units, "mm");
  EXPECT_EQ(take->frames(), 1);
  ExpectPoint(*take, 0, 0, 1, 2, 3);
  ExpectPoint(*take, 0, 1, 4, 5, 6);
}

TEST(TrcReader, ReadsSpaceSeparatedFile) {
  const std::string text =
      "PathFileType 4 (X/Y/Z) spaces.trc\n"
      "DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame "
      "OrigNumFrames\n"
      "60 60 2 2 m 60 1 2\n"
      "Frame#  Time    A                 B\n"
      "                X1    Y1    Z1    X2    Y2    Z2\n"
      "\n"
      "5   0.0667  0.1   0.2   0.3   NaN   NaN   NaN\n"
      "6   0.0833  0.4   0.5   0.6   0.7   0.8   0.9\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->layout.names, (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ(take->units, "m");
  EXPECT_EQ(take->first_frame, 5);
  ExpectPoint(*take, 0, 0, 0.1f, 0.2f, 0.3f);
  ExpectMissing(*take, 0, 1);
  ExpectPoint(*take, 1, 1, 0.7f, 0.8f, 0.9f);
}

TEST(TrcReader, ReadsNamesShiftedByAColumn) {
  // As std_walking5_markers.trc: names every second column starting one late.
  const std::string text = HeaderLines("1") +
                           "Frame#\tTime\t\tA\t\tB\n"
                           "\t\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
                           "\n"
                           "1\t0\t1\t2\t3\t4\t5\t6\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->layout.names, (std::vector<std::string>{"A", "B"}));
  ExpectPoint(*take, 0, 1, 4, 5, 6);
}

TEST(TrcReader, KeepsInnerSpacesInNamesAndTrimsOuterOnes) {
  const std::string text = HeaderLines("1") +
                           "Frame#\tTime\tleft brow  outer\t\t\t  jaw \t\t\n"
                           "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
                           "1\t0\t1\t2\t3\t4\t5\t6\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->layout.names, (std::vector<std::string>{"left brow  outer", "jaw"}));
}

TEST(TrcReader, ReadsNanInEverySpelling) {
  const std::vector<std::string> spellings = {"nan",
                                              "NaN",
                                              "NAN",
                                              "-nan",
                                              "+nan",
                                              "-NaN",
                                              "nan(ind)",
                                              "-nan(ind)",
                                              "1.#QNAN",
                                              "1.#QNAN0",
                                              "-1.#IND",
                                              "-1.#IND00",
                                              "1.#SNAN"};
  for (const std::string& nan : spellings) {
    SCOPED_TRACE(nan);
    std::string text = TwoMarkerHeader("1") + "1\t0";
    for (int c = 0; c < 3; ++c) text.append("\t").append(nan);
    const Result<Take> take = ReadText(text.append("\t4\t5\t6\n"));
    ASSERT_TRUE(take.ok()) << take.message();
    ExpectMissing(*take, 0, 0);
    ExpectPoint(*take, 0, 1, 4, 5, 6);
  }
}

TEST(TrcReader, ReadsBlankFieldsAsMissing) {
  const Result<Take> take = ReadText(TwoMarkerHeader() +
                                     "1\t0\t\t\t\t4\t5\t6\n"
                                     "2\t0.01\t1\t2\t3\t \t\t \n");
  ASSERT_TRUE(take.ok()) << take.message();
  ExpectMissing(*take, 0, 0);
  ExpectPoint(*take, 0, 1, 4, 5, 6);
  ExpectPoint(*take, 1, 0, 1, 2, 3);
  ExpectMissing(*take, 1, 1);
}

TEST(TrcReader, MakesASampleWithOneNanCoordinateMissing) {
  const Result<Take> take = ReadText(TwoMarkerHeader("1") + "1\t0\t1\tNaN\t3\t4\t5\t6\n");
  ASSERT_TRUE(take.ok()) << take.message();
  ExpectMissing(*take, 0, 0);
  ExpectPoint(*take, 0, 1, 4, 5, 6);
}

TEST(TrcReader, ReadsENotationAndKeepsMetres) {
  const std::string text =
      "PathFileType\t4\t(X/Y/Z)\te.trc\n"
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
      "OrigNumFrames\n"
      "119.88012\t119.88012\t1\t1\tm\t119.88012\t1\t1\n"
      "Frame#\tTime\tA\t\t\n"
      "\t\tX1\tY1\tZ1\n"
      "1\t8.342E-03\t-2.73E-01\t7.46e-02\t+1.57E+00\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->units, "m");
  EXPECT_EQ(take->meta.rate_hz, 119.88012);
  ExpectPoint(*take, 0, 0, -0.273f, 0.0746f, 1.57f);
}

TEST(TrcReader, ReadsEveryFloatExactly) {
  // 7.038531e-26 is the shortest text of the float 0x15AE43FD but parses, through double, to
  // the midpoint between it and its neighbour; 3.4028235e+38 (FLT_MAX) is above FLT_MAX.
  const Result<Take> take = ReadText(TwoMarkerHeader("1") +
                                     "1\t0\t7.038531e-26\t3.4028235e+38\t1e-45\t-0\t"
                                     "1.1754944e-38\t-3.4028235e+38\n");
  ASSERT_TRUE(take.ok()) << take.message();
  const float* p = take->frame(0);
  EXPECT_EQ(std::bit_cast<uint32_t>(p[0]), 0x15AE43FDu);
  EXPECT_EQ(p[1], std::numeric_limits<float>::max());
  EXPECT_EQ(p[2], std::numeric_limits<float>::denorm_min());
  EXPECT_EQ(std::bit_cast<uint32_t>(p[3]), 0x80000000u);
  EXPECT_EQ(p[4], std::numeric_limits<float>::min());
  EXPECT_EQ(p[5], -std::numeric_limits<float>::max());
}

TEST(TrcReader, AcceptsRowsThatLeaveOffTrailingMarkers) {
  // A writer that strips trailing blank fields leaves off the missing markers at a row's end.
  const Result<Take> take = ReadText(TwoMarkerHeader("3") +
                                     "1\t0\t1\t2\t3\n"
                                     "2\t0.01\n"
                                     "3\t0.02\t1\t2\t3\t\t\n");
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->frames(), 3);
  ExpectPoint(*take, 0, 0, 1, 2, 3);
  ExpectMissing(*take, 0, 1);
  ExpectMissing(*take, 1, 0);
  ExpectMissing(*take, 1, 1);
  ExpectMissing(*take, 2, 1);
}

TEST(TrcReader, AcceptsBlankColumnsBeyondTheMarkers) {
  const Result<Take> take = ReadText(TwoMarkerHeader("1") + "1\t0\t1\t2\t3\t4\t5\t6\t\t\t \t\n");
  ASSERT_TRUE(take.ok()) << take.message();
  ExpectPoint(*take, 0, 1, 4, 5, 6);
}

TEST(TrcReader, TrustsTheRowsOverNumFrames) {
  const std::string rows = "1\t0\t1\t2\t3\t4\t5\t6\n2\t0.01\t1\t2\t3\t4\t5\t6\n";
  for (const std::string num_frames : {"1", "10", "0"}) {
    SCOPED_TRACE(num_frames);
    const Result<Take> take = ReadText(TwoMarkerHeader(num_frames) + rows);
    ASSERT_TRUE(take.ok()) << take.message();
    EXPECT_EQ(take->frames(), 2);
  }
}

TEST(TrcReader, SkipsBlankLines) {
  const Result<Take> take = ReadText(TwoMarkerHeader() +
                                     "\n\t\t\n"
                                     "1\t0\t1\t2\t3\t4\t5\t6\n"
                                     "   \n"
                                     "2\t0.01\t1\t2\t3\t4\t5\t6\n"
                                     "\n\n");
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->frames(), 2);
}

TEST(TrcReader, TakesFirstFrameFromTheFirstRow) {
  const Result<Take> take = ReadText(TwoMarkerHeader() +
                                     "63\t0.62\t1\t2\t3\t4\t5\t6\n"
                                     "64\t0.63\t1\t2\t3\t4\t5\t6\n");
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->first_frame, 63);
}

TEST(TrcReader, ReadsAHeaderWithoutRowsAsAnEmptyTake) {
  const Result<Take> take = ReadText(TwoMarkerHeader("0"));
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->frames(), 0);
  EXPECT_EQ(take->first_frame, 1);
  EXPECT_EQ(take->markers(), 2);
}

TEST(TrcReader, AcceptsAByteOrderMark) {
  const std::string text = "\xEF\xBB\xBF" + HeaderLines("1") +
                           "Frame#\tTime\tlevre sup\t\t\tchin\t\t\n"
                           "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
                           "1\t0\t1\t2\t3\t4\t5\t6\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->layout.names, (std::vector<std::string>{"levre sup", "chin"}));
}

TEST(TrcReader, ParsesTheSameUnderACommaDecimalLocale) {
  const CommaDecimalLocale locale;
  if (!locale.active()) GTEST_SKIP() << "no comma-decimal locale (de_DE, fr_FR, ...) installed";
  ASSERT_EQ(std::use_facet<std::numpunct<char>>(std::locale()).decimal_point(), ',');
  const std::string text =
      "PathFileType\t4\t(X/Y/Z)\tl.trc\n"
      "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
      "OrigNumFrames\n"
      "59.94\t59.94\t1\t1\tmm\t59.94\t1\t1\n"
      "Frame#\tTime\tA\t\t\n"
      "\t\tX1\tY1\tZ1\n"
      "1\t0.5\t1.5\t-2.25\t3e-1\n";
  const Result<Take> take = ReadText(text);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->meta.rate_hz, 59.94);
  ExpectPoint(*take, 0, 0, 1.5f, -2.25f, 0.3f);
  // A comma-decimal field stays an error rather than becoming a number.
  ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t1,5\t2\t3\t4\t5\t6\n"),
              {"test.trc:7:", "'1,5' is not a number"});
}

// ---- Reader rejections ----

TEST(TrcReader, RejectsEmptyFile) {
  ExpectError(ReadText("", "walk01.trc"), {"walk01.trc:1:", "empty file", "PathFileType"});
}

TEST(TrcReader, RejectsHeaderOnlyFile) {
  // As Truncated.trc: the file stops inside the header.
  ExpectError(ReadText("PathFileType\t4\t(X/Y/Z)\tBTK\t\n"
                       "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\n"),
              {"test.trc:3:", "file ends after line 2", "header values", "truncated file?"});
  ExpectError(ReadText(HeaderLines() + "Frame#\tTime\tA\t\t\tB\t\t\n"),
              {"test.trc:5:", "file ends after line 4", "coordinate labels", "truncated file?"});
}

TEST(TrcReader, RejectsHeaderWithoutTheRowsItAnnounces) {
  ExpectError(ReadText(TwoMarkerHeader("2")),
              {"test.trc:7:", "NumFrames says 2", "no data rows", "truncated file?"});
}

TEST(TrcReader, RejectsFileCutMidRow) {
  // The last row stops inside marker B without its newline: the file was cut.
  ExpectError(ReadText(TwoMarkerHeader() + "1\t0\t1\t2\t3\t4\t5\t6\n2\t0.01\t1\t2\t3\t4"),
              {"test.trc:8:", "expected 6 values (2 markers x 3), found 4", "truncated file?"});
  // Even at a marker boundary an unterminated short last row is a cut, not a missing marker.
  ExpectError(ReadText(TwoMarkerHeader() + "1\t0\t1\t2\t3\t4\t5\t6\n2\t0.01\t1\t2\t3"),
              {"test.trc:8:", "found 3", "ends mid-row"});
}

TEST(TrcReader, RejectsTruncatedRow) {
  ExpectError(ReadText(TwoMarkerHeader() + "1\t0\t1\t2\t3\t4\t5\n2\t0.01\t1\t2\t3\t4\t5\t6\n"),
              {"test.trc:7:", "expected 6 values (2 markers x 3), found 5", "truncated row?"});
  ExpectError(ReadText(TwoMarkerHeader("1") + "1 0 1 2 3 4\n"),
              {"test.trc:7:", "expected 6 values (2 markers x 3), found 4", "truncated row?"});
}

TEST(TrcReader, RejectsSampleWithSomeCoordinatesBlank) {
  ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t1\t\t3\t4\t5\t6\n"),
              {"test.trc:7:", "marker 'A' has 2 of 3 coordinates", "all three or none"});
}

TEST(TrcReader, RejectsMoreValuesThanMarkers) {
  ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t1\t2\t3\t4\t5\t6\t7\t8\t9\n"),
              {"test.trc:7:", "expected 6 values (2 markers x 3), found 9", "more values than"});
}

TEST(TrcReader, RejectsWrongFirstLine) {
  ExpectError(ReadText("Frame,Time,A_x,A_y,A_z\n1,0,1,2,3\n", "take.csv"),
              {"take.csv:1:", "PathFileType", "found 'Frame,Time,A_x,A_y,A_z'", "not a TRC file?"});
  // The start of a C3D file.
  ExpectError(ReadText(std::string("\x02\x50\x00\x00", 4) + "binary"),
              {"test.trc:1:", "\\x02P\\x00", "not a TRC file?"});
  // Classic Mac OS line breaks make the whole file one line.
  ExpectError(ReadText("PathFileType\t4\t(X/Y/Z)\tmac.trc\rDataRate\tCameraRate\r"),
              {"test.trc:1:", "lone CR"});
  // UTF-16 text.
  ExpectError(ReadText(std::string("\xFF\xFEP\0a\0t\0h\0", 10)), {"test.trc:1:", "not a TRC"});
}

TEST(TrcReader, RejectsNonNumericField) {
  ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t1\t2\t3\tabc\t5\t6\n"),
              {"test.trc:7:", "field 6 (marker 'B' X) 'abc' is not a number"});
  ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t1\t2\t3\t4\t5\t6.0.1\n"),
              {"test.trc:7:", "marker 'B' Z", "'6.0.1' is not a number"});
}

TEST(TrcReader, RejectsNonNumericFrameOrTime) {
  ExpectError(ReadText(TwoMarkerHeader("1") + "one\t0\t1\t2\t3\t4\t5\t6\n"),
              {"test.trc:7:", "Frame# 'one' is not a whole number"});
  ExpectError(ReadText(TwoMarkerHeader("1") + "1.5\t0\t1\t2\t3\t4\t5\t6\n"),
              {"test.trc:7:", "Frame# '1.5'"});
  ExpectError(ReadText(TwoMarkerHeader("1") + "1\tt0\t1\t2\t3\t4\t5\t6\n"),
              {"test.trc:7:", "Time 't0' is not a number"});
  ExpectError(ReadText(TwoMarkerHeader("1") + "\n1\n"),
              {"test.trc:8:", "expected Frame#, Time and the values"});
}

TEST(TrcReader, RejectsNonConsecutiveFrames) {
  ExpectError(ReadText(TwoMarkerHeader() + "1\t0\t1\t2\t3\t4\t5\t6\n"
                                           "3\t0.02\t1\t2\t3\t4\t5\t6\n"),
              {"test.trc:8:", "expected Frame# 2", "found 3", "frames missing or out of order?"});
  ExpectError(ReadText(TwoMarkerHeader() + "9223372036854775807\t0\t1\t2\t3\t4\t5\t6\n"
                                           "-9223372036854775808\t0\t1\t2\t3\t4\t5\t6\n"),
              {"test.trc:8:", "found -9223372036854775808"});
}

TEST(TrcReader, RejectsAbsurdCountsWithoutAllocating) {
  // A reader that reserved from these counts would ask for terabytes and abort or throw.
  const std::string names = "Frame#\tTime\tA\t\t\tB\t\t\n\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n";
  const std::string row = "1\t0\t1\t2\t3\t4\t5\t6\n";
  const Result<Take> take = ReadText(HeaderLines("4000000000") + names + row);
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->frames(), 1);
  ExpectError(ReadText(HeaderLines("4000000000") + names),
              {"test.trc:6:", "NumFrames says 4000000000", "no data rows"});
  ExpectError(
      ReadText(HeaderLines("1", "4000000000") + names + row),
      {"test.trc:3:", "NumMarkers must be a whole number from 1 to 65535", "found '4000000000'"});
  ExpectError(ReadText(HeaderLines("1", "3000") + names + row),
              {"test.trc:4:", "expected 3000 marker names (NumMarkers on line 3), found 2"});
  ExpectError(ReadText(HeaderLines("99999999999999999999") + names + row),
              {"test.trc:3:", "NumFrames must be a whole number >= 0"});
  ExpectError(ReadText(HeaderLines("-1") + names + row), {"test.trc:3:", "NumFrames", "'-1'"});
  ExpectError(ReadText(HeaderLines("1", "0") + names + row), {"test.trc:3:", "NumMarkers", "'0'"});
}

TEST(TrcReader, RejectsRowsThatLeaveOffMoreValuesThanTheFileCouldHold) {
  // 1000 markers and 10000 rows of only Frame# and Time: 30 million values from 100 KB.
  std::string text = HeaderLines("10000", "1000") + "Frame#\tTime";
  std::string labels = "\t";
  for (int m = 1; m <= 1000; ++m) {
    text += "\tM" + std::to_string(m) + "\t\t";
    labels += "\tX\tY\tZ";
  }
  text += "\n" + labels + "\n\n";
  for (int f = 1; f <= 10000; ++f) text += std::to_string(f) + "\t0\n";
  ExpectError(ReadText(text), {"test.trc:", "rows leave off", "not a plausible TRC file"});
}

TEST(TrcReader, RejectsNamesThatDisagreeWithNumMarkers) {
  ExpectError(ReadText(HeaderLines("1", "3") + "Frame#\tTime\tA\t\t\tB\t\t\n"),
              {"test.trc:4:", "expected 3 marker names (NumMarkers on line 3), found 2"});
}

TEST(TrcReader, RejectsDuplicateNames) {
  ExpectError(ReadText(HeaderLines("1") + "Frame#\tTime\tA\t\t\t A \t\t\n"),
              {"test.trc:4:", "marker name 'A' appears twice (markers 1 and 2)"});
}

TEST(TrcReader, RejectsNamesLineWithoutFrameAndTime) {
  ExpectError(ReadText(HeaderLines("1") + "A\t\t\tB\t\t\n"),
              {"test.trc:4:", "expected 'Frame#' and 'Time'", "found 'A"});
}

TEST(TrcReader, RejectsWrongCoordinateLabelCount) {
  ExpectError(ReadText(HeaderLines("1") + "Frame#\tTime\tA\t\t\tB\t\t\n\t\tX1\tY1\tZ1\tX2\n"),
              {"test.trc:5:", "expected 6 coordinate labels (2 markers x 3", "found 4"});
}

TEST(TrcReader, RejectsControlBytesInTheHeader) {
  ExpectError(ReadText("PathFileType\t4\t(X/Y/Z)\tte\x01st.trc\n"),
              {"test.trc:1:", "control byte \\x01 at column 26"});
  ExpectError(ReadText(HeaderLines("1") + std::string("Frame#\tTime\tA\0\t\t\tB\t\t\n", 20)),
              {"test.trc:4:", "control byte \\x00 at column 14", "not a text TRC file?"});
  ExpectError(ReadText("PathFileType\t4\t(X/Y/Z)\tt.trc\nData\x07Rate\n"),
              {"test.trc:2:", "control byte \\x07"});
}

TEST(TrcReader, RejectsNonAsciiLabels) {
  // UTF-8 and Latin-1 alike: names must carry over to C3D, whose labels are ASCII.
  for (const std::string bad : {"\xC3\xA8", "\xE8", "\xFF", "\xE7\x9C\x89"}) {
    SCOPED_TRACE(Printable(bad));
    ExpectError(ReadText(HeaderLines("1") + "Frame#\tTime\tA" + bad + "\t\t\tB\t\t\n"),
                {"test.trc:4:", "column 14 is not ASCII", "must be ASCII"});
  }
}

TEST(TrcReader, RejectsOutOfRangeAndInfiniteValues) {
  for (const std::string value : {"1e999", "-1e999", "3.5e38", "-1e39"}) {
    SCOPED_TRACE(value);
    ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t" + value + "\t2\t3\t4\t5\t6\n"),
                {"test.trc:7:", "'" + value + "' is out of range for a 32-bit float"});
  }
  for (const std::string value : {"inf", "-Infinity"}) {
    SCOPED_TRACE(value);
    ExpectError(ReadText(TwoMarkerHeader("1") + "1\t0\t1\t2\t3\t4\t5\t" + value + "\n"),
                {"test.trc:7:", "'" + value + "' is infinite"});
  }
}

TEST(TrcReader, ReadsAMagnitudeBelowFloatRangeAsZero) {
  // As strtod does: a value too small for any float is 0, not an error.
  const Result<Take> take = ReadText(TwoMarkerHeader("1") + "1\t0\t1e-999\t2\t3\t4\t5\t6\n");
  ASSERT_TRUE(take.ok()) << take.message();
  EXPECT_EQ(take->xyz[0], 0.0f);
}

TEST(TrcReader, RejectsMissingHeaderName) {
  ExpectError(ReadText("PathFileType\t4\t(X/Y/Z)\tt.trc\n"
                       "DataRate\tCameraRate\tNumFrames\tNumMarkers\n"
                       "100\t100\t1\t1\n"),
              {"test.trc:2:", "header names lack 'Units'", "expected DataRate CameraRate"});
}

TEST(TrcReader, RejectsHeaderValueCountMismatch) {
  ExpectError(ReadText("PathFileType\t4\t(X/Y/Z)\tt.trc\n"
                       "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\n"
                       "100\t100\t1\t1\n"),
              {"test.trc:3:", "expected 5 header values (one per name on line 2), found 4"});
}

TEST(TrcReader, RejectsBadDataRate) {
  for (const std::string rate : {"0", "-100", "abc", "nan", "inf", "1e999", "100,0"}) {
    SCOPED_TRACE(rate);
    std::string text = TwoMarkerHeader("0");
    text.replace(text.find("100\t100"), 3, rate);
    ExpectError(ReadText(text),
                {"test.trc:3:", "DataRate must be a positive number", "found '" + rate + "'"});
  }
}

TEST(TrcReader, ReadTrcFileRejectsMissingFileAndDirectory) {
  const std::filesystem::path dir = testing::CreateTestDir();
  const std::string missing = (dir / "missing.trc").string();
  const Result<Take> take = ReadTrcFile(missing);
  ExpectError(take, {missing + ": cannot open"});
  ExpectError(ReadTrcFile(dir.string()), {dir.string() + ": is a directory"});
}

// ---- Writer ----

TEST(TrcWriter, WritesOpenSimLayout) {
  const std::string text = WriteText(SmallTake(), "out.trc");
  EXPECT_EQ(text,
            "PathFileType\t4\t(X/Y/Z)\tout.trc\n"
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
            "OrigDataStartFrame\tOrigNumFrames\n"
            "100\t100\t2\t2\tmm\t100\t1\t2\n"
            "Frame#\tTime\tA\t\t\tB\t\t\n"
            "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
            "\n"
            "1\t0\t1\t2\t3\t4.5\t-5\t6e-07\n"
            "2\t0.01\t7\t8\t9\t\t\t\n");
}

TEST(TrcWriter, RoundTripsEverySharedFileBitForBit) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const nlohmann::json expected = testing::LoadExpected("trc");
  const std::filesystem::path dir = testing::CreateTestDir();
  size_t readable = 0;
  size_t round_trips = 0;
  for (const auto& [file, want] : expected.items()) {
    if (want.value("error", false)) continue;
    ++readable;
    SCOPED_TRACE(file);
    const Result<Take> original = ReadTrcFile((testing::SharedDataDir() / "trc" / file).string());
    ASSERT_TRUE(original.ok()) << original.message();
    const std::string path = (dir / file).string();
    const Status written = WriteTrcFile(path, *original);
    ASSERT_TRUE(written.ok()) << written.message();
    std::ifstream in(path, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::vector<std::string> lines = Lines(text);
    ASSERT_GE(lines.size(), 6u);
    EXPECT_EQ(lines[0], "PathFileType\t4\t(X/Y/Z)\t" + file);
    EXPECT_EQ(lines[1],
              "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
              "OrigDataStartFrame\tOrigNumFrames");
    EXPECT_EQ(SplitFields(lines[3], '\t').size(), 2 + 3 * static_cast<size_t>(original->markers()));
    EXPECT_EQ(lines[5], "");
    EXPECT_EQ(lines.size(), 6 + static_cast<size_t>(original->frames()));
    const Result<Take> again = ReadTrcFile(path);
    ASSERT_TRUE(again.ok()) << again.message();
    EXPECT_EQ(again->layout.names, original->layout.names);
    EXPECT_EQ(again->meta.rate_hz, original->meta.rate_hz);
    EXPECT_EQ(again->units, original->units);
    EXPECT_EQ(again->first_frame, original->first_frame);
    ExpectSameSamples(*original, *again);
    ++round_trips;
  }
  EXPECT_EQ(round_trips, readable);
  EXPECT_GE(readable, 7u);
}

TEST(TrcWriter, RoundTripsEveryKindOfFloatBitForBit) {
  Take take;
  take.layout.names = {"P"};
  take.meta.rate_hz = 1000.0 / 3;
  take.first_frame = -2;
  take.xyz = {0.0f,
              -0.0f,
              std::numeric_limits<float>::denorm_min(),
              -std::numeric_limits<float>::denorm_min(),
              std::numeric_limits<float>::min(),
              std::numeric_limits<float>::max(),
              -std::numeric_limits<float>::max(),
              std::numeric_limits<float>::epsilon(),
              std::bit_cast<float>(0x15AE43FDu),
              1.0f / 3,
              16777217.0f,
              0.1f};
  std::mt19937 random(20261213);
  while (take.xyz.size() < size_t{3} * 20000) {
    const float value = std::bit_cast<float>(static_cast<uint32_t>(random()));
    if (std::isfinite(value)) take.xyz.push_back(value);
  }
  const Result<Take> again = ReadText(WriteText(take));
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(again->first_frame, -2);
  EXPECT_EQ(again->meta.rate_hz, take.meta.rate_hz);
  ExpectSameSamples(take, *again);
}

TEST(TrcWriter, WritesAMissingSampleAsThreeEmptyFields) {
  Take take = SmallTake();
  take.xyz = {kNaN, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, kNaN};
  const std::vector<std::string> lines = Lines(WriteText(take));
  ASSERT_EQ(lines.size(), 8u);
  EXPECT_EQ(lines[6], "1\t0\t\t\t\t4\t5\t6");
  EXPECT_EQ(lines[7], "2\t0.01\t7\t8\t9\t\t\t");
  const Result<Take> again = ReadText(WriteText(take));
  ASSERT_TRUE(again.ok()) << again.message();
  ExpectMissing(*again, 0, 0);
  ExpectMissing(*again, 1, 1);
}

TEST(TrcWriter, CountsFramesAndTimeFromFirstFrame) {
  Take take = SmallTake();
  take.first_frame = 63;
  take.meta.rate_hz = 100;
  take.units = "m";
  const std::vector<std::string> lines = Lines(WriteText(take));
  ASSERT_EQ(lines.size(), 8u);
  EXPECT_EQ(lines[2], "100\t100\t2\t2\tm\t100\t63\t2");
  EXPECT_EQ(lines[6].substr(0, 8), "63\t0.62\t");
  EXPECT_EQ(lines[7].substr(0, 8), "64\t0.63\t");
  const Result<Take> again = ReadText(WriteText(take));
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(again->first_frame, 63);
  EXPECT_EQ(again->units, "m");
}

TEST(TrcWriter, WritesAnEmptyTakeThatReadsBack) {
  Take take = SmallTake();
  take.xyz.clear();
  const std::string text = WriteText(take);
  EXPECT_EQ(Lines(text).size(), 6u);
  const Result<Take> again = ReadText(text);
  ASSERT_TRUE(again.ok()) << again.message();
  EXPECT_EQ(again->frames(), 0);
  EXPECT_EQ(again->layout.names, take.layout.names);
}

TEST(TrcWriter, WritesTheSameUnderACommaDecimalLocale) {
  const std::string classic = WriteText(SmallTake());
  const CommaDecimalLocale locale;
  if (!locale.active()) GTEST_SKIP() << "no comma-decimal locale (de_DE, fr_FR, ...) installed";
  Take take = SmallTake();
  take.meta.rate_hz = 59.94;
  const std::string text = WriteText(take);
  EXPECT_THAT(text, HasSubstr("59.94\t59.94\t2\t2\tmm")) << text;
  EXPECT_EQ(text.find(','), std::string::npos) << text;
  EXPECT_EQ(WriteText(SmallTake()), classic);
}

TEST(TrcWriter, WriteTrcFileNamesTheFileOnLineOne) {
  const std::filesystem::path path = testing::CreateTestDir() / "take 01.trc";
  ASSERT_TRUE(WriteTrcFile(path.string(), SmallTake()).ok());
  const Result<Take> again = ReadTrcFile(path.string());
  ASSERT_TRUE(again.ok()) << again.message();
  std::ifstream in(path);
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, "PathFileType\t4\t(X/Y/Z)\ttake 01.trc");
}

TEST(TrcWriter, RejectsTakesTrcCannotHold) {
  struct Case {
    std::string what;
    void (*change)(Take&);
    std::string message;
  };
  const std::vector<Case> cases = {
      {"no markers", [](Take& t) { t.layout.names.clear(), t.xyz.clear(); }, "at least one marker"},
      {"tab", [](Take& t) { t.layout.names[1] = "B\tC"; }, "marker 2 name 'B\\x09C' has a tab"},
      {"newline", [](Take& t) { t.layout.names[0] = "A\n"; }, "marker 1 name 'A\\x0A'"},
      {"outer space", [](Take& t) { t.layout.names[0] = " A"; }, "spaces at an end"},
      {"empty name", [](Take& t) { t.layout.names[0] = ""; }, "marker 1 name '' is empty"},
      {"non-ascii", [](Take& t) { t.layout.names[0] = "\xC3\xA8"; }, "not ASCII"},
      {"ragged xyz", [](Take& t) { t.xyz.pop_back(); }, "not a multiple of 3 x 2 markers"},
      {"zero rate", [](Take& t) { t.meta.rate_hz = 0; }, "rate_hz must be positive and finite"},
      {"nan rate", [](Take& t) { t.meta.rate_hz = NAN; }, "rate_hz must be positive"},
      {"units", [](Take& t) { t.units = "milli metres"; }, "units 'milli metres' has a space"},
      {"no units", [](Take& t) { t.units = ""; }, "units '' is empty"},
      {"infinite", [](Take& t) { t.xyz[4] = INFINITY; }, "frame 0 marker 'B' has an infinite"},
      {"frame overflow",
       [](Take& t) { t.first_frame = std::numeric_limits<int64_t>::max(); },
       "leaves no room for 2 frame numbers"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    Take take = SmallTake();
    c.change(take);
    std::ostringstream out;
    const Status status = WriteTrc(out, take, "bad.trc");
    ASSERT_FALSE(status.ok());
    EXPECT_EQ(status.message().rfind("bad.trc: ", 0), 0u) << status.message();
    EXPECT_THAT(status.message(), HasSubstr(c.message)) << status.message();
    EXPECT_TRUE(out.str().empty()) << "wrote before checking";
  }
}

TEST(TrcWriter, ReportsAFailingStreamOrPath) {
  std::ostringstream broken;
  broken.setstate(std::ios::badbit);
  const Status status = WriteTrc(broken, SmallTake(), "out.trc");
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.message(), "out.trc: write failed");

  const std::string path = (testing::CreateTestDir() / "no such dir" / "out.trc").string();
  const Status file_status = WriteTrcFile(path, SmallTake());
  ASSERT_FALSE(file_status.ok());
  EXPECT_THAT(file_status.message(), HasSubstr(path + ": cannot create")) << file_status.message();

  // A take that cannot be written leaves no file behind.
  Take bad = SmallTake();
  bad.meta.rate_hz = -1;
  const std::filesystem::path bad_path = testing::CreateTestDir() / "bad.trc";
  EXPECT_FALSE(WriteTrcFile(bad_path.string(), bad).ok());
  EXPECT_FALSE(std::filesystem::exists(bad_path));
}

}  // namespace
}  // namespace efase::devices
