// efase synth: the real binary on an ingested, rebuilt simulated session (tests/app/
// synth_cli_support.h) — phonemes with emotion intervals, a take's own alignment, node
// constraints, the three output formats, the baselines and --rate, a phone the database lacks,
// text through Festival, and bad input.

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "align/boundary_accuracy.h"

#include "tests/app/cli_support.h"
#include "tests/app/synth_cli_support.h"
#include "tests/support/matchers.h"
#include "tests/support/test_support.h"
#include "tests/support/test_voices.h"

namespace efase {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace testing;

// A time in seconds with every digit, so that the binary reads back this very double.
std::string Exact(double s) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o.precision(17);
  o << s;
  return o.str();
}

struct Phone {
  double start_s = 0, end_s = 0;
  std::string label;
};

// A Festival label file: a header up to "#", then "end_time [color] phone" lines.
std::vector<Phone> ReadLab(const fs::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<Phone> phones;
  std::string line;
  bool body = false;
  double start = 0;
  while (std::getline(in, line)) {
    if (!body) {
      body = line.rfind('#', 0) == 0;
      continue;
    }
    std::istringstream ss(line);
    ss.imbue(std::locale::classic());
    std::vector<std::string> f;
    for (std::string w; ss >> w;) f.push_back(w);
    if (f.size() < 2) continue;
    const double end = std::stod(f[0]);
    phones.push_back({start, end, f.back()});
    start = end;
  }
  return phones;
}

fs::path LabOf(const std::string& take) {
  return SynthSessionDir() / SynthSessionTake(take)["lab"].get<std::string>();
}

int64_t FramesAt(double end_s, double rate_hz) {
  return static_cast<int64_t>(std::ceil(end_s * rate_hz - 1e-9));
}

std::vector<std::string> CsvFields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ss(line);
  for (std::string f; std::getline(ss, f, ',');) fields.push_back(f);
  return fields;
}

