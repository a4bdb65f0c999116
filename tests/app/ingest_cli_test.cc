// efase ingest / takes / export / pose / record / recordings: the real binary on simulated
// sessions, bad input, and kill -9 in the middle of an ingest or a recording.

#include <chrono>
#include <cmath>
#include <fstream>
#include <set>
#include <thread>

#include <fcntl.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "devices/c3d_reader.h"
#include "devices/c3d_writer.h"
#include "devices/head_pose.h"
#include "sim/stream_server.h"

#include "store/store.h"
#include "tests/app/cli_support.h"
#include "tests/support/matchers.h"
#include "tests/support/sim_session.h"
#include "tests/support/test_support.h"

extern char** environ;

namespace efase {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::CachedSession;
using testing::CreateTestDir;
using testing::Efase;
using testing::ExpectOneErrorLine;

fs::path Session() { return CachedSession(3, 11); }

json SessionJson() {
  std::ifstream in(Session() / "session.json");
  return json::parse(in);
}

json Takes(const fs::path& db) {
  const testing::CommandRun run = Efase({"takes", "--db", db.string(), "--json"});
  EXPECT_EQ(run.exit_code, 0) << run.err;
  return json::parse(run.out);
}

// A child efase whose stderr the test reads line by line.
struct Child {
  pid_t pid = -1;
  int err_fd = -1;
  std::string buffered;

