// The command line as scripts use it: the real efase binary, run as a child process.

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <sys/wait.h>

#include "devices/c3d_writer.h"

#include "tests/app/cli_support.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"

namespace efase {
namespace {

using efase::testing::CreateTestDir;
using efase::testing::SharedDataDir;
using nlohmann::json;
using testing::CommandRun;
using testing::Efase;
using testing::ExpectOneErrorLine;
using testing::Slurp;

void ExpectMatchesExpected(const json& got, const json& want, const std::string& format) {
  EXPECT_EQ(got["format"], format);
  EXPECT_EQ(got["points"], want["points"]);
  EXPECT_EQ(got["frames"], want["frames"]);
  EXPECT_NEAR(got["rate"].get<double>(), want["rate"].get<double>(), 1e-3);
  EXPECT_EQ(got["labels"], want["labels"]);
  if (format == "c3d") {
    EXPECT_EQ(got["processor"], want["processor"]);
    EXPECT_EQ(got["storage"], want["storage"]);
    EXPECT_EQ(got["first_frame"], want["first_frame"]);
    EXPECT_EQ(got["analog_channels"], want["analog_channels"]);
  } else {
    EXPECT_TRUE(got["processor"].is_null());
    EXPECT_EQ(got["units"], want["units"]);
  }
}

void ExpectFrame(const json& got_xyz, const json& want_xyz) {
  ASSERT_EQ(got_xyz.size(), want_xyz.size());
  for (size_t m = 0; m < want_xyz.size(); ++m) {
    if (want_xyz[m].is_null()) {
      EXPECT_TRUE(got_xyz[m].is_null()) << "point " << m;
      continue;
    }
    ASSERT_FALSE(got_xyz[m].is_null()) << "point " << m;
    for (int k = 0; k < 3; ++k) {
      const double w = want_xyz[m][k].get<double>();
      EXPECT_NEAR(got_xyz[m][k].get<double>(), w, 1e-3 + 1e-6 * std::abs(w)) << "point " << m;
    }
  }
}

// Every entry of `dir`/EXPECTED.json against `efase inspect --json`; `format` is "c3d" or "trc".
void CheckFolder(const std::filesystem::path& dir, const std::string& format) {
  std::ifstream in(dir / "EXPECTED.json");
  ASSERT_TRUE(in.good()) << dir;
  const json expected = json::parse(in);
  ASSERT_FALSE(expected.empty());
  for (const auto& [file, want] : expected.items()) {
    SCOPED_TRACE(file);
    const std::string path = (dir / file).string();
    if (want.value("error", false)) {
      ExpectOneErrorLine(Efase({"inspect", path, "--json"}), path);
      continue;
    }
    for (const auto& [frame, xyz] : want["samples"].items()) {
      const CommandRun run = Efase({"inspect", path, "--json", "--frame", frame});
      ASSERT_EQ(run.exit_code, 0) << run.err;
      const json got = json::parse(run.out);  // one JSON document and nothing else
      ExpectMatchesExpected(got, want, format);
      EXPECT_EQ(got["frame"].get<int>(), std::stoi(frame));
      ExpectFrame(got["xyz"], xyz);
    }
  }
}

TEST(CliInspect, EverySharedC3dFile) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  CheckFolder(SharedDataDir() / "c3d", "c3d");
}
TEST(CliInspect, EverySharedTrcFile) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  CheckFolder(SharedDataDir() / "trc", "trc");
}

TEST(CliInspect, EverySimulatedTakeMatchesWhatTheSimulatorWrote) {
  // The same checks as for the real files, against the generator's own record of its takes.
  const std::filesystem::path dir = CreateTestDir() / "session";
  const CommandRun run = Efase({"sim", "session", "--out", dir.string(), "--sentences", "1"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  CheckFolder(dir / "takes", "c3d");
}

TEST(CliInspect, HumanOutputNamesTheFormatAndPoints) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const CommandRun run = Efase({"inspect", (SharedDataDir() / "c3d" / "Eb015si.c3d").string()});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("c3d (mips, int storage)")) << run.out;
  EXPECT_THAT(run.out, HasSubstr("RFT1"));
}

TEST(CliInspect, RejectsNonAsciiLabels) {
  devices::Take take;
  take.meta.rate_hz = 120;
  take.layout.names = {"levre", "joueX", "plain"};
  take.xyz.assign(3 * 3 * 2, 1.0f);
  const std::filesystem::path dir = CreateTestDir();
  const std::string path = (dir / "labels.c3d").string();
  ASSERT_TRUE(devices::WriteC3dFile(path, take).ok());
  std::string bytes = Slurp(path);
  bytes[bytes.find("joueX") + 4] = static_cast<char>(0xE9);  // Latin-1 e-acute
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  ExpectOneErrorLine(Efase({"inspect", path, "--json"}), "POINT:LABELS entry 2 'joue\\xE9'");
}

TEST(CliInspect, SaysWhatItToleratedInATrcFile) {
  // 900 frames declared, 3 rows there: read, with a note.
  const std::filesystem::path dir = CreateTestDir();
  const std::string path = (dir / "short.trc").string();
  std::ofstream(path) << "PathFileType\t4\t(X/Y/Z)\tshort.trc\n"
                         "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
                         "OrigDataStartFrame\tOrigNumFrames\n"
                         "100\t100\t900\t1\tmm\t100\t1\t900\n"
                         "Frame#\tTime\tLKNE\t\t\n"
                         "\t\tX1\tY1\tZ1\n"
                         "\n"
                         "1\t0\t1\t2\t3\n"
                         "2\t0.01\t1\t2\t3\n"
                         "3\t0.02\t1\t2\t3\n";
  const json j = testing::RunJson({"inspect", path, "--json"});
  EXPECT_EQ(j["frames"], 3);
  EXPECT_EQ(j["warnings"],
            json({"NumFrames says 900 but the file has 3 rows; read the 3 there "
                  "(a cut file?)"}));
  const CommandRun human = Efase({"inspect", path});
  ASSERT_EQ(human.exit_code, 0) << human.err;
  EXPECT_THAT(human.out, HasSubstr("note       NumFrames says 900"));
}