TEST(SynthCli, PhonemesWithEmotionIntervals) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path db = SynthDatabase();
  const fs::path lab = LabOf("s002_neutral");
  const std::vector<Phone> phones = ReadLab(lab);
  ASSERT_GT(phones.size(), 5u);
  ASSERT_EQ(phones.front().label, "pau");
  const double end = phones.back().end_s;
  const double half = std::stod(Exact(end / 2));
  WriteFile(dir / "emotions.txt", Exact(half) + " angry\n" + Exact(end) + " sad\n");
  const fs::path out = dir / "out.c3d";
  const std::string before = testing::Slurp(db);
  const json r = RunJson({"synth",
                          "--db",
                          db.string(),
                          "--phonemes",
                          lab.string(),
                          "--emotions",
                          (dir / "emotions.txt").string(),
                          "--out",
                          out.string(),
                          "--json"});
  ASSERT_TRUE(r.is_object());
  EXPECT_EQ(testing::Slurp(db), before) << "synth wrote to the database";
  ASSERT_EQ(r["path"].size(), phones.size());
  int angry = 0, sad = 0, spoken = 0, matching = 0;
  double transition = 0, observation = 0, emotion = 0;
  for (size_t i = 0; i < phones.size(); ++i) {
    const json& p = r["path"][i];
    EXPECT_EQ(p["index"], i);
    EXPECT_EQ(p["phone"], phones[i].label) << i;
    EXPECT_NEAR(p["start"].get<double>(), phones[i].start_s, 1e-6) << i;
    EXPECT_NEAR(p["end"].get<double>(), phones[i].end_s, 1e-6) << i;
    // The interval that holds the phone's middle.
    const double middle = 0.5 * (phones[i].start_s + phones[i].end_s);
    const std::string target = middle < half ? "angry" : "sad";
    EXPECT_EQ(p["target_emotion"], target) << i;
    (target == "angry" ? angry : sad) += 1;
    if (phones[i].label == "pau") {
      EXPECT_TRUE(p["node"].is_null()) << i;
      EXPECT_TRUE(p["emotion"].is_null()) << i;
      continue;
    }
    ++spoken;
    ASSERT_TRUE(p["node"].is_number_integer()) << p.dump();
    EXPECT_GT(p["node"].get<int64_t>(), 0);
    EXPECT_EQ(p["node_phone"], phones[i].label) << i;  // the database has every phone of it
    EXPECT_FALSE(p["constrained"].get<bool>()) << i;
    EXPECT_GT(p["frames"].get<int64_t>(), 0) << i;
    matching += p["emotion"] == p["target_emotion"];
    transition += p["cost"]["transition"].get<double>();
    observation += p["cost"]["observation"].get<double>();
    emotion += p["cost"]["emotion"].get<double>();
  }
  EXPECT_GT(angry, 1);
  EXPECT_GT(sad, 1);
  // The emotion penalty steers most phones to nodes of their target emotion.
  EXPECT_GE(4 * matching, 3 * spoken) << matching << " of " << spoken;
  const json& cost = r["cost"];
  const double total = cost["total"].get<double>();
  EXPECT_GT(total, 0);
  EXPECT_NEAR(total,
              cost["transition"].get<double>() + cost["observation"].get<double>() +
                  cost["emotion"].get<double>(),
              1e-6 * (1 + total));
  EXPECT_NEAR(cost["transition"].get<double>(),
              cost["smoothing"].get<double>() + cost["position_velocity"].get<double>(),
              1e-6 * (1 + total));
  // The path's terms add up to the totals (per-phone costs are single precision).
  EXPECT_NEAR(transition, cost["transition"].get<double>(), 1e-4 * (1 + total));
  EXPECT_NEAR(observation, cost["observation"].get<double>(), 1e-4 * (1 + total));
  EXPECT_NEAR(emotion, cost["emotion"].get<double>(), 1e-4 * (1 + total));
  EXPECT_GE(r["candidates"].get<int64_t>(), spoken);
  EXPECT_EQ(r["rate"].get<double>(), 120.0);
  EXPECT_EQ(r["frames"].get<int64_t>(), FramesAt(end, 120.0));
  EXPECT_EQ(r["out"], out.string());
  EXPECT_TRUE(r["warnings"].empty()) << r["warnings"].dump();
  EXPECT_GE(r["timings"]["search_ms"].get<double>(), 0);
  EXPECT_GE(r["timings"]["total_ms"].get<double>(), r["timings"]["search_ms"].get<double>());
  // The process's peak memory: at least the library it held.
  EXPECT_GT(r["peak_rss_mb"].get<double>(), 10.0);
  // The animation: the database's 90 markers, every frame.
  ASSERT_TRUE(fs::exists(out));
  const json c3d = RunJson({"inspect", out.string(), "--json"});
  EXPECT_EQ(c3d["points"], 90);
  EXPECT_EQ(c3d["labels"].size(), 90u);
  EXPECT_EQ(c3d["frames"], r["frames"]);
  EXPECT_EQ(c3d["rate"].get<double>(), 120.0);
  EXPECT_EQ(c3d["units"], "mm");
}

// Ground truth: a take's own alignment and emotion, with the take in the database, come back
// as that take's nodes in order, observation and emotion costs zero.
TEST(SynthCli, OwnAlignmentGivesBackTheTake) {
  const fs::path dir = testing::CreateTestDir();
  const std::string take = "s003_sad";
  const std::vector<Phone> phones = ReadLab(LabOf(take));
  WriteFile(dir / "emotions.txt", Exact(phones.back().end_s) + " sad\n");
  const json r = RunJson({"synth",
                          "--db",
                          SynthDatabase().string(),
                          "--phonemes",
                          LabOf(take).string(),
                          "--emotions",
                          (dir / "emotions.txt").string(),
                          "--out",
                          (dir / "out.c3d").string(),
                          "--json"});
  ASSERT_TRUE(r.is_object());
  int64_t last_frame = -1;
  for (const json& p : r["path"]) {
    if (p["node"].is_null()) continue;
    EXPECT_EQ(p["take"], take) << p.dump();
    EXPECT_GT(p["first_frame"].get<int64_t>(), last_frame) << p.dump();
    last_frame = p["first_frame"].get<int64_t>();
  }
  EXPECT_LT(r["cost"]["observation"].get<double>(), 1e-9);
  EXPECT_EQ(r["cost"]["emotion"].get<double>(), 0.0);
  EXPECT_LT(r["cost"]["smoothing"].get<double>(), 1e-9);
}