  // The next line of stderr (without '\n'); false at its end.
  bool ReadLine(std::string& line) {
    for (;;) {
      const size_t nl = buffered.find('\n');
      if (nl != std::string::npos) {
        line = buffered.substr(0, nl);
        buffered.erase(0, nl + 1);
        return true;
      }
      char buf[4096];
      const ssize_t n = read(err_fd, buf, sizeof buf);
      if (n <= 0) return false;
      buffered.append(buf, static_cast<size_t>(n));
    }
  }
  int Kill() {
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    close(err_fd);
    return status;
  }
};

Child Spawn(const std::vector<std::string>& args) {
  int fds[2];
  EXPECT_EQ(pipe(fds), 0);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addclose(&actions, fds[0]);
  std::vector<std::string> all = {EFASE_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  Child c;
  EXPECT_EQ(posix_spawn(&c.pid, EFASE_BINARY, &actions, nullptr, argv.data(), environ), 0);
  posix_spawn_file_actions_destroy(&actions);
  close(fds[1]);
  c.err_fd = fds[0];
  return c;
}

TEST(IngestCli, IngestsASimulatedSession) {
  const fs::path db = CreateTestDir() / "stage.sqlite";
  const testing::CommandRun run =
      Efase({"ingest", "--db", db.string(), (Session() / "session.json").string()});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("ingested 12 takes")) << run.out;
  EXPECT_THAT(run.out, HasSubstr("database layout: kept 90 of 102 markers")) << run.out;
  EXPECT_THAT(run.out, HasSubstr("head model: rigid markers")) << run.out;
  EXPECT_THAT(run.err, HasSubstr("12/12 takes")) << run.err;  // progress
  const json takes = Takes(db);
  const json session = SessionJson();
  ASSERT_EQ(takes.size(), session["takes"].size());
  std::set<std::string> ids;
  for (const json& t : takes) {
    ids.insert(t["id"].get<std::string>());
    EXPECT_EQ(t["state"], "clean");
    EXPECT_EQ(t["markers"], 102);
    EXPECT_EQ(t["rate"], 120.0);
    EXPECT_EQ(t["attachments"], json({"audio", "alignment"})) << t.dump();
    EXPECT_EQ(t["content_hash"].get<std::string>().size(), 64u);
    EXPECT_EQ(t["alignment_revision"], 1);  // the stage's alignment, for the linguists
    EXPECT_EQ(t["nodes_stale"], true);
  }
  for (const json& t : session["takes"]) {
    EXPECT_TRUE(ids.count(t["id"].get<std::string>())) << t["id"];
    for (const json& s : takes) {
      if (s["id"] != t["id"]) continue;
      EXPECT_EQ(s["emotion"], t["emotion"]);
      EXPECT_EQ(s["sentence"], t["sentence"]);
      EXPECT_EQ(s["text"], t["text"]);
    }
  }
  // The same content again: reported and skipped, nothing added.
  const testing::CommandRun again = Efase({"ingest", "--db", db.string(), Session().string()});
  EXPECT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(again.out, HasSubstr("ingested 0 takes")) << again.out;
  EXPECT_THAT(again.out, HasSubstr("skipped 12")) << again.out;
  EXPECT_THAT(again.err, HasSubstr("same content as take")) << again.err;
  EXPECT_EQ(Takes(db).size(), 12u);
  // Human-readable list.
  const testing::CommandRun list = Efase({"takes", "--db", db.string()});
  EXPECT_EQ(list.exit_code, 0);
  EXPECT_THAT(list.out, HasSubstr("s001_happy")) << list.out;
  EXPECT_THAT(list.out, HasSubstr("12 takes")) << list.out;

  // Export: clean markers in the database layout, raw ones as captured.
  const fs::path clean = CreateTestDir() / "clean.c3d";
  ASSERT_EQ(Efase({"export",
                   "--db",
                   db.string(),
                   "--take",
                   "s002_sad",
                   "--stage",
                   "clean",
                   "--out",
                   clean.string()})
                .exit_code,
            0);
  Result<devices::Take> exported = devices::ReadC3dFile(clean.string());
  ASSERT_TRUE(exported.ok()) << exported.message();
  EXPECT_EQ(exported->markers(), 90);
  size_t missing = 0;
  for (float v : exported->xyz) missing += std::isnan(v) ? 1 : 0;
  EXPECT_LT(missing, exported->xyz.size() / 1000);
  const fs::path raw = CreateTestDir() / "raw.trc";
  ASSERT_EQ(Efase({"export",
                   "--db",
                   db.string(),
                   "--take",
                   "s002_sad",
                   "--stage",
                   "raw",
                   "--out",
                   raw.string()})
                .exit_code,
            0);
  Result<devices::Take> original =
      devices::ReadC3dFile((Session() / "takes/s002_sad.c3d").string());
  ASSERT_TRUE(original.ok());
  const testing::CommandRun inspect = Efase({"inspect", raw.string(), "--json"});
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  EXPECT_EQ(json::parse(inspect.out)["frames"], original->frames());
  EXPECT_EQ(json::parse(inspect.out)["points"], 102);
  const fs::path csv = CreateTestDir() / "clean.csv";
  EXPECT_EQ(
      Efase({"export", "--db", db.string(), "--take", "s002_sad", "--out", csv.string()}).exit_code,
      0);
  EXPECT_TRUE(fs::file_size(csv) > 1000);

  // Pose: one row per frame, unit quaternions, translation where the truth's head is.
  const fs::path pose = CreateTestDir() / "pose.csv";
  ASSERT_EQ(
      Efase({"pose", "--db", db.string(), "--take", "s002_sad", "--out", pose.string()}).exit_code,
      0);
  Result<std::vector<devices::HeadPose>> poses = devices::ReadPoseCsv(pose.string());
  ASSERT_TRUE(poses.ok()) << poses.message();
  EXPECT_EQ(static_cast<int64_t>(poses->size()), original->frames());
  for (const devices::HeadPose& p : *poses) {
    EXPECT_NEAR(p.q[0] * p.q[0] + p.q[1] * p.q[1] + p.q[2] * p.q[2] + p.q[3] * p.q[3], 1.0, 1e-6);
  }

  // Errors name the input.
  ExpectOneErrorLine(
      Efase({"export", "--db", db.string(), "--take", "nope", "--out", csv.string()}), "nope");
  ExpectOneErrorLine(Efase({"export",
                            "--db",
                            db.string(),
                            "--take",
                            "s002_sad",
                            "--stage",
                            "cooked",
                            "--out",
                            csv.string()}),
                     "cooked");
  ExpectOneErrorLine(Efase({"pose", "--db", db.string(), "--take", "nope", "--out", csv.string()}),
                     "nope");
}

TEST(IngestCli, BadInputWritesNothing) {
  EFASE_SKIP_WITHOUT_SHARED_DATA();
  const fs::path dir = CreateTestDir();
  const fs::path db = dir / "bad.sqlite";
  // A session.json naming a file that is not there.
  json session = SessionJson();
  for (json& t : session["takes"]) {
    for (const char* key : {"c3d", "wav", "lab"}) {
      t[key] = (Session() / t[key].get<std::string>()).string();
    }
  }
  session["takes"][3]["c3d"] = (dir / "gone.c3d").string();
  std::ofstream(dir / "session.json") << session.dump();
  ExpectOneErrorLine(Efase({"ingest", "--db", db.string(), (dir / "session.json").string()}),
                     "gone.c3d");
  EXPECT_EQ(Takes(db).size(), 0u);
  // A file that fails to parse.
  std::ofstream(dir / "broken.c3d") << "this is not a C3D file at all, just text";
  ExpectOneErrorLine(Efase({"ingest", "--db", db.string(), (dir / "broken.c3d").string()}),
                     "broken.c3d");
  // A take without frames.
  Result<devices::Take> take = devices::ReadC3dFile((Session() / "takes/s001_happy.c3d").string());
  ASSERT_TRUE(take.ok());
  devices::Take empty = *take;
  empty.xyz.clear();
  ASSERT_TRUE(devices::WriteC3dFile((dir / "empty.c3d").string(), empty).ok());
  ExpectOneErrorLine(Efase({"ingest", "--db", db.string(), (dir / "empty.c3d").string()}),
                     "no frames");
  EXPECT_EQ(Takes(db).size(), 0u);
  // A take whose markers do not match the database's layout.
  ASSERT_EQ(Efase({"ingest",
                   "--db",
                   db.string(),
                   (Session() / "takes/s001_happy.c3d").string(),
                   "--emotion",
                   "happy"})
                .exit_code,
            0);
  devices::Take renamed = *take;
  renamed.layout.names[40] = "SOMETHING_ELSE";
  renamed.xyz[0] += 1;  // other content
  ASSERT_TRUE(devices::WriteC3dFile((dir / "renamed.c3d").string(), renamed).ok());
  const testing::CommandRun mismatch =
      Efase({"ingest", "--db", db.string(), (dir / "renamed.c3d").string()});
  ExpectOneErrorLine(mismatch, take->layout.names[40]);
  EXPECT_THAT(mismatch.err, HasSubstr("nothing was written"));
  EXPECT_EQ(Takes(db).size(), 1u);
  // A real file from another tool, with other markers.
  const fs::path trc = testing::SharedDataDir() / "trc";
  for (const auto& e : fs::directory_iterator(trc)) {
    if (e.path().extension() != ".trc") continue;
    const testing::CommandRun other = Efase({"ingest", "--db", db.string(), e.path().string()});
    EXPECT_EQ(other.exit_code, 2) << e.path();
    break;
  }
  EXPECT_EQ(Takes(db).size(), 1u);
  // Usage.
  ExpectOneErrorLine(Efase({"ingest",
                            "--db",
                            db.string(),
                            (Session() / "takes/s001_sad.c3d").string(),
                            "--emotion",
                            "bored"}),
                     "bored");
  ExpectOneErrorLine(Efase({"ingest",
                            "--db",
                            (dir / "nodir/x/y.sqlite").string(),
                            (Session() / "takes/s001_sad.c3d").string()}),
                     "y.sqlite");
}

TEST(IngestCli, FirstIngestChecksEveryTakeAgainstTheLayoutItChooses) {
  const fs::path dir = CreateTestDir();
  const fs::path db = dir / "first.sqlite";
  // The session's takes and one more whose marker 40 has another name: kept in the layout
  // (--max-missing 0.5), that take cannot be cleaned into it, so nothing is written.
  const fs::path takes = dir / "takes";
  fs::create_directories(takes);
  const json session = SessionJson();
  for (const json& t : session["takes"]) {
    fs::copy_file(Session() / t["c3d"].get<std::string>(),
                  takes / (t["id"].get<std::string>() + ".c3d"));
  }
  Result<devices::Take> take = devices::ReadC3dFile((Session() / "takes/s001_happy.c3d").string());
  ASSERT_TRUE(take.ok());
  const std::string lost = take->layout.names[40];
  take->layout.names[40] = "SOMETHING_ELSE";
  ASSERT_TRUE(devices::WriteC3dFile((takes / "z_renamed.c3d").string(), *take).ok());
  const testing::CommandRun run =
      Efase({"ingest", "--db", db.string(), takes.string(), "--max-missing", "0.5"});
  ExpectOneErrorLine(run, "z_renamed.c3d");
  EXPECT_THAT(run.err, HasSubstr(lost)) << run.err;
  EXPECT_THAT(run.err, HasSubstr("nothing was written")) << run.err;
  EXPECT_EQ(Takes(db).size(), 0u);
  Result<std::unique_ptr<store::Store>> store = store::Store::Open(db.string());
  ASSERT_TRUE(store.ok());
  Result<std::optional<devices::MarkerLayout>> layout = (*store)->Layout();
  ASSERT_TRUE(layout.ok());
  EXPECT_FALSE(layout->has_value());  // no layout chosen either
  // The same content twice in one ingest: the second is skipped.
  fs::remove(takes / "z_renamed.c3d");
  fs::copy_file(takes / "s001_sad.c3d", takes / "z_copy.c3d");
  const testing::CommandRun twice = Efase({"ingest", "--db", db.string(), takes.string()});
  EXPECT_EQ(twice.exit_code, 0) << twice.err;
  EXPECT_THAT(twice.out, HasSubstr("ingested 12 takes")) << twice.out;
  EXPECT_THAT(twice.err, HasSubstr("same content as take \"s001_sad\" in this ingest"))
      << twice.err;
}

TEST(IngestCli, TagsASingleFile) {
  const fs::path db = CreateTestDir() / "single.sqlite";
  const testing::CommandRun run = Efase({"ingest",
                                         "--db",
                                         db.string(),
                                         (Session() / "takes/s003_angry.c3d").string(),
                                         "--id",
                                         "take7",
                                         "--emotion",
                                         "angry",
                                         "--sentence",
                                         "s003",
                                         "--text",
                                         "Spoken in anger.",
                                         "--audio",
                                         (Session() / "takes/s003_angry.wav").string(),
                                         "--alignment",
                                         (Session() / "takes/s003_angry.lab").string(),
                                         "--actor",
                                         "A. Actor"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json takes = Takes(db);
  ASSERT_EQ(takes.size(), 1u);
  EXPECT_EQ(takes[0]["id"], "take7");
  EXPECT_EQ(takes[0]["emotion"], "angry");
  EXPECT_EQ(takes[0]["sentence"], "s003");
  EXPECT_EQ(takes[0]["text"], "Spoken in anger.");
  EXPECT_EQ(takes[0]["actor"], "A. Actor");
  EXPECT_EQ(takes[0]["attachments"], json({"audio", "alignment"}));
  // The stored audio is the file's bytes.
  Result<std::unique_ptr<store::Store>> store = store::Store::Open(db.string());
  ASSERT_TRUE(store.ok());
  Result<store::TakeRecord> r = (*store)->LoadTake("take7");
  ASSERT_TRUE(r.ok()) << r.message();
  std::string audio;
  for (const store::Attachment& a : r->attachments) {
    if (a.kind == store::AttachmentKind::kAudio) audio.assign(a.bytes.begin(), a.bytes.end());
  }
  EXPECT_EQ(audio, testing::Slurp(Session() / "takes/s003_angry.wav"));
  Result<std::vector<store::LogEntry>> log = (*store)->TakeLog("take7");
  ASSERT_TRUE(log.ok());
  ASSERT_GE(log->size(), 2u);
  EXPECT_EQ((*log)[0].step, "import");
  EXPECT_EQ((*log)[1].step, "clean");
}

TEST(IngestCli, SaysWhatItDidWithRepeatedMarkerNames) {
  // A take whose file labels two markers alike, as real C3D files often do.
  const fs::path dir = CreateTestDir();
  Result<devices::Take> take = devices::ReadC3dFile((Session() / "takes/s003_angry.c3d").string());
  ASSERT_TRUE(take.ok()) << take.message();
  std::vector<std::string>& names = take->layout.names;
  ASSERT_EQ(names[12], "BR1_L");  // brows: face markers the database keeps
  const std::string repeated = names[12];
  names[13] = repeated;
  const fs::path file = dir / "repeats.c3d";
  ASSERT_TRUE(devices::WriteC3dFile(file.string(), *take).ok());
  const std::string note =
      "marker name '" + repeated + "' repeats; marker 14 is '" + repeated + "_2'";
  const fs::path db = dir / "repeats.sqlite";
  const testing::CommandRun run =
      Efase({"ingest", "--db", db.string(), file.string(), "--id", "rep", "--json"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.err, HasSubstr(file.string() + ": note: " + note)) << run.err;
  const json report = json::parse(run.out);
  EXPECT_EQ(report["takes"][0]["notes"], json({note}));
  EXPECT_THAT(report["layout"].get<std::vector<std::string>>(),
              ::testing::Contains(repeated + "_2"));
  Result<std::unique_ptr<store::Store>> store = store::Store::Open(db.string());
  ASSERT_TRUE(store.ok());
  Result<std::vector<store::LogEntry>> log = (*store)->TakeLog("rep");
  ASSERT_TRUE(log.ok());
  ASSERT_GE(log->size(), 2u);
  EXPECT_EQ((*log)[1].step, "read");
  EXPECT_EQ((*log)[1].message, note);
  // Exported as TRC, the names stay unique; as C3D they are the stored ones.
  const testing::CommandRun trc = Efase({"convert", file.string(), (dir / "repeats.trc").string()});
  ASSERT_EQ(trc.exit_code, 0) << trc.err;
  EXPECT_THAT(trc.err, HasSubstr("repeats.trc: marker name '" + repeated + "' repeats"));
}

TEST(IngestCli, KilledIngestLeavesWholeTakes) {
  const fs::path db = CreateTestDir() / "killed.sqlite";
  const std::vector<std::string> args = {
      "ingest", "--db", db.string(), (Session() / "session.json").string()};
  for (int round = 0; round < 3; ++round) {
    // Kill after the (2 + 3·round)-th progress line, or as soon as the ingest has begun.
    Child child = Spawn(args);
    std::string line;
    int lines = 0;
    while (child.ReadLine(line)) {
      if (line.find("efase: ingest:") != std::string::npos && ++lines >= 2 + 3 * round) break;
    }
    child.Kill();
    Result<std::unique_ptr<store::Store>> store = store::Store::Open(db.string());
    ASSERT_TRUE(store.ok()) << store.message();
    Result<std::string> integrity = (*store)->IntegrityCheck();
    ASSERT_TRUE(integrity.ok());
    EXPECT_EQ(*integrity, "ok");
    Result<std::vector<store::TakeSummary>> takes = (*store)->ListTakes();
    ASSERT_TRUE(takes.ok());
    for (const store::TakeSummary& t : *takes) {
      Result<store::TakeRecord> r = (*store)->LoadTake(t.meta.id);
      ASSERT_TRUE(r.ok()) << r.message();
      EXPECT_EQ(r->frames(), t.frames);
      EXPECT_EQ(static_cast<int64_t>(r->poses.size()), t.frames);
      EXPECT_EQ(r->clean.size(), static_cast<size_t>(t.frames) * 90 * 3);
    }
  }
  // Finishing the ingest adds exactly the takes that were not committed.
  const testing::CommandRun rest = Efase(args);
  EXPECT_EQ(rest.exit_code, 0) << rest.err;
  EXPECT_EQ(Takes(db).size(), 12u);
}

std::unique_ptr<sim::StreamServer> StreamSessionTake() {
  Result<devices::Take> take =
      devices::ReadC3dFile((Session() / "takes/s001_neutral.c3d").string());
  EXPECT_TRUE(take.ok());
  EXPECT_TRUE(devices::ConvertToMillimetres(*take).ok());
  Result<std::unique_ptr<sim::StreamServer>> server = sim::StreamServer::Start({}, *take);
  EXPECT_TRUE(server.ok()) << server.message();
  return server.ok() ? std::move(*server) : nullptr;
}

TEST(IngestCli, RecordsFromALiveStream) {
  const fs::path db = CreateTestDir() / "live.sqlite";
  ASSERT_EQ(Efase({"ingest", "--db", db.string(), Session().string()}).exit_code, 0);
  std::unique_ptr<sim::StreamServer> server = StreamSessionTake();
  ASSERT_TRUE(server);
  const std::string source = "tcp://127.0.0.1:" + std::to_string(server->port());
  const testing::CommandRun run = Efase({"record",
                                         "--db",
                                         db.string(),
                                         "--source",
                                         source,
                                         "--id",
                                         "live1",
                                         "--emotion",
                                         "happy",
                                         "--sentence",
                                         "s001",
                                         "--text",
                                         "Live.",
                                         "--notes",
                                         "first live take",
                                         "--seconds",
                                         "1.5"});
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_THAT(run.out, HasSubstr("take live1 cleaned and added")) << run.out;
  const json takes = Takes(db);
  bool found = false;
  for (const json& t : takes) {
    if (t["id"] != "live1") continue;
    found = true;
    EXPECT_EQ(t["emotion"], "happy");
    EXPECT_EQ(t["state"], "clean");
    EXPECT_NEAR(t["frames"].get<double>(), 180, 25);
  }
  EXPECT_TRUE(found);
  const testing::CommandRun recordings = Efase({"recordings", "--db", db.string(), "--json"});
  ASSERT_EQ(recordings.exit_code, 0);
  const json list = json::parse(recordings.out);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["state"], "ingested");
  // A second take with the same id is refused before recording.
  ExpectOneErrorLine(
      Efase(
          {"record", "--db", db.string(), "--source", source, "--id", "live1", "--seconds", "0.2"}),
      "live1");
}

TEST(IngestCli, KilledRecordingKeepsItsFrames) {
  const fs::path db = CreateTestDir() / "crash.sqlite";
  ASSERT_EQ(Efase({"ingest", "--db", db.string(), Session().string()}).exit_code, 0);
  std::unique_ptr<sim::StreamServer> server = StreamSessionTake();
  ASSERT_TRUE(server);
  Child child = Spawn({"record",
                       "--db",
                       db.string(),
                       "--source",
                       "tcp://127.0.0.1:" + std::to_string(server->port()),
                       "--id",
                       "crashed",
                       "--seconds",
                       "30"});
  std::string line;
  ASSERT_TRUE(child.ReadLine(line));  // "recording crashed ..."
  EXPECT_THAT(line, HasSubstr("recording crashed")) << line;
  const auto started = std::chrono::steady_clock::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  child.Kill();
  const double recorded =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const testing::CommandRun recordings = Efase({"recordings", "--db", db.string(), "--json"});
  ASSERT_EQ(recordings.exit_code, 0) << recordings.err;
  const json list = json::parse(recordings.out);
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["state"], "recording");
  // At most the last second is lost.
  EXPECT_GE(list[0]["frames"].get<double>(), (recorded - 1.0) * 120) << list.dump();
  EXPECT_LE(list[0]["frames"].get<double>(), (recorded + 0.2) * 120) << list.dump();
  const testing::CommandRun ingest = Efase(
      {"recordings", "--db", db.string(), "--ingest", std::to_string(list[0]["id"].get<int>())});
  ASSERT_EQ(ingest.exit_code, 0) << ingest.err;
  bool found = false;
  for (const json& t : Takes(db)) found = found || t["id"] == "crashed";
  EXPECT_TRUE(found);
  ExpectOneErrorLine(Efase({"recordings",
                            "--db",
                            db.string(),
                            "--ingest",
                            std::to_string(list[0]["id"].get<int>())}),
                     "already ingested");
}

TEST(IngestCli, WatchesAFolderAndDoesNotIngestTwice) {
  const fs::path dir = CreateTestDir() / "vicon";
  fs::create_directories(dir);
  const fs::path db = CreateTestDir() / "watch.db";
  for (const char* t : {"s001_neutral", "s002_happy"}) {
    for (const char* ext : {".c3d", ".wav", ".lab"}) {
      fs::copy_file(Session() / "takes" / (std::string(t) + ext), dir / (std::string(t) + ext));
    }
  }
  std::ofstream(dir / "s002_happy.tags.json") << R"({"sentence": "s002", "emotion": "happy"})";
  std::ofstream(dir / "cut.c3d") << "not a c3d file";
  const std::vector<std::string> args = {"ingest",
                                         "--db",
                                         db.string(),
                                         "--watch",
                                         dir.string(),
                                         "--settle",
                                         "0.2",
                                         "--seconds",
                                         "2",
                                         "--json"};
  const testing::CommandRun first = Efase(args);
  EXPECT_EQ(first.exit_code, 2) << "a take failed: " << first.err;
  const json report = json::parse(first.out);
  EXPECT_EQ(report["ingested"], 2);
  EXPECT_EQ(report["failed"], 1);
  ASSERT_EQ(report["files"].size(), 3u);
  for (const json& f : report["files"]) {
    if (f["id"] == "cut") {
      EXPECT_EQ(f["result"], "failed");
      EXPECT_THAT(f["message"].get<std::string>(), HasSubstr("cut.c3d")) << f;
    } else {
      EXPECT_EQ(f["result"], "ingested") << f;
      EXPECT_EQ(f["companions"].size(), f["id"] == "s002_happy" ? 3u : 2u) << f;
    }
  }
  EXPECT_THAT(first.err, HasSubstr("cut.c3d: failed, left in place")) << first.err;
  EXPECT_THAT(first.err, HasSubstr("2 takes ingested")) << first.err;
  EXPECT_TRUE(fs::exists(dir / "cut.c3d"));
  const json takes = Takes(db);
  ASSERT_EQ(takes.size(), 2u);

  const testing::CommandRun again = Efase(args);
  EXPECT_EQ(again.exit_code, 0) << again.err;
  const json second = json::parse(again.out);
  EXPECT_EQ(second["ingested"], 0);
  EXPECT_EQ(second["done_before"], 3);
  EXPECT_EQ(second["failed_before"], 1);
  EXPECT_EQ(Takes(db).size(), 2u);

  // efase devices lists the folder, no longer watched, and what came of its files.
  const testing::CommandRun devices = Efase({"devices", "--db", db.string(), "--json"});
  ASSERT_EQ(devices.exit_code, 0) << devices.err;
  const json listed = json::parse(devices.out);
  ASSERT_EQ(listed["watch_folders"].size(), 1u);
  const json& folder = listed["watch_folders"][0];
  EXPECT_EQ(folder["folder"], fs::absolute(dir).lexically_normal().string());
  EXPECT_EQ(folder["state"], "stopped");
  EXPECT_EQ(folder["files"]["ingested"], 2);
  EXPECT_EQ(folder["files"]["failed"], 1);
  EXPECT_TRUE(listed["cameras"].is_array());

  ExpectOneErrorLine(Efase({"ingest", "--db", db.string(), "--watch", dir.string(), "x.c3d"}),
                     "--watch");
  ExpectOneErrorLine(Efase({"ingest", "--db", db.string(), "--watch", (dir / "nope").string()}),
                     "nope");
}

}  // namespace
}  // namespace efase
