#include "tests/app/synth_cli_support.h"

#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include "tests/app/cli_support.h"
#include "tests/support/sim_session.h"
#include "tests/support/test_support.h"

namespace efase::testing {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A folder of this test process for the shared databases (each test's own files go in
// testing::CreateTestDir()).
fs::path SharedDir() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() /
                       ("efase_test_" + std::to_string(::getpid()) + "_SynthCli.shared");
    fs::remove_all(d);
    fs::create_directories(d);
    testing::RemoveWhenAllPassed(d);
    return d;
  }();
  return dir;
}

}  // namespace

void WriteFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  EXPECT_TRUE(out.good()) << path;
}

fs::path SynthSessionDir() { return CachedSession(6, 17); }

const json& SynthSessionFile() {
  static const json session = [] {
    std::ifstream in(SynthSessionDir() / "session.json");
    EXPECT_TRUE(in.good());
    return in ? json::parse(in) : json::object();
  }();
  return session;
}

const json& SynthSessionTake(const std::string& id) {
  for (const json& t : SynthSessionFile()["takes"]) {
    if (t["id"] == id) return t;
  }
  ADD_FAILURE() << "no take " << id << " in the session";
  static const json none = json::object();
  return none;
}

// The takes of one sentence, in session order.
std::vector<std::string> TakesOf(const std::string& sentence) {
  std::vector<std::string> ids;
  for (const json& t : SynthSessionFile()["takes"]) {
    if (t["sentence"] == sentence) ids.push_back(t["id"].get<std::string>());
  }
  return ids;
}

std::string Joined(const std::vector<std::string>& ids) {
  std::string s;
  for (const std::string& id : ids) s += (s.empty() ? "" : ",") + id;
  return s;
}

// The database of all 24 takes, ingested and rebuilt once per test process; the tests only
// read it (synth and eval do not write to it).
const fs::path& SynthDatabase() {
  static const fs::path db = [] {
    const fs::path path = SharedDir() / "all.sqlite";
    const auto ingest =
        Efase({"ingest", "--db", path.string(), (SynthSessionDir() / "session.json").string()});
    EXPECT_EQ(ingest.exit_code, 0) << ingest.err;
    const auto rebuild = Efase({"db", "rebuild", "--db", path.string()});
    EXPECT_EQ(rebuild.exit_code, 0) << rebuild.err;
    return path;
  }();
  return db;
}

// A database of the first five sentences (ingested from a copy of session.json without s006,
// its paths made absolute), rebuilt; once per process.
const fs::path& FiveSentenceDatabase() {
  static const fs::path db = [] {
    const std::string left_out = "s006";
    json session = SynthSessionFile();
    json kept = json::array();
    const fs::path dir = SynthSessionDir();
    for (json t : session["takes"]) {
      if (t["sentence"] == left_out) continue;
      for (const char* key : {"c3d", "lab", "wav"}) {
        if (t.contains(key)) t[key] = (dir / t[key].get<std::string>()).string();
      }
      for (const char* key : {"c3d", "lab", "pose"}) {
        if (t["truth"].contains(key)) {
          t["truth"][key] = (dir / t["truth"][key].get<std::string>()).string();
        }
      }
      kept.push_back(std::move(t));
    }
    session["takes"] = std::move(kept);
    const fs::path json_path = SharedDir() / ("without_" + left_out + ".json");
    WriteFile(json_path, session.dump());
    const fs::path path = SharedDir() / ("without_" + left_out + ".sqlite");
    const auto ingest = Efase({"ingest", "--db", path.string(), json_path.string()});
    EXPECT_EQ(ingest.exit_code, 0) << ingest.err;
    const auto rebuild = Efase({"db", "rebuild", "--db", path.string()});
    EXPECT_EQ(rebuild.exit_code, 0) << rebuild.err;
    return path;
  }();
  return db;
}

}  // namespace efase::testing