TEST(SynthCli, ConstraintsPinNodes) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path db = SynthDatabase();
  const fs::path lab = LabOf("s004_angry");
  const std::vector<Phone> phones = ReadLab(lab);
  const std::vector<std::string> base = {
      "synth", "--db", db.string(), "--phonemes", lab.string(), "--json"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  const json free = RunJson(with({"--out", (dir / "free.c3d").string()}));
  ASSERT_TRUE(free.is_object());
  // Two spoken phones, each pinned to a node of its phone that the free search did not take.
  std::vector<int> spoken;
  for (size_t i = 0; i < phones.size(); ++i) {
    if (phones[i].label != "pau") spoken.push_back(static_cast<int>(i));
  }
  ASSERT_GE(spoken.size(), 4u);
  const int a = spoken[1];
  const int b = spoken[spoken.size() - 2];
  std::map<int, int64_t> pinned;
  for (int index : {a, b}) {
    const json nodes =
        RunJson({"db", "nodes", "--db", db.string(), "--phoneme", phones[index].label, "--json"});
    for (const json& n : nodes) {
      if (n["id"] != free["path"][index]["node"] && !n["deleted"].get<bool>()) {
        pinned[index] = n["id"].get<int64_t>();
        break;
      }
    }
    ASSERT_TRUE(pinned.count(index)) << "/" << phones[index].label << "/ has one node";
  }
  WriteFile(dir / "constraints.txt",
            "# phone node\n" + std::to_string(a) + " " + std::to_string(pinned[a]) + "\n" +
                std::to_string(b) + " " + std::to_string(pinned[b]) + "  # the second\n");
  const json r = RunJson(with(
      {"--constraints", (dir / "constraints.txt").string(), "--out", (dir / "c.c3d").string()}));
  ASSERT_TRUE(r.is_object());
  ASSERT_EQ(r["path"].size(), phones.size());
  for (size_t i = 0; i < phones.size(); ++i) {
    const json& p = r["path"][i];
    if (p["node"].is_null()) continue;
    const bool is_pinned = pinned.count(static_cast<int>(i)) > 0;
    EXPECT_EQ(p["constrained"].get<bool>(), is_pinned) << i;
    if (is_pinned) {
      EXPECT_EQ(p["node"].get<int64_t>(), pinned[static_cast<int>(i)]) << i;
    }
  }
  // The optimum under constraints costs no less than the free one.
  EXPECT_GE(r["cost"]["total"].get<double>(), free["cost"]["total"].get<double>() - 1e-9);

  // A node of another phone: index a's node on the first spoken phone of another phone.
  int other = -1;
  for (int i : spoken) {
    if (phones[i].label != phones[a].label) {
      other = i;
      break;
    }
  }
  ASSERT_GE(other, 0);
  auto bad = [&](const std::string& name, const std::string& text) {
    WriteFile(dir / name, text);
    return Efase(with({"--constraints", (dir / name).string(), "--out", (dir / "x.c3d").string()}));
  };
  const auto wrong_phone =
      bad("wrong_phone.txt", std::to_string(other) + " " + std::to_string(pinned[a]) + "\n");
  ExpectOneErrorLine(wrong_phone, "is /" + phones[a].label + "/");
  EXPECT_THAT(wrong_phone.err,
              HasSubstr("but phone " + std::to_string(other) + " is /" + phones[other].label + "/"))
      << wrong_phone.err;
  const std::string count = std::to_string(phones.size());
  ExpectOneErrorLine(bad("range.txt", count + " " + std::to_string(pinned[a]) + "\n"),
                     "the input has " + count + " phones");
  ExpectOneErrorLine(bad("pause.txt", "0 " + std::to_string(pinned[a]) + "\n"), "pause");
  ExpectOneErrorLine(bad("missing.txt", std::to_string(a) + " 999999\n"), "999999");
  ExpectOneErrorLine(bad("twice.txt",
                         std::to_string(a) + " " + std::to_string(pinned[a]) + "\n" +
                             std::to_string(a) + " " + std::to_string(pinned[a]) + "\n"),
                     "twice.txt:2");
  EXPECT_FALSE(fs::exists(dir / "x.c3d"));
}

