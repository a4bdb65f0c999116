// A stage server hears of what other processes write to its database — the command line here,
// another stage or machine in a studio — and tells its pages within a second, on both engines.

#include "preview/change_feed.h"

#include <chrono>
#include <iostream>
#include <string>

#include <gtest/gtest.h>

#include "tests/app/cli_support.h"
#include "tests/preview/preview_fixture.h"
#include "tests/support/engines.h"
#include "tests/support/test_support.h"

namespace efase::preview {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

class ChangeFeedPages : public store::OnEachEngine {};
EFASE_ON_EACH_ENGINE(ChangeFeedPages);

// Runs efase `args` while `reader` listens, and returns the event it got, checking that it came
// within a second of the command's end and names another process.
json HeardAfter(EventReader& reader, const std::vector<std::string>& args) {
  const testing::CommandRun run = testing::Efase(args);
  EXPECT_EQ(run.exit_code, 0) << args[0] << " " << args[1] << ": " << run.err;
  const Clock::time_point done = Clock::now();
  const json data = reader.Data();
  if (!data.is_object()) {
    ADD_FAILURE() << "no event after efase " << args[0] << " " << args[1];
    return json::object();
  }
  const double late_s = std::chrono::duration<double>(reader.arrived() - done).count();
  std::cout << "efase " << args[0] << " " << args[1] << ": the page heard " << late_s * 1000
            << " ms after it ended\n";
  EXPECT_LT(late_s, 1.0) << args[0];
  EXPECT_NE(data.value("from", ""), "") << data.dump();
  EXPECT_NE(data.value("from", ""), store::Store::Origin()) << data.dump();
  return data;
}

TEST_P(ChangeFeedPages, TakesRevisionsNodesAndRebuildsFromAnotherProcess) {
  const auto dir = testing::CreateTestDir();
  std::string db = CopyOfDatabase(dir);
  if (OnPostgres()) db = CopyDatabase(db);
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  const int port = server->port();
  const std::string take = "s001_happy";

  {
    const std::string file = (dir / "revised.json").string();
    ASSERT_EQ(
        testing::Efase(
            {"align", "export", "--db", db, "--take", take, "--out", file, "--format", "json"})
            .exit_code,
        0);
    EventReader reader(port, "alignment");
    const json a = HeardAfter(reader, {"align", "import", "--db", db, "--take", take, file});
    EXPECT_EQ(a["take"], take);
    EXPECT_EQ(a["revision"], 2);
  }
  {
    EventReader reader(port, "model");
    const json m = HeardAfter(reader, {"db", "rebuild", "--db", db});
    EXPECT_GT(m.value("nodes", 0), 0) << m.dump();
  }
  {
    const json nodes = testing::RunJson({"db", "nodes", "--db", db, "--phoneme", "ay", "--json"});
    ASSERT_TRUE(nodes.is_array() && !nodes.empty()) << nodes.dump();
    const int64_t node = nodes[0]["id"];
    EventReader reader(port, "nodes");
    const json n =
        HeardAfter(reader, {"db", "delete-node", "--db", db, "--node", std::to_string(node)});
    EXPECT_EQ(n["kind"], "delete");
    EXPECT_EQ(n["node"], node);
    EXPECT_EQ(n["phone"], "ay");
  }
  {
    // As TRC: other bytes than the take's C3D, so not the same content.
    const std::string file = (dir / "extra_take.trc").string();
    ASSERT_EQ(
        testing::Efase({"export", "--db", db, "--take", take, "--stage", "raw", "--out", file})
            .exit_code,
        0);
    EventReader reader(port, "takes");
    const json t = HeardAfter(reader,
                              {"ingest",
                               "--db",
                               db,
                               file,
                               "--emotion",
                               "happy",
                               "--sentence",
                               "s001",
                               "--text",
                               "An extra take."});
    EXPECT_EQ(t["take"], "extra_take");
    EXPECT_EQ(t["state"], "in_database");
  }
}

TEST(ChangeFeed, EventsForEachKindOfChange) {
  store::StoreChange c;
  c.origin = "stage-b process 7";
  c.kind = store::ChangeKind::kAlignment;
  c.subject = "s001_happy";
  c.detail = R"({"revision": 4, "author": "ana", "description": "fixed /ay/"})";
  auto [name, data] = ChangeEvent(c);
  EXPECT_EQ(name, "alignment");
  EXPECT_EQ(data,
            json({{"take", "s001_happy"},
                  {"revision", 4},
                  {"author", "ana"},
                  {"description", "fixed /ay/"},
                  {"from", "stage-b process 7"}}));
  c.kind = store::ChangeKind::kTakeDeleted;
  c.detail = "{}";
  std::tie(name, data) = ChangeEvent(c);
  EXPECT_EQ(name, "takes");
  EXPECT_EQ(data["state"], "deleted");
  c.kind = store::ChangeKind::kModel;
  c.subject = "";
  c.detail = "not json";
  std::tie(name, data) = ChangeEvent(c);
  EXPECT_EQ(name, "model");
  EXPECT_EQ(data, json({{"from", "stage-b process 7"}}));
}

}  // namespace
}  // namespace efase::preview
