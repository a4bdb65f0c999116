// The animator's API on a real server over loopback: phoneme-Isomaps as JSON and pictures,
// picking, node clips, deleting, restoring and drawing nodes (with the rebuild and event that
// follow), synthesis from a take and from an earlier result, recommendations, constraints and
// export.

#include "preview/animator_routes.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "align/audio.h"
#include "align/phone_set.h"
#include "devices/trc.h"
#include "sim/session.h"

#include "pipeline/importer.h"
#include "store/store.h"
#include "tests/preview/preview_fixture.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"

namespace efase::preview {
namespace {

using nlohmann::json;

// The phone whose map has the most points.
std::string BiggestMap(httplib::Client& c) {
  const json maps = Json(c.Get("/api/db/maps"));
  EXPECT_FALSE(maps.empty());
  std::string phone;
  int64_t most = 0;
  for (const json& m : maps) {
    if (m["points"].get<int64_t>() > most) {
      most = m["points"];
      phone = m["phone"];
    }
  }
  return phone;
}

std::vector<float> Floats(const std::string& body) {
  std::vector<float> v(body.size() / sizeof(float));
  std::memcpy(v.data(), body.data(), v.size() * sizeof(float));
  return v;
}

// The node of `map` with this id, or null.
const json* NodeOf(const json& map, int64_t id) {
  for (const json& n : map["nodes"]) {
    if (n["id"] == id) return &n;
  }
  return nullptr;
}

TEST(MapRoutes, MapMatchesTheStore) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const std::string phone = BiggestMap(c);
  const json map = Json(c.Get("/api/db/maps/" + phone));
  auto store = store::Store::Open(RebuiltDatabase());
  ASSERT_TRUE(store.ok());
  const auto stored = store.value()->LoadMap(phone, false);
  ASSERT_TRUE(stored.ok() && stored->has_value());
  const store::PhonemeMap& m = **stored;
  EXPECT_EQ(map["phone"], phone);
  EXPECT_EQ(map["version"], m.version);
  ASSERT_EQ(map["points"], m.points());
  ASSERT_EQ(map["x"].size(), static_cast<size_t>(m.points()));
  EXPECT_DOUBLE_EQ(map["view"]["x0"].get<double>(), m.view.x0);
  const double extent = m.view.x1 - m.view.x0;
  for (int64_t i = 0; i < m.points(); ++i) {
    EXPECT_NEAR(map["x"][i].get<double>(), m.coordinates(i, 0), extent * 1e-4) << i;
    EXPECT_NEAR(map["y"][i].get<double>(), m.coordinates(i, 1), extent * 1e-4) << i;
    const json& node = map["nodes"][map["node"][i].get<size_t>()];
    EXPECT_EQ(node["id"], m.nodes[i]);
    EXPECT_EQ(node["phoneme"], phone);
    const int64_t frame = map["frame"][i];
    EXPECT_GE(frame, 0);
    EXPECT_LT(frame, node["frames"].get<int64_t>());
    EXPECT_EQ(frame + node["first_frame"].get<int64_t>(), m.frames[i]);
    const int64_t first = node["first_point"];
    EXPECT_TRUE(i >= first && i < first + node["point_count"].get<int64_t>()) << i;
  }
  auto png = c.Get("/api/db/maps/" + phone + "/image.png?width=300");
  ASSERT_TRUE(png && png->status == 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  ASSERT_GT(png->body.size(), 24u);
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
  const auto be32 = [&](size_t at) {
    const auto* b = reinterpret_cast<const unsigned char*>(png->body.data() + at);
    return (b[0] << 24) | (b[1] << 16) | (b[2] << 8) | b[3];
  };
  EXPECT_EQ(be32(16), 300);  // IHDR width
  EXPECT_EQ(be32(20), std::lround(300.0 * m.view.height / m.view.width));

  ExpectError(c.Get("/api/db/maps/" + phone + "/image.png?width=20"), 400, "64 to 2048");
  ExpectError(c.Get("/api/db/maps/" + phone + "/image.png?width=x"), 400, "width");
  // /pau/ is the pause nodes' map, made on demand; drawing on it is refused.
  const json pauses = Json(c.Get("/api/db/maps/pau"));
  EXPECT_EQ(pauses["phone"], "pau");
  EXPECT_GT(pauses["points"].get<int64_t>(), 0);
  ExpectError(
      PostJson(c, "/api/db/maps/pau/draw", {{"trajectory", {{0, 0}}}}), 400, "spoken phone");
  ExpectError(c.Get("/api/db/maps/qq"), 400, "qq");
  std::string unmapped;
  const json maps = Json(c.Get("/api/db/maps"));
  for (const std::string& p : align::FestivalPhones()) {
    if (p != "pau" &&
        std::none_of(maps.begin(), maps.end(), [&](const json& m) { return m["phone"] == p; })) {
      unmapped = p;
    }
  }
  ASSERT_FALSE(unmapped.empty());
  ExpectError(c.Get("/api/db/maps/" + unmapped), 404, "no phoneme-Isomap");
}

TEST(MapRoutes, PickGivesTheFramesOfTheMap) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const std::string phone = BiggestMap(c);
  const json map = Json(c.Get("/api/db/maps/" + phone));
  // At a point of the map: exactly that frame of its node.
  for (size_t i : {size_t{0}, map["x"].size() / 2}) {
    const double x = map["x"][i], y = map["y"][i];
    auto r =
        c.Get("/api/db/maps/" + phone + "/pick?x=" + std::to_string(x) + "&y=" + std::to_string(y));
    ASSERT_TRUE(r && r->status == 200) << (r ? r->body : "no answer");
    const std::vector<float> picked = Floats(r->body);
    const json& node = map["nodes"][map["node"][i].get<size_t>()];
    auto clip = c.Get("/api/db/nodes/" + std::to_string(node["id"].get<int64_t>()) + "/frames");
    ASSERT_TRUE(clip && clip->status == 200);
    const int markers = std::stoi(clip->get_header_value("X-Efase-Markers"));
    EXPECT_EQ(std::stoi(r->get_header_value("X-Efase-Markers")), markers);
    EXPECT_EQ(std::stoll(clip->get_header_value("X-Efase-Frames")), node["frames"]);
    const std::vector<float> frames = Floats(clip->body);
    ASSERT_EQ(picked.size(), static_cast<size_t>(markers) * 3);
    // The map's coordinates are rounded in the JSON: the picked frame is that point's, or a
    // blend that lies within the node's neighbourhood; the vertex nearest is named first.
    const std::string nodes = r->get_header_value("X-Efase-Nodes");
    std::vector<int64_t> ids;
    std::stringstream list(nodes);
    for (std::string id; std::getline(list, id, ',');) ids.push_back(std::stoll(id));
    EXPECT_NE(std::find(ids.begin(), ids.end(), node["id"].get<int64_t>()), ids.end()) << nodes;
    const int64_t f = map["frame"][i];
    double worst = 0;
    for (int k = 0; k < 3 * markers; ++k) {
      worst = std::max(worst, std::abs(double(picked[k]) - frames[f * 3 * markers + k]));
    }
    EXPECT_LT(worst, 1.5) << "mm from the point's own frame";
  }
  // Far outside: snapped onto the map.
  auto far = c.Get("/api/db/maps/" + phone + "/pick?x=1e6&y=-1e6");
  ASSERT_TRUE(far && far->status == 200);
  EXPECT_EQ(far->get_header_value("X-Efase-Snapped"), "1");
  ExpectError(c.Get("/api/db/maps/" + phone + "/pick?x=1"), 400, "y");
  ExpectError(c.Get("/api/db/maps/" + phone + "/pick?x=nan&y=0"), 400, "finite");
}

TEST(MapRoutes, NodeClipAndSpeech) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const json map = Json(c.Get("/api/db/maps/" + BiggestMap(c)));
  const json& node = map["nodes"][0];
  const std::string url = "/api/db/nodes/" + std::to_string(node["id"].get<int64_t>());
  EXPECT_EQ(Json(c.Get(url)), [&] {
    json n = node;
    n.erase("first_point");
    n.erase("point_count");
    return n;
  }());
  auto wav = c.Get(url + "/audio");
  ASSERT_TRUE(wav && wav->status == 200);
  auto audio = align::ReadWavBytes(std::vector<uint8_t>(wav->body.begin(), wav->body.end()));
  ASSERT_TRUE(audio.ok()) << audio.message();
  const double seconds = audio->samples.size() / double(audio->channels * audio->rate_hz);
  EXPECT_NEAR(seconds, node["end"].get<double>() - node["start"].get<double>(), 1e-3);
  ExpectError(c.Get("/api/db/nodes/999999999"), 404, "no such node");
  ExpectError(c.Get("/api/db/nodes/999999999999999999999/frames"), 404, "no such node");
}