TEST(CliConvert, RefusesAFileWithNothingEfaseCarries) {
  devices::Take take;
  take.meta.rate_hz = 120;
  take.layout.names = {"A"};
  take.xyz.assign(3 * 5, 1.0f);
  const std::filesystem::path dir = CreateTestDir();
  const std::string path = (dir / "empty.c3d").string();
  ASSERT_TRUE(devices::WriteC3dFile(path, take).ok());
  std::string bytes = Slurp(path);
  bytes[2] = 0;                                 // header word 2: no points
  const size_t used = bytes.find("USED", 512);  // POINT:USED, the first USED written
  ASSERT_NE(used, std::string::npos);
  bytes[used + 4 + 2 + 2] = 0;
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  const std::string out = (dir / "out.c3d").string();
  ExpectOneErrorLine(Efase({"convert", path, out}), "5 frames with no points and no analog");
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliInspect, RejectsFrameOutOfRange) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::string path = (SharedDataDir() / "c3d" / "pc_real.c3d").string();
  const CommandRun run = Efase({"inspect", path, "--frame", "89"});
  ExpectOneErrorLine(run, "--frame 89 is out of range");
}

TEST(CliInspect, RejectsMissingFile) {
  ExpectOneErrorLine(Efase({"inspect", "/nonexistent/take.c3d"}), "/nonexistent/take.c3d");
}

TEST(CliConvert, C3dToTrcToC3dKeepsLabelsRateAndSamples) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = CreateTestDir();
  const std::string in = (SharedDataDir() / "c3d" / "gait-pig-nz.c3d").string();
  const std::string trc = (dir / "gait.trc").string();
  const std::string back = (dir / "gait back.c3d").string();
  ASSERT_EQ(Efase({"convert", in, trc}).exit_code, 0);
  ASSERT_EQ(Efase({"convert", trc, back}).exit_code, 0);
  for (const char* frame : {"0", "150", "300"}) {
    const json a = json::parse(Efase({"inspect", in, "--json", "--frame", frame}).out);
    const json b = json::parse(Efase({"inspect", back, "--json", "--frame", frame}).out);
    EXPECT_EQ(a["labels"], b["labels"]);
    EXPECT_EQ(a["rate"], b["rate"]);
    EXPECT_EQ(a["first_frame"], b["first_frame"]);
    EXPECT_EQ(a["frames"], b["frames"]);
    EXPECT_EQ(a["xyz"], b["xyz"]);  // shortest float text both ways: identical samples
  }
}

TEST(CliConvert, WritesCsv) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = CreateTestDir();
  const std::string csv = (dir / "knee.csv").string();
  const CommandRun run =
      Efase({"convert", (SharedDataDir() / "trc" / "exampleFormat.trc").string(), csv});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  std::istringstream lines(Slurp(csv));
  std::string header, row;
  std::getline(lines, header);
  std::getline(lines, row);
  EXPECT_EQ(header,
            "frame,time_s,marker1_x,marker1_y,marker1_z,marker2_x,marker2_y,marker2_z,"
            "marker3_x,marker3_y,marker3_z");
  EXPECT_EQ(row.substr(0, 7), "1,0,,,,");  // marker1 missing in the first row
}

TEST(CliConvert, IntegerStorageOnRequest) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path dir = CreateTestDir();
  const std::string out = (dir / "int.c3d").string();
  ASSERT_EQ(Efase({"convert", (SharedDataDir() / "c3d" / "pc_real.c3d").string(), out, "--int"})
                .exit_code,
            0);
  const json j = json::parse(Efase({"inspect", out, "--json"}).out);
  EXPECT_EQ(j["storage"], "int");
  EXPECT_EQ(j["processor"], "intel");
}

TEST(CliConvert, RejectsUnknownOutputType) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::string in = (SharedDataDir() / "c3d" / "pc_real.c3d").string();
  ExpectOneErrorLine(Efase({"convert", in, (CreateTestDir() / "x.fbx").string()}),
                     "unknown file type '.fbx'");
}

TEST(CliConvert, RejectsUnreadableInputAndWritesNothing) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const std::filesystem::path out = CreateTestDir() / "never.trc";
  const std::string in = (SharedDataDir() / "trc" / "Truncated.trc").string();
  ExpectOneErrorLine(Efase({"convert", in, out.string()}), "Truncated.trc");
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(CliHelp, ListsTheCommands) {
  const CommandRun run = Efase({"help"});
  EXPECT_EQ(run.exit_code, 0);
  EXPECT_THAT(run.out, HasSubstr("inspect"));
  EXPECT_THAT(run.out, HasSubstr("convert"));
  const CommandRun one = Efase({"help", "convert"});
  EXPECT_EQ(one.exit_code, 0);
  EXPECT_THAT(one.out, HasSubstr("usage: efase convert IN OUT")) << one.out;
}

TEST(CliHelp, RejectsUnknownCommandAndMissingArguments) {
  ExpectOneErrorLine(Efase({"frobnicate"}), "frobnicate: no such command");
  ExpectOneErrorLine(Efase({"inspect"}), "FILE is required");
  ExpectOneErrorLine(Efase({"inspect", "a.c3d", "--frame", "x"}), "--frame");
}

}  // namespace
}  // namespace efase
