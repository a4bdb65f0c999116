// efase align check / convert on the real files in shared/data (Festival labels, Praat TextGrids
// in long, short and UTF-16 form, an MFA-style TextGrid), and efase align auto on a synthetic
// voice's speech and on a database, through the real binary.

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "align/audio.h"

#include "tests/app/cli_support.h"
#include "tests/support/matchers.h"
#include "tests/support/sim_session.h"
#include "tests/support/test_support.h"
#include "tests/support/test_voices.h"

namespace efase {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::CreateTestDir;
using testing::Efase;
using testing::SharedDataDir;

// What the file's label means in Festival's phone set, by the rule an aligner's user expects:
// silence ("") is pau, ARPAbet loses its stress digit and its case.
std::string Festival(std::string label) {
  if (label.empty() || label == "sil" || label == "sp") return "pau";
  while (!label.empty() && label.back() >= '0' && label.back() <= '2') label.pop_back();
  for (char& c : label) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return label;
}

void ExpectIntervals(const json& got, const json& want, const char* key, bool map) {
  ASSERT_EQ(got.size(), want.size()) << got.dump();
  for (size_t i = 0; i < want.size(); ++i) {
    const std::string label = want[i][0].get<std::string>();
    EXPECT_EQ(got[i][key], map ? Festival(label) : label) << i;
    EXPECT_NEAR(got[i]["start"].get<double>(), want[i][1].get<double>(), 1e-9) << i;
    EXPECT_NEAR(got[i]["end"].get<double>(), want[i][2].get<double>(), 1e-9) << i;
  }
}

TEST(AlignCli, ChecksEverySharedFile) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  int checked = 0;
  for (const char* folder : {"textgrid", "festival"}) {
    const json expected = testing::LoadExpected(folder);
    for (const auto& [name, want] : expected.items()) {
      const fs::path path = SharedDataDir() / folder / name;
      const testing::CommandRun run = Efase({"align", "check", path.string(), "--json"});
      ASSERT_EQ(run.exit_code, 0) << name << ": " << run.err;
      const json got = json::parse(run.out);
      EXPECT_EQ(got["format"], std::string(folder) == "festival" ? "festival" : "textgrid");
      ExpectIntervals(got["phones"], want["phones"], "phone", true);
      if (want.contains("words")) ExpectIntervals(got["words"], want["words"], "word", false);
      EXPECT_TRUE(got["problems"].empty()) << got["problems"].dump();
      ++checked;
    }
  }
  EXPECT_EQ(checked, 16);
}

TEST(AlignCli, ConvertsBetweenFormats) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const fs::path dir = CreateTestDir();
  const fs::path in = SharedDataDir() / "textgrid" / "s01_short.TextGrid";  // UTF-16
  const testing::CommandRun original = Efase({"align", "check", in.string(), "--json"});
  ASSERT_EQ(original.exit_code, 0) << original.err;
  const json want = json::parse(original.out);
  for (const char* out : {"a.lab", "a.json", "a.TextGrid", "a.htk"}) {
    const fs::path path = dir / out;
    std::vector<std::string> args = {"align", "convert", in.string(), path.string()};
    if (std::string(out) == "a.htk") args.insert(args.end(), {"--format", "htk"});
    const testing::CommandRun run = Efase(args);
    ASSERT_EQ(run.exit_code, 0) << out << ": " << run.err;
    const testing::CommandRun back = Efase({"align", "check", path.string(), "--json"});
    ASSERT_EQ(back.exit_code, 0) << out << ": " << back.err;
    const json got = json::parse(back.out);
    ASSERT_EQ(got["phones"].size(), want["phones"].size()) << out;
    for (size_t i = 0; i < got["phones"].size(); ++i) {
      EXPECT_EQ(got["phones"][i]["phone"], want["phones"][i]["phone"]) << out;
      EXPECT_NEAR(
          got["phones"][i]["end"].get<double>(), want["phones"][i]["end"].get<double>(), 1e-6)
          << out;
    }
  }
  testing::ExpectOneErrorLine(Efase({"align", "convert", in.string(), (dir / "x.doc").string()}),
                              "x.doc");
}