TEST(MapRoutes, DeleteRestoreAndDraw) {
  const std::string db = CopyOfDatabase(pipeline::TestDir());
  auto server = StartOn(db);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  c.set_read_timeout(60, 0);
  const std::string phone = BiggestMap(c);
  const json before = Json(c.Get("/api/db/maps/" + phone));
  const int64_t id = before["nodes"][1]["id"];
  const std::string url = "/api/db/nodes/" + std::to_string(id);
  {
    EventReader event(server->port(), "nodes");
    const json deleted = Json(PostJson(c, url + "/delete", {{"author", "ana"}, {"note", "lips"}}));
    ASSERT_TRUE(deleted.contains("edit")) << deleted.dump();
    EXPECT_EQ(deleted["kind"], "delete");
    EXPECT_EQ(deleted["edit"]["node"], id);
    EXPECT_GT(deleted["edit"]["id"].get<int64_t>(), 0);
    const json data = event.Data();
    ASSERT_TRUE(data.is_object()) << data.dump();
    EXPECT_EQ(data["node"], id);
  }
  ExpectError(PostJson(c, url + "/delete", {{"author", "ana"}}), 409, "deleted already");
  ASSERT_TRUE(JobsFinish(c, 60));
  const json after = Json(c.Get("/api/db/maps/" + phone));
  EXPECT_GT(after["version"].get<int64_t>(), before["version"].get<int64_t>());
  EXPECT_EQ(NodeOf(after, id), nullptr) << "the deleted node is gone from the map";
  EXPECT_EQ(after["points"].get<int64_t>(),
            before["points"].get<int64_t>() - before["nodes"][1]["point_count"].get<int64_t>());
  // ... and from synthesis: not a candidate, and refused as a constraint.
  const json r = Json(PostJson(c, "/api/synth", {{"take", before["nodes"][1]["take"]}}));
  ASSERT_TRUE(r.contains("path")) << r.dump();
  const int index = [&] {
    for (const json& p : r["path"]) {
      if (p["phone"] == phone) return p["index"].get<int>();
    }
    return -1;
  }();
  ASSERT_GE(index, 0);
  const json rec =
      Json(PostJson(c,
                    "/api/synth/" + std::to_string(r["id"].get<int64_t>()) + "/recommend",
                    {{"index", index}}));
  ASSERT_TRUE(rec.contains("nodes")) << rec.dump();
  EXPECT_FALSE(rec["nodes"].empty()) << "the utterance has other candidates";
  for (const json& n : rec["nodes"]) EXPECT_NE(n["node"], id);
  ExpectError(PostJson(c,
                       "/api/synth",
                       {{"from", r["id"]},
                        {"constraints", std::to_string(index) + " " + std::to_string(id)}}),
              400,
              "deleted");
  // Undo.
  const json restored = Json(PostJson(c, url + "/restore", {{"author", "ana"}}));
  EXPECT_EQ(restored["kind"], "restore");
  ASSERT_TRUE(JobsFinish(c, 60));
  EXPECT_NE(NodeOf(Json(c.Get("/api/db/maps/" + phone)), id), nullptr);
  ExpectError(PostJson(c, url + "/restore", {{"author", "ana"}}), 409, "not deleted");
  ExpectError(PostJson(c, url + "/delete", json::object()), 400, "author");
  ExpectError(PostJson(c, url + "/delete", {{"author", "a\nb"}}), 400, "one line");
  ExpectError(PostJson(c, "/api/db/nodes/99999999/delete", {{"author", "ana"}}), 404, "no such");

  // Drawing: a line between two points of the map, 0.1 s.
  const json line = {{before["x"][0], before["y"][0]}, {before["x"][5], before["y"][5]}};
  const json drawn = Json(PostJson(c,
                                   "/api/db/maps/" + phone + "/draw",
                                   {{"trajectory", line},
                                    {"duration_s", 0.1},
                                    {"emotion", "sad"},
                                    {"prev_phone", "m"},
                                    {"next_phone", "pau"},
                                    {"author", "ana"}}));
  ASSERT_TRUE(drawn.contains("node")) << drawn.dump();
  const int64_t node = drawn["node"]["id"];
  EXPECT_EQ(drawn["node"]["origin"], "drawn");
  EXPECT_EQ(drawn["node"]["emotion"], "sad");
  EXPECT_EQ(drawn["node"]["prev_phoneme"], "m");
  EXPECT_EQ(drawn["node"]["frames"], 12);
  ASSERT_TRUE(JobsFinish(c, 60));
  const json with_drawn = Json(c.Get("/api/db/maps/" + phone));
  const json* on_map = NodeOf(with_drawn, node);
  ASSERT_NE(on_map, nullptr) << "the drawn node is on the map after the rebuild";
  EXPECT_EQ((*on_map)["origin"], "drawn");
  auto clip = c.Get("/api/db/nodes/" + std::to_string(node) + "/frames");
  ASSERT_TRUE(clip && clip->status == 200);
  EXPECT_EQ(clip->get_header_value("X-Efase-Frames"), "12");
  ExpectError(c.Get("/api/db/nodes/" + std::to_string(node) + "/audio"), 404, "drawn");
  const std::string draw = "/api/db/maps/" + phone + "/draw";
  const json base = {
      {"trajectory", line}, {"duration_s", 0.1}, {"emotion", "sad"}, {"author", "a"}};
  auto with = [&](const char* key, json value) {
    json b = base;
    b[key] = std::move(value);
    return b;
  };
  ExpectError(PostJson(c, draw, with("trajectory", json::array())), 400, "trajectory");
  ExpectError(PostJson(c, draw, with("trajectory", {{1, "x"}})), 400, "two finite numbers");
  ExpectError(PostJson(c, draw, with("duration_s", 0.001)), 400, "shorter than one frame");
  ExpectError(PostJson(c, draw, with("duration_s", 60)), 400, "at most 10 s");
  ExpectError(PostJson(c, draw, with("emotion", "bored")), 400, "emotion");
  ExpectError(PostJson(c, draw, with("prev_phone", "qq")), 400, "qq");
  const json edits = Json(c.Get("/api/db/edits"));
  ASSERT_EQ(edits.size(), 3u);
  EXPECT_EQ(edits[0]["kind"], "delete");
  EXPECT_EQ(edits[1]["kind"], "restore");
  EXPECT_EQ(edits[2]["kind"], "draw");
}