TEST(SynthCli, WritesTrcAndCsv) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path lab = LabOf("s005_happy");
  const int64_t frames = FramesAt(ReadLab(lab).back().end_s, 120.0);
  for (const char* name : {"out.c3d", "out.trc", "out.csv"}) {
    const auto run = Efase({"synth",
                            "--db",
                            SynthDatabase().string(),
                            "--phonemes",
                            lab.string(),
                            "--out",
                            (dir / name).string()});
    ASSERT_EQ(run.exit_code, 0) << run.err;
    EXPECT_THAT(run.out, HasSubstr("-> " + (dir / name).string())) << run.out;
    EXPECT_GT(fs::file_size(dir / name), 1000u) << name;
  }
  const std::string trc = testing::Slurp(dir / "out.trc");
  EXPECT_EQ(trc.rfind("PathFileType", 0), 0u);
  // The same animation in the CSV: a header, then one row per frame of 2 + 90 × 3 values, and
  // its first frame is the C3D's.
  std::ifstream csv(dir / "out.csv");
  std::string header, first, line;
  ASSERT_TRUE(std::getline(csv, header));
  EXPECT_EQ(header.rfind("frame,time_s,", 0), 0u) << header.substr(0, 40);
  EXPECT_EQ(CsvFields(header).size(), 2u + 270u);
  ASSERT_TRUE(std::getline(csv, first));
  int64_t rows = 1;
  while (std::getline(csv, line)) rows += !line.empty();
  EXPECT_EQ(rows, frames);
  const std::vector<std::string> values = CsvFields(first);
  ASSERT_EQ(values.size(), 2u + 270u);
  const json c3d = RunJson({"inspect", (dir / "out.c3d").string(), "--json"});
  ASSERT_EQ(c3d["xyz"].size(), 90u);
  for (size_t k = 0; k < 90; ++k) {
    for (size_t c = 0; c < 3; ++c) {
      EXPECT_NEAR(std::stod(values[2 + 3 * k + c]), c3d["xyz"][k][c].get<double>(), 1e-3)
          << c3d["labels"][k] << " " << c;
    }
  }
}

TEST(SynthCli, BaselinesAndRate) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path lab = LabOf("s001_happy");
  const double end = ReadLab(lab).back().end_s;
  auto synth = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {"synth",
                                     "--db",
                                     SynthDatabase().string(),
                                     "--phonemes",
                                     lab.string(),
                                     "--out",
                                     (dir / "out.c3d").string(),
                                     "--json"};
    args.insert(args.end(), extra.begin(), extra.end());
    return RunJson(args);
  };
  const json best = synth({});
  const json greedy = synth({"--method", "greedy"});
  const json random = synth({"--method", "random", "--seed", "5"});
  const json again = synth({"--method", "random", "--seed", "5"});
  ASSERT_TRUE(best.is_object() && greedy.is_object() && random.is_object() && again.is_object());
  // The search finds the optimum: no baseline does better.
  const double optimum = best["cost"]["total"].get<double>();
  EXPECT_GE(greedy["cost"]["total"].get<double>(), optimum - 1e-9);
  EXPECT_GT(random["cost"]["total"].get<double>(), optimum);
  EXPECT_EQ(random["path"], again["path"]);  // the seed decides
  const json slow = synth({"--rate", "60"});
  ASSERT_TRUE(slow.is_object());
  EXPECT_EQ(slow["rate"].get<double>(), 60.0);
  EXPECT_EQ(slow["frames"].get<int64_t>(), FramesAt(end, 60.0));
  const json c3d = RunJson({"inspect", (dir / "out.c3d").string(), "--json"});
  EXPECT_EQ(c3d["rate"].get<double>(), 60.0);
  EXPECT_EQ(c3d["frames"], slow["frames"]);
}