TEST(AlignCli, InvalidFilesExitTwoWithTheirLines) {
  const fs::path dir = CreateTestDir();
  std::ofstream(dir / "bad.lab") << "#\n0.20 100 pau\n0.35 100 ay\n0.30 100 zz\n";
  const testing::CommandRun run = Efase({"align", "check", (dir / "bad.lab").string()});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_THAT(run.err, HasSubstr("bad.lab:4")) << run.err;
  std::ofstream(dir / "junk.bin", std::ios::binary)
      << std::string("\x01\x02\x7f\xff\xfe\x00garbage", 12);
  const testing::CommandRun junk = Efase({"align", "check", (dir / "junk.bin").string()});
  EXPECT_EQ(junk.exit_code, 2);
  EXPECT_THAT(junk.err, HasSubstr("junk.bin")) << junk.err;
  testing::ExpectOneErrorLine(Efase({"align", "check", (dir / "missing.lab").string()}),
                              "missing.lab");
}

TEST(AlignCli, ImportsRevisionsIntoTheDatabase) {
  const fs::path dir = CreateTestDir();
  const fs::path db = dir / "align.sqlite";
  const fs::path session = testing::CachedSession(3, 11);
  ASSERT_EQ(Efase({"ingest",
                   "--db",
                   db.string(),
                   (session / "takes/s001_happy.c3d").string(),
                   "--emotion",
                   "happy"})
                .exit_code,
            0);
  const std::string lab = (session / "takes/s001_happy.lab").string();
  const testing::CommandRun first = Efase(
      {"align", "import", "--db", db.string(), "--take", "s001_happy", lab, "--author", "ana"});
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_THAT(first.out, HasSubstr("revision 1")) << first.out;
  const testing::CommandRun shown =
      Efase({"align", "show", "--db", db.string(), "--take", "s001_happy", "--json"});
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  const json got = json::parse(shown.out);
  const json want = json::parse(Efase({"align", "check", lab, "--json"}).out);
  ASSERT_EQ(got["intervals"].size(), want["phones"].size());
  for (size_t i = 0; i < got["intervals"].size(); ++i) {
    EXPECT_EQ(got["intervals"][i]["phone"], want["phones"][i]["phone"]);
    EXPECT_NEAR(
        got["intervals"][i]["end"].get<double>(), want["phones"][i]["end"].get<double>(), 1e-9);
  }
  EXPECT_EQ(got["history"][0]["author"], "ana");
  // The true alignment as revision 2, exported as a TextGrid and back.
  const std::string truth = (session / "truth/s001_happy.lab").string();
  ASSERT_EQ(
      Efase({"align", "import", "--db", db.string(), "--take", "s001_happy", truth}).exit_code, 0);
  const fs::path grid = dir / "s001_happy.TextGrid";
  ASSERT_EQ(
      Efase(
          {"align", "export", "--db", db.string(), "--take", "s001_happy", "--out", grid.string()})
          .exit_code,
      0);
  EXPECT_EQ(Efase({"align", "check", grid.string()}).exit_code, 0);
  const json history =
      json::parse(Efase({"align", "show", "--db", db.string(), "--take", "s001_happy", "--json"})
                      .out)["history"];
  ASSERT_EQ(history.size(), 2u);
  EXPECT_EQ(history[1]["parent"], 1);
  // An alignment longer than the take, an unknown phone, a wrong --format: nothing stored.
  std::ofstream(dir / "long.lab") << "#\n0.5 100 pau\n60.0 100 aa\n";
  testing::ExpectOneErrorLine(Efase({"align",
                                     "import",
                                     "--db",
                                     db.string(),
                                     "--take",
                                     "s001_happy",
                                     (dir / "long.lab").string()}),
                              "long.lab:3");
  std::ofstream(dir / "zz.lab") << "#\n0.5 100 pau\n0.9 100 zz\n";
  testing::ExpectOneErrorLine(Efase({"align",
                                     "import",
                                     "--db",
                                     db.string(),
                                     "--take",
                                     "s001_happy",
                                     (dir / "zz.lab").string()}),
                              "zz");
  testing::ExpectOneErrorLine(Efase({"align",
                                     "import",
                                     "--db",
                                     db.string(),
                                     "--take",
                                     "s001_happy",
                                     lab,
                                     "--format",
                                     "textgrid"}),
                              "not textgrid");
  testing::ExpectOneErrorLine(
      Efase({"align", "import", "--db", db.string(), "--take", "nope", lab}), "nope");
  EXPECT_EQ(
      json::parse(Efase({"align", "show", "--db", db.string(), "--take", "s001_happy", "--json"})
                      .out)["history"]
          .size(),
      2u);
  // An older revision on request.
  const json one = json::parse(Efase({"align",
                                      "show",
                                      "--db",
                                      db.string(),
                                      "--take",
                                      "s001_happy",
                                      "--revision",
                                      "1",
                                      "--json"})
                                   .out);
  EXPECT_EQ(one["revision"], 1);
  // Restore revision 1 as revision 3.
  const testing::CommandRun restored =
      Efase({"align", "restore", "--db", db.string(), "--take", "s001_happy", "--revision", "1"});
  ASSERT_EQ(restored.exit_code, 0) << restored.err;
  const json latest = json::parse(
      Efase({"align", "show", "--db", db.string(), "--take", "s001_happy", "--json"}).out);
  EXPECT_EQ(latest["history"].size(), 3u);
  EXPECT_EQ(latest["intervals"], one["intervals"]);
  testing::ExpectOneErrorLine(
      Efase({"align", "restore", "--db", db.string(), "--take", "s001_happy", "--revision", "9"}),
      "9");
}