TEST(SynthRoutes, RecommendationsConstrainAndExport) {
  auto server = StartOn(RebuiltDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const json takes = Json(c.Get("/api/takes"));
  const std::string take = takes[0]["id"];
  const json first = Json(PostJson(c, "/api/synth", {{"take", take}}));
  EXPECT_EQ(first["text"], takes[0]["text"]);
  ASSERT_TRUE(first["audio_url"].is_string());
  for (const json& p : first["path"]) EXPECT_EQ(p["target_emotion"], takes[0]["emotion"]);
  // Again from it with two emotions: the same phones and speech.
  const double end = first["path"].back()["end"];
  const std::string emotions =
      std::to_string(end / 2) + " happy\n" + std::to_string(end + 1) + " angry\n";
  const json second =
      Json(PostJson(c, "/api/synth", {{"from", first["id"]}, {"emotions", emotions}}));
  EXPECT_EQ(second["from"], first["id"]);
  ASSERT_EQ(second["path"].size(), first["path"].size());
  for (size_t i = 0; i < first["path"].size(); ++i) {
    EXPECT_EQ(second["path"][i]["phone"], first["path"][i]["phone"]);
    const double middle =
        (second["path"][i]["start"].get<double>() + second["path"][i]["end"].get<double>()) / 2;
    EXPECT_EQ(second["path"][i]["target_emotion"], middle < end / 2 ? "happy" : "angry");
  }
  EXPECT_EQ(second["audio_url"], first["audio_url"]) << "one speech, one URL";
  auto speech = c.Get(second["audio_url"].get<std::string>());
  ASSERT_TRUE(speech && speech->status == 200);
  EXPECT_EQ(speech->body.substr(0, 4), "RIFF");

  // With ?frames=1: the report and the frames in one answer, as /frames sends them.
  auto both = c.Post("/api/synth?frames=1",
                     json{{"from", first["id"]}, {"emotions", emotions}}.dump(),
                     "application/json");
  ASSERT_TRUE(both && both->status == 200);
  ASSERT_GE(both->body.size(), 4u);
  const auto* b = reinterpret_cast<const unsigned char*>(both->body.data());
  const size_t length = b[0] | (b[1] << 8) | (b[2] << 16) | (size_t{b[3]} << 24);
  ASSERT_EQ(length % 4, 0u);
  ASSERT_LE(4 + length, both->body.size());
  const json report = json::parse(both->body.substr(4, length));
  EXPECT_EQ(report["path"], second["path"]);
  auto separate = c.Get(report["frames_url"].get<std::string>());
  ASSERT_TRUE(separate && separate->status == 200);
  EXPECT_EQ(both->body.substr(4 + length), separate->body);
  EXPECT_EQ(both->get_header_value("X-Efase-Frames"), std::to_string(report["frames"].get<int>()));
  EXPECT_THAT(both->get_header_value("Server-Timing"), HasSubstr("synth;dur="));

  // The recommendations of a spoken phone: cheapest first, the chosen one at the best cost,
  // those of its own phone placed on its map.
  int index = -1;
  for (const json& p : second["path"]) {
    if (!p["node"].is_null() && p["node_phone"] == p["phone"]) index = p["index"];
  }
  ASSERT_GE(index, 0);
  const std::string id = std::to_string(second["id"].get<int64_t>());
  const json rec = Json(
      PostJson(c, "/api/synth/" + id + "/recommend", {{"index", index}, {"relative_time", 0.3}}));
  ASSERT_GE(rec["nodes"].size(), 2u);
  EXPECT_NEAR(rec["nodes"][0]["cost"].get<double>(), rec["best_cost"].get<double>(), 1e-6);
  EXPECT_NEAR(rec["best_cost"].get<double>(), second["cost"]["total"].get<double>(), 1e-4);
  const json map = Json(c.Get("/api/db/maps/" + rec["phone"].get<std::string>()));
  int chosen = 0, placed = 0;
  for (size_t k = 0; k < rec["nodes"].size(); ++k) {
    const json& n = rec["nodes"][k];
    if (k > 0) {
      EXPECT_GE(n["cost"].get<double>(), rec["nodes"][k - 1]["cost"].get<double>());
    }
    chosen += n["chosen"].get<bool>();
    if (n["phone"] == rec["phone"] && n["x"].is_number()) {
      ++placed;
      const json* node = NodeOf(map, n["node"]);
      ASSERT_NE(node, nullptr);
      EXPECT_LT(n["time_correct_frame"].get<int64_t>(), (*node)["frames"].get<int64_t>());
    }
  }
  EXPECT_EQ(chosen, 1);
  EXPECT_GT(placed, 0);
  // Constraining the utterance to the second cheapest: the result holds it, at its cost.
  const json& pick = rec["nodes"][1];
  const json third =
      Json(PostJson(c,
                    "/api/synth",
                    {{"from", second["id"]},
                     {"emotions", emotions},
                     {"constraints",
                      std::to_string(index) + " " + std::to_string(pick["node"].get<int64_t>())}}));
  EXPECT_EQ(third["path"][index]["node"], pick["node"]);
  EXPECT_TRUE(third["path"][index]["constrained"].get<bool>());
  EXPECT_NEAR(third["cost"]["total"].get<double>(), pick["cost"].get<double>(), 1e-4);
  EXPECT_EQ(third["timings"]["matrices_computed"], 0) << "no matrix computed again";

  // Export.
  auto trc =
      c.Get("/api/synth/" + std::to_string(third["id"].get<int64_t>()) + "/export?format=trc");
  ASSERT_TRUE(trc && trc->status == 200);
  EXPECT_THAT(trc->get_header_value("Content-Disposition"), HasSubstr(".trc"));
  std::istringstream trc_text(trc->body);
  auto read = devices::ReadTrc(trc_text, "synthesis.trc");
  ASSERT_TRUE(read.ok()) << read.message();
  EXPECT_EQ(read->frames(), third["frames"].get<int64_t>());
  auto c3d = c.Get("/api/synth/" + id + "/export?format=c3d");
  ASSERT_TRUE(c3d && c3d->status == 200);
  EXPECT_GT(c3d->body.size(), 512u);
  ExpectError(c.Get("/api/synth/" + id + "/export?format=fbx"), 400, "c3d, trc or csv");
  ExpectError(c.Get("/api/synth/424242/export"), 404, "no such result");
  ExpectError(PostJson(c, "/api/synth/" + id + "/recommend", {{"index", 0}}), 400, "pause");
  ExpectError(PostJson(c, "/api/synth/" + id + "/recommend", json::object()), 400, "index");
  ExpectError(
      PostJson(c, "/api/synth/" + id + "/recommend", {{"index", index}, {"relative_time", 2}}),
      400,
      "0 to 1");
  ExpectError(PostJson(c, "/api/synth", {{"from", 424242}}), 404, "no such result");
  ExpectError(PostJson(c, "/api/synth", {{"from", "x"}}), 400, "from");
  ExpectError(PostJson(c, "/api/synth", {{"take", "nope"}}), 404, "no such take");
  ExpectError(PostJson(c, "/api/synth", {{"take", take}, {"text", "hello"}}), 400, "one of");
}

}  // namespace
}  // namespace efase::preview