// The simulated session never says /f/: its viseme class stands in, with a warning.
TEST(SynthCli, SubstitutesAMissingPhone) {
  const fs::path dir = testing::CreateTestDir();
  ASSERT_EQ(RunJson({"db", "nodes", "--db", SynthDatabase().string(), "--phoneme", "f", "--json"}),
            json::array());
  WriteFile(dir / "f.lab", "#\n0.2 100 pau\n0.3 100 f\n0.4 100 ay\n0.5 100 v\n0.7 100 pau\n");
  const auto run = Efase({"synth",
                          "--db",
                          SynthDatabase().string(),
                          "--phonemes",
                          (dir / "f.lab").string(),
                          "--out",
                          (dir / "f.c3d").string(),
                          "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json r = json::parse(run.out);
  ASSERT_EQ(r["path"].size(), 5u);
  EXPECT_EQ(r["path"][1]["phone"], "f");
  EXPECT_EQ(r["path"][1]["node_phone"], "v");
  EXPECT_EQ(r["path"][3]["node_phone"], "v");
  ASSERT_EQ(r["warnings"].size(), 1u);
  EXPECT_THAT(r["warnings"][0].get<std::string>(), HasSubstr("/f/"));
  EXPECT_THAT(run.err, HasSubstr("efase: synth: phone /f/")) << run.err;
}

TEST(SynthCli, TextThroughFestival) {
  const fs::path dir = testing::CreateTestDir();
  const fs::path wav = dir / "speech.wav";
  const json r = RunJson({"synth",
                          "--db",
                          SynthDatabase().string(),
                          "--text",
                          "I know you meant it",
                          "--emotion",
                          "happy",
                          "--audio",
                          wav.string(),
                          "--out",
                          (dir / "out.c3d").string(),
                          "--json"});
  ASSERT_TRUE(r.is_object());
  EXPECT_EQ(testing::Slurp(wav).substr(0, 4), "RIFF");
  ASSERT_GT(r["path"].size(), 5u);
  EXPECT_EQ(r["path"][0]["phone"], "pau");
  EXPECT_EQ(r["path"].back()["phone"], "pau");
  int spoken = 0;
  double previous_end = 0;
  for (const json& p : r["path"]) {
    EXPECT_EQ(p["target_emotion"], "happy") << p.dump();
    EXPECT_NEAR(p["start"].get<double>(), previous_end, 1e-6) << p.dump();
    previous_end = p["end"].get<double>();
    spoken += !p["node"].is_null();
  }
  EXPECT_GE(spoken, 8);  // ay n ow y uw m eh n t ih t
  EXPECT_EQ(r["frames"].get<int64_t>(), FramesAt(previous_end, 120.0));
  EXPECT_TRUE(fs::exists(dir / "out.c3d"));
}

TEST(SynthCli, RecordedLineIsAlignedAndKeptAsTheSpeech) {
  // A voice actor's line: flite's awb voice, not the database's speaker, nor Festival's.
  const fs::path dir = testing::CreateTestDir();
  const std::string text = "And so you just abandoned them?";
  const testing::VoiceSample line =
      testing::SpeakWith(testing::TestVoice::kFliteAwb, {text}, dir.string()).value().front();
  const std::string before = testing::Slurp(line.wav_path);
  const json r = RunJson({"synth",
                          "--db",
                          SynthDatabase().string(),
                          "--text",
                          text,
                          "--recording",
                          line.wav_path,
                          "--emotion",
                          "sad",
                          "--out",
                          (dir / "out.c3d").string(),
                          "--json"});
  ASSERT_TRUE(r.is_object());
  EXPECT_EQ(testing::Slurp(line.wav_path), before);  // the recording is read, never written
  // The phones are the aligner's on the recording's clock: they end where the recording does,
  // and their boundaries lie near flite's own.
  std::vector<align::Interval> phones;
  for (const json& p : r["path"]) {
    phones.push_back(
        {p["phone"].get<std::string>(), p["start"].get<double>(), p["end"].get<double>()});
  }
  ASSERT_FALSE(phones.empty());
  EXPECT_NEAR(phones.back().end, line.truth.back().end, 0.02);
  align::BoundaryErrors errors;
  align::CompareBoundaries(line.truth, phones, errors);
  std::vector<double> all = errors.between_phones_ms;
  all.insert(all.end(), errors.next_to_silence_ms.begin(), errors.next_to_silence_ms.end());
  EXPECT_GE(align::Summarize(all).boundaries, errors.reference_boundaries - 2);
  EXPECT_GE(align::Summarize(all).within_50, 0.9) << align::FormatSummary(align::Summarize(all));
  // --audio naming the recording (a file that exists) does the same, and says so.
  const testing::CommandRun same = Efase({"synth",
                                          "--db",
                                          SynthDatabase().string(),
                                          "--text",
                                          text,
                                          "--audio",
                                          line.wav_path,
                                          "--emotion",
                                          "sad",
                                          "--out",
                                          (dir / "same.c3d").string()});
  ASSERT_EQ(same.exit_code, 0) << same.err;
  EXPECT_THAT(same.out, HasSubstr("(the recorded line, aligned to the text)")) << same.out;
  EXPECT_EQ(testing::Slurp(line.wav_path), before);
  // The wrong text for the recording: one error line, no result.
  const fs::path out2 = dir / "wrong.c3d";
  testing::ExpectOneErrorLine(Efase({"synth",
                                     "--db",
                                     SynthDatabase().string(),
                                     "--text",
                                     "I know you meant it, every word of it, and so did she.",
                                     "--audio",
                                     line.wav_path,
                                     "--out",
                                     out2.string()}),
                              "does not match the text");
  EXPECT_FALSE(fs::exists(out2));
  testing::ExpectOneErrorLine(Efase({"synth",
                                     "--db",
                                     SynthDatabase().string(),
                                     "--text",
                                     "Hello there.",
                                     "--recording",
                                     line.wav_path,
                                     "--audio",
                                     (dir / "x.wav").string(),
                                     "--out",
                                     out2.string()}),
                              "--recording LINE.wav is the speech");
}

TEST(SynthCli, BadInput) {
  const fs::path dir = testing::CreateTestDir();
  const std::string db = SynthDatabase().string();
  const fs::path lab = LabOf("s001_neutral");
  const std::vector<Phone> phones = ReadLab(lab);
  const std::string out = (dir / "out.c3d").string();
  auto synth = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {"synth", "--db", db};
    args.insert(args.end(), extra.begin(), extra.end());
    return Efase(args);
  };
  const std::vector<std::string> good = {"--phonemes", lab.string(), "--out", out};
  ExpectOneErrorLine(Efase({"synth",
                            "--db",
                            (dir / "none.sqlite").string(),
                            "--phonemes",
                            lab.string(),
                            "--out",
                            out}),
                     "none.sqlite");
  EXPECT_FALSE(fs::exists(dir / "none.sqlite"));
  ExpectOneErrorLine(synth({"--out", out}), "--phonemes");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--text", "hello", "--out", out}),
                     "--text");
  // A phone outside Festival's set, once.
  std::string bad_lab = "#\n";
  for (size_t i = 0; i < phones.size(); ++i) {
    bad_lab += Exact(phones[i].end_s) + " 100 " + (i == 3 ? "qx" : phones[i].label) + "\n";
  }
  WriteFile(dir / "bad.lab", bad_lab);
  ExpectOneErrorLine(synth({"--phonemes", (dir / "bad.lab").string(), "--out", out}), "'qx'");
  ExpectOneErrorLine(synth({"--phonemes", (dir / "nofile.lab").string(), "--out", out}),
                     "nofile.lab");
  WriteFile(dir / "short.txt", "0.5 angry\n");
  ExpectOneErrorLine(
      synth({"--phonemes", lab.string(), "--emotions", (dir / "short.txt").string(), "--out", out}),
      "extend the last interval");
  WriteFile(dir / "bored.txt", "0.5 angry\n9 bored\n");
  ExpectOneErrorLine(
      synth({"--phonemes", lab.string(), "--emotions", (dir / "bored.txt").string(), "--out", out}),
      "bored");
  ExpectOneErrorLine(synth({"--text", "hello", "--emotion", "bored", "--out", out}), "bored");
  WriteFile(dir / "constraints.txt", "1 2\nfoo\n");
  ExpectOneErrorLine(synth({"--phonemes",
                            lab.string(),
                            "--constraints",
                            (dir / "constraints.txt").string(),
                            "--out",
                            out}),
                     "constraints.txt:2");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", (dir / "out.xyz").string()}),
                     ".xyz");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", out, "--weights", "foo=1"}),
                     "foo");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", out, "--method", "best2"}),
                     "best2");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", out, "--weights", "velocity=-1"}),
                     "velocity = -1");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", out, "--rate", "-5"}), "--rate");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", out, "--rate", "nan"}), "--rate");
  ExpectOneErrorLine(synth({"--phonemes", lab.string(), "--out", out, "--audio", "x.wav"}),
                     "--audio");
  EXPECT_FALSE(fs::exists(out));
  // A database that was never rebuilt: one take ingested.
  const json& take = SynthSessionTake("s001_neutral");
  const std::string unbuilt = (dir / "unbuilt.sqlite").string();
  const auto ingest = Efase({"ingest",
                             "--db",
                             unbuilt,
                             (SynthSessionDir() / take["c3d"].get<std::string>()).string(),
                             "--emotion",
                             "neutral",
                             "--sentence",
                             "s001",
                             "--text",
                             take["text"].get<std::string>(),
                             "--alignment",
                             lab.string()});
  ASSERT_EQ(ingest.exit_code, 0) << ingest.err;
  ExpectOneErrorLine(Efase({"synth", "--db", unbuilt, "--phonemes", lab.string(), "--out", out}),
                     "`efase db rebuild`");
  ExpectOneErrorLine(Efase({"eval", "--db", unbuilt, "--takes", "s001_neutral"}),
                     "`efase db rebuild`");
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace efase