TEST(AlignCli, DrawsSpectrograms) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const fs::path dir = CreateTestDir();
  const fs::path png = dir / "s01.png";
  const testing::CommandRun run = Efase({"align",
                                         "spectrogram",
                                         (SharedDataDir() / "festival" / "s01.wav").string(),
                                         "--out",
                                         png.string()});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(testing::Slurp(png).substr(1, 3), "PNG");
  const fs::path db = dir / "audio.sqlite";
  const fs::path session = testing::CachedSession(3, 11);
  ASSERT_EQ(Efase({"ingest", "--db", db.string(), session.string()}).exit_code, 0);
  const fs::path take_png = dir / "take.png";
  ASSERT_EQ(Efase({"align",
                   "spectrogram",
                   "--db",
                   db.string(),
                   "--take",
                   "s002_angry",
                   "--out",
                   take_png.string(),
                   "--window",
                   "256",
                   "--hop",
                   "64"})
                .exit_code,
            0);
  EXPECT_GT(fs::file_size(take_png), 1000u);
  testing::ExpectOneErrorLine(
      Efase(
          {"align", "spectrogram", (dir / "s01.png").string(), "--out", (dir / "x.png").string()}),
      "s01.png");
}

constexpr const char* kLine = "Please call Stella and ask her to bring these things.";

// flite's slt voice saying kLine (speech the acoustic model was not built on).
const testing::VoiceSample& SltLine() {
  static const testing::VoiceSample sample = [] {
    const fs::path dir = testing::ProcessTempDir("align_cli");
    fs::create_directories(dir);
    return testing::SpeakWith(testing::TestVoice::kFliteSlt, {kLine}, dir.string()).value().front();
  }();
  return sample;
}

TEST(AlignAutoCli, AlignsAFileWithoutADatabase) {
  const fs::path grid = CreateTestDir() / "line.TextGrid";
  const json report = testing::RunJson(
      {"align", "auto", SltLine().wav_path, "--text", kLine, "--out", grid.string(), "--json"});
  ASSERT_TRUE(report.is_object());
  ASSERT_GT(report["phones"].size(), 30u);
  EXPECT_EQ(report["phones"][0]["phone"], "pau");
  for (const json& p : report["phones"]) {
    EXPECT_GE(p["confidence"].get<double>(), 0);
    EXPECT_LE(p["confidence"].get<double>(), 1);
  }
  ASSERT_EQ(report["words"].size(), 10u);
  EXPECT_EQ(report["words"][2]["word"], "Stella");
  EXPECT_GT(report["audio_s"].get<double>(), 2);
  EXPECT_TRUE(report["timings"].contains("align_ms"));
  // The file it wrote is a valid TextGrid with the same phones.
  const json checked = testing::RunJson({"align", "check", grid.string(), "--json"});
  ASSERT_EQ(checked["phones"].size(), report["phones"].size());
  int words = 0;  // the words tier: the ten words, and silences between them
  for (const json& w : checked["words"]) words += w["word"].get<std::string>().empty() ? 0 : 1;
  EXPECT_EQ(words, 10);
}

TEST(AlignAutoCli, BadInputIsOneLineAndExitTwo) {
  const fs::path dir = CreateTestDir();
  const std::string out = (dir / "x.lab").string();
  testing::ExpectOneErrorLine(Efase({"align",
                                     "auto",
                                     SltLine().wav_path,
                                     "--text",
                                     "The quick brown fox jumps over the lazy dog.",
                                     "--out",
                                     out}),
                              "does not match the text");
  testing::ExpectOneErrorLine(Efase({"align", "auto", SltLine().wav_path, "--out", out}), "--text");
  testing::ExpectOneErrorLine(Efase({"align",
                                     "auto",
                                     SltLine().wav_path,
                                     "--text",
                                     "hello",
                                     "--out",
                                     (dir / "x.doc").string()}),
                              "x.doc");
  testing::ExpectOneErrorLine(
      Efase({"align", "auto", SltLine().wav_path, "--text", "中文", "--out", out}), "cannot say");
  EXPECT_FALSE(fs::exists(out));
  // Ten minutes of audio: refused from the file's header, before it is read.
  align::Audio long_audio{8000, 1, std::vector<float>(8000 * 600, 0.f)};
  const std::vector<uint8_t> bytes = align::EncodeWav(long_audio);
  const fs::path wav = dir / "ten_minutes.wav";
  std::ofstream(wav, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size()));
  testing::ExpectOneErrorLine(Efase({"align", "auto", wav.string(), "--text", kLine, "--out", out}),
                              "at most 120 s at a time");
}