namespace efase::preview {
namespace {

// Two actors, two sentences each, and the non-speech performances: ingested and rebuilt once.
const std::string& TwoActorsDatabase() {
  static const std::string db = [] {
    const std::filesystem::path dir = pipeline::TestDir();
    sim::SessionOptions o;
    o.out_dir = (dir / "session").string();
    o.sentences = 2;
    o.emotions = {devices::Emotion::kNeutral};
    o.actors = 2;
    o.nonspeech = true;
    o.stage_alignment = true;
    o.seed = 6;
    Result<sim::SessionSummary> made = sim::GenerateSession(o);
    EXPECT_TRUE(made.ok()) << made.message();
    const std::string path = (dir / "actors.sqlite").string();
    auto store = store::OpenOrDie(path);
    auto items = pipeline::ItemsFromSession((dir / "session" / "session.json").string());
    EXPECT_TRUE(items.ok()) << items.message();
    EXPECT_TRUE(pipeline::ImportTakes(*store, items.value(), {}).ok());
    pipeline::RebuildOrDie(*store);
    return path;
  }();
  return db;
}

TEST(SynthRoutes, ActorsPauseNodesAndANonSpeechNodePlacedInAPause) {
  auto server = StartOn(TwoActorsDatabase());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  // Several actors and none chosen: their names only; a synthesis asks which.
  const json none = Json(c.Get("/api/synth/library"));
  EXPECT_EQ(none["actors"], json({"actor 1", "actor 2"}));
  EXPECT_TRUE(none["actor"].is_null());
  const std::string take = "a2_s001_neutral";
  auto refused = PostJson(c, "/api/synth", {{"take", take}});
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 400);
  EXPECT_NE(refused->body.find("say whose nodes synthesize"), std::string::npos) << refused->body;
  // One actor's library: their nodes only, and their non-speech nodes listed.
  const json lib = Json(c.Get("/api/synth/library?actor=actor%202"));
  EXPECT_EQ(lib["actor"], "actor 2");
  ASSERT_EQ(lib["nonspeech"].size(), 4u);
  int64_t smile = 0;
  for (const json& n : lib["nonspeech"]) {
    EXPECT_EQ(n["take"].get<std::string>().rfind("a2_ns_", 0), 0u) << n.dump();
    if (n["phone"] == "ns_smile") smile = n["id"];
  }
  ASSERT_NE(smile, 0);
  const json own = Json(PostJson(c, "/api/synth", {{"take", take}, {"actor", "actor 2"}}));
  for (const json& p : own["path"]) {
    if (p["node"].is_number() && p["node"].get<int64_t>() > 0) {
      EXPECT_EQ(p["take"].get<std::string>().rfind("a2_", 0), 0u) << p.dump();
    }
  }
  // The take's last pause, searched among the captured pauses, then holding the smile.
  size_t pause = 0;
  for (size_t i = 0; i < own["path"].size(); ++i) {
    if (own["path"][i]["phone"] == "pau") pause = i;
  }
  ASSERT_GT(pause, 0u);
  EXPECT_TRUE(own["path"][pause]["node"].is_null());
  const json searched = Json(PostJson(
      c, "/api/synth", {{"from", own["id"]}, {"actor", "actor 2"}, {"pause_nodes", true}}));
  EXPECT_LT(searched["path"][pause]["node"].get<int64_t>(), 0);  // a pause node
  // The pause nodes have a map of their own, the actor's, and the pause's recommendations lie
  // on it.
  const json pauses = Json(c.Get("/api/db/maps/pau?actor=actor%202"));
  EXPECT_EQ(pauses["phone"], "pau");
  EXPECT_EQ(pauses["actor"], "actor 2");
  ASSERT_FALSE(pauses["nodes"].empty());
  for (const json& n : pauses["nodes"]) {
    EXPECT_LT(n["id"].get<int64_t>(), 0);
    EXPECT_EQ(n["take"].get<std::string>().rfind("a2_", 0), 0u) << n.dump();
  }
  const json pause_recs =
      Json(PostJson(c,
                    "/api/synth/" + std::to_string(searched["id"].get<int64_t>()) + "/recommend",
                    {{"index", static_cast<int>(pause)}, {"relative_time", 0.5}}));
  EXPECT_EQ(pause_recs["phone"], "pau");
  ASSERT_FALSE(pause_recs["nodes"].empty());
  for (const json& n : pause_recs["nodes"]) EXPECT_TRUE(n["x"].is_number()) << n.dump();
  auto pause_png = c.Get("/api/db/maps/pau/image.png?width=256&actor=actor%202");
  ASSERT_TRUE(pause_png && pause_png->status == 200);
  auto no_actor = c.Get("/api/db/maps/pau");
  ASSERT_TRUE(no_actor);
  EXPECT_EQ(no_actor->status, 400) << no_actor->body;
  auto draw_pause = PostJson(c, "/api/db/maps/pau/draw", {{"trajectory", {{0, 0}}}});
  ASSERT_TRUE(draw_pause);
  EXPECT_EQ(draw_pause->status, 400);
  const json placed =
      Json(PostJson(c,
                    "/api/synth",
                    {{"from", own["id"]},
                     {"actor", "actor 2"},
                     {"constraints", std::to_string(pause) + " " + std::to_string(smile)}}));
  EXPECT_EQ(placed["path"][pause]["phone"], "ns_smile");
  EXPECT_EQ(placed["path"][pause]["node"], smile);
  EXPECT_EQ(placed["path"][pause]["constrained"], true);
  // Recommendations of a result come from its own library.
  const json recs =
      Json(PostJson(c,
                    "/api/synth/" + std::to_string(placed["id"].get<int64_t>()) + "/recommend",
                    {{"index", 1}, {"relative_time", 0.5}}));
  std::map<int64_t, std::string> take_of;
  for (const json& n : Json(c.Get("/api/db/nodes"))) {
    if (n["take"].is_string()) take_of[n["id"].get<int64_t>()] = n["take"];
  }
  ASSERT_FALSE(recs["nodes"].empty());
  for (const json& n : recs["nodes"]) {
    EXPECT_EQ(take_of[n["node"].get<int64_t>()].rfind("a2_", 0), 0u) << n.dump();
  }
  // Recommendations of one actor's own nodes show on that actor's own map.
  EXPECT_EQ(recs["map_actor"], "actor 2");
  const std::string phone = recs["phone"];
  const json own_map = Json(c.Get("/api/db/maps/" + phone + "?actor=actor%202"));
  EXPECT_EQ(own_map["actor"], "actor 2");
  for (const json& n : own_map["nodes"]) {
    EXPECT_EQ(n["take"].get<std::string>().rfind("a2_", 0), 0u) << n.dump();
  }
  const json all_map = Json(c.Get("/api/db/maps/" + phone));
  EXPECT_TRUE(all_map["actor"].is_null());
  EXPECT_LT(own_map["points"].get<int64_t>(), all_map["points"].get<int64_t>());
  auto png = c.Get("/api/db/maps/" + phone + "/image.png?width=256&actor=actor%202");
  ASSERT_TRUE(png && png->status == 200);
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
  auto pick = c.Get("/api/db/maps/" + phone + "/pick?x=0&y=0&actor=actor%202");
  ASSERT_TRUE(pick && pick->status == 200);
  EXPECT_EQ(take_of[std::stoll(pick->get_header_value("X-Efase-Nodes"))].rfind("a2_", 0), 0u);
  auto draw = PostJson(c,
                       "/api/db/maps/" + phone + "/draw?actor=actor%202",
                       {{"trajectory", {{0, 0}, {1, 1}}}, {"duration_s", 0.1}});
  ASSERT_TRUE(draw);
  EXPECT_EQ(draw->status, 400);
  auto nobody = c.Get("/api/db/maps/" + phone + "?actor=actor%209");
  ASSERT_TRUE(nobody);
  EXPECT_EQ(nobody->status, 404);
  // The combined library holds both actors' nodes; a bad choice is the request's error.
  const json combined = Json(c.Get("/api/synth/library?actor=actor%202&library=combined"));
  EXPECT_EQ(combined["others"], json({"actor 1"}));
  EXPECT_GT(combined["candidates"].get<int64_t>(), lib["candidates"].get<int64_t>());
  auto bad = c.Get("/api/synth/library?actor=actor%209");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  auto wrong =
      PostJson(c, "/api/synth", {{"take", take}, {"actor", "actor 2"}, {"pause_nodes", 1}});
  ASSERT_TRUE(wrong);
  EXPECT_EQ(wrong->status, 400);
}

}  // namespace
}  // namespace efase::preview