namespace efase {
namespace {

// A database of two actors, by the command line as a stage's scripts would make it.
const fs::path& TwoActors() {
  static const fs::path db = [] {
    const fs::path dir = testing::CreateTestDir();
    const fs::path session = dir / "session";
    for (const std::vector<std::string>& args :
         {std::vector<std::string>{"sim",
                                   "session",
                                   "--out",
                                   session.string(),
                                   "--sentences",
                                   "3",
                                   "--actors",
                                   "2",
                                   "--emotions",
                                   "neutral",
                                   "--seed",
                                   "4",
                                   "--stage-alignment"},
          std::vector<std::string>{
              "ingest", "--db", (dir / "db.sqlite").string(), (session / "session.json").string()},
          std::vector<std::string>{"db", "rebuild", "--db", (dir / "db.sqlite").string()}}) {
      const CommandRun run = Efase(args);
      EXPECT_EQ(run.exit_code, 0) << args[0] << ": " << run.err;
    }
    return dir / "db.sqlite";
  }();
  return db;
}

TEST(SynthCli, ADatabaseOfSeveralActorsSynthesizesOneOfThemUnlessAsked) {
  const fs::path dir = testing::CreateTestDir();
  const std::string out = (dir / "out.c3d").string();
  const std::vector<std::string> line = {
      "synth",
      "--db",
      TwoActors().string(),
      "--phonemes",
      (TwoActors().parent_path() / "session" / "takes" / "a1_s001_neutral.lab").string(),
      "--out",
      out};
  // Which actor is asked.
  const CommandRun none = Efase(line);
  ExpectOneErrorLine(none, "--actor");
  EXPECT_NE(none.err.find("actor 1, actor 2"), std::string::npos) << none.err;
  // One actor's own nodes: every node of the path is theirs.
  std::vector<std::string> own = line;
  own.insert(own.end(), {"--actor", "actor 2", "--json"});
  const json r = RunJson(own);
  for (const json& p : r["path"]) {
    if (!p["node"].is_null() && p["node"].get<int64_t>() > 0) {
      EXPECT_EQ(p["take"].get<std::string>().rfind("a2_", 0), 0u) << p.dump();
    }
  }
  // The other actor's nodes in this one's face, said on the summary line.
  std::vector<std::string> others = line;
  others.insert(others.end(), {"--actor", "actor 2", "--library", "others"});
  const CommandRun o = Efase(others);
  ASSERT_EQ(o.exit_code, 0) << o.err;
  EXPECT_NE(o.out.find("library: the nodes of actor 1 retargeted into actor 2's face"), std::string::npos)
      << o.out;
  std::vector<std::string> bad = line;
  bad.insert(bad.end(), {"--library", "combined"});
  ExpectOneErrorLine(Efase(bad), "--actor");
  // eval: the held-out take's actor by default, the library and the share said.
  const CommandRun e = Efase({"eval",
                              "--db",
                              TwoActors().string(),
                              "--takes",
                              "a1_s001_neutral",
                              "--library",
                              "combined",
                              "--own-share",
                              "0.5"});
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_NE(e.out.find("library: actor 1's own nodes and the nodes of actor 2"), std::string::npos)
      << e.out;
  EXPECT_NE(e.out.find("own data: 1 of 2 sentences"), std::string::npos) << e.out;
  ExpectOneErrorLine(
      Efase(
          {"eval", "--db", TwoActors().string(), "--takes", "a1_s001_neutral", "--own-share", "2"}),
      "--own-share");
}

}  // namespace
}  // namespace efase