TEST(AlignAutoCli, WritesRevisionsIntoTheDatabase) {
  const fs::path dir = CreateTestDir();
  const std::string db = (dir / "db.sqlite").string();
  const fs::path session = testing::CachedSession(3, 11);  // with the stage's alignments
  ASSERT_EQ(Efase({"ingest", "--db", db, (session / "session.json").string()}).exit_code, 0);
  // Revision 1 is the stage's ("ingest"): left unless --force.
  const json left = testing::RunJson({"align", "auto", "--db", db, "--take", "s002_sad", "--json"});
  EXPECT_EQ(left["left"], 1);
  EXPECT_THAT(left["takes"][0]["message"].get<std::string>(), HasSubstr("is by ingest"));
  const json forced =
      testing::RunJson({"align", "auto", "--db", db, "--take", "s002_sad", "--force", "--json"});
  EXPECT_EQ(forced["aligned"], 1);
  EXPECT_EQ(forced["takes"][0]["revision"], 2);
  const json shown =
      testing::RunJson({"align", "show", "--db", db, "--take", "s002_sad", "--json"});
  EXPECT_EQ(shown["history"][1]["author"], "efase align auto");
  EXPECT_TRUE(shown["intervals"][1].contains("confidence"));
  // --all leaves the stage's revisions and the unchanged one.
  const testing::CommandRun all = Efase({"align", "auto", "--db", db, "--all"});
  ASSERT_EQ(all.exit_code, 0) << all.err;
  EXPECT_THAT(all.out, HasSubstr("aligned 0 takes, left 12")) << all.out;
  EXPECT_THAT(all.err, HasSubstr("[12/12]")) << all.err;
  // A text that is not what the take says: exit 2, nothing written.
  testing::ExpectOneErrorLine(
      Efase({"align", "auto", "--db", db, "--take", "s002_sad", "--text", kLine}),
      "does not match");
  testing::ExpectOneErrorLine(Efase({"align", "auto", "--db", db}), "--take ID or --all");
}

TEST(AlignAutoCli, LearnsBoundaryCorrectionsFromTakesAPersonCorrected) {
  const fs::path dir = CreateTestDir();
  const std::string db = (dir / "db.sqlite").string();
  const fs::path session = testing::CachedSession(3, 11);  // with the stage's alignments
  ASSERT_EQ(Efase({"ingest", "--db", db, (session / "session.json").string()}).exit_code, 0);
  // Three takes aligned automatically (revision 2), then put back by a person (revision 3).
  for (const char* take : {"s001_neutral", "s002_happy", "s003_sad"}) {
    ASSERT_EQ(Efase({"align", "auto", "--db", db, "--take", take, "--force"}).exit_code, 0);
    ASSERT_EQ(
        Efase(
            {"align", "restore", "--db", db, "--take", take, "--revision", "1", "--author", "ana"})
            .exit_code,
        0);
  }
  const json taught =
      testing::RunJson({"align", "auto", "--db", db, "--take", "s002_sad", "--force", "--json"});
  EXPECT_EQ(taught["aligned"], 1);
  EXPECT_THAT(taught["corrections"].get<std::string>(), HasSubstr("of 3 takes a person corrected"))
      << taught.dump();
  EXPECT_THAT(taught["takes"][0]["message"].get<std::string>(), HasSubstr("boundary corrections"));
  const json plain = testing::RunJson(
      {"align", "auto", "--db", db, "--take", "s002_sad", "--force", "--no-corrections", "--json"});
  EXPECT_EQ(plain["corrections"], "no boundary corrections (not asked for)");
  EXPECT_EQ(plain["takes"][0]["message"].get<std::string>().find("boundary corrections"),
            std::string::npos);
  testing::ExpectOneErrorLine(Efase({"align",
                                     "auto",
                                     SltLine().wav_path,
                                     "--text",
                                     kLine,
                                     "--out",
                                     (dir / "x.lab").string(),
                                     "--no-corrections"}),
                              "--no-corrections goes with --db");
}

}  // namespace
}  // namespace efase
