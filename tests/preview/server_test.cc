// The stage server on loopback, through real sockets: every endpoint with good and bad requests,
// the live event stream from the simulated stage, recording a take into the database,
// synthesis, path traversal attempts, oversized and malformed bodies, and the token.

#include "preview/server.h"

#include <atomic>
#include <chrono>
#include <fstream>
#include <thread>

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <sys/socket.h>
#include <unistd.h>
// <resolv.h>, which httplib.h includes, defines _res: a name Eigen's headers use.
#undef _res
#include <nlohmann/json.hpp>

#include "tests/preview/preview_fixture.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"

namespace efase::preview {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Sends `request` (raw HTTP) on a connection of its own; returns the answer (up to the end of
// its Content-Length body, or whatever came until the server closed the connection).
std::string RawExchange(int port, const std::string& request) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  EXPECT_GE(fd, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
  EXPECT_EQ(connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address), 0);
  timeval timeout{10, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  EXPECT_EQ(send(fd, request.data(), request.size(), MSG_NOSIGNAL),
            static_cast<ssize_t>(request.size()));
  std::string answer;
  char buffer[4096];
  for (ssize_t n; (n = recv(fd, buffer, sizeof buffer, 0)) > 0;) {
    answer.append(buffer, n);
    const size_t end = answer.find("\r\n\r\n");
    const size_t length = answer.find("Content-Length: ");
    if (end != std::string::npos && length != std::string::npos && length < end &&
        answer.size() >= end + 4 + std::stoul(answer.substr(length + 16))) {
      break;
    }
  }
  close(fd);
  return answer;
}

TEST(Server, TakesAndTheDatabase) {
  ServerOptions o;
  o.db = RebuiltDatabase();
  o.device = "none";
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  const json takes = Json(c.Get("/api/takes"));
  ASSERT_EQ(takes.size(), 24u);
  const std::string id = takes[0]["id"];
  EXPECT_EQ(takes[0]["state"], "clean");

  const json take = Json(c.Get("/api/takes/" + id));
  EXPECT_EQ(take["id"], id);
  EXPECT_EQ(take["clean_markers"].size(), 90u);
  EXPECT_EQ(take["raw_markers"].size(), 102u);
  EXPECT_FALSE(take["log"].empty());
  const int64_t frames = take["frames"];

  auto clean = c.Get("/api/takes/" + id + "/frames");
  ASSERT_TRUE(clean);
  EXPECT_EQ(clean->status, 200);
  EXPECT_EQ(clean->get_header_value("X-Efase-Markers"), "90");
  EXPECT_EQ(clean->get_header_value("X-Efase-Frames"), std::to_string(frames));
  EXPECT_EQ(clean->body.size(), static_cast<size_t>(frames) * 90 * 3 * sizeof(float));
  auto raw = c.Get("/api/takes/" + id + "/frames?stage=raw");
  ASSERT_TRUE(raw);
  EXPECT_EQ(raw->body.size(), static_cast<size_t>(frames) * 102 * 3 * sizeof(float));
  auto audio = c.Get("/api/takes/" + id + "/audio");
  ASSERT_TRUE(audio);
  EXPECT_EQ(audio->status, 200);
  EXPECT_EQ(audio->get_header_value("Content-Type"), "audio/wav");
  EXPECT_EQ(audio->body.substr(0, 4), "RIFF");
  const json alignment = Json(c.Get("/api/takes/" + id + "/alignment"));
  EXPECT_GE(alignment["revision"].get<int>(), 1);
  EXPECT_FALSE(alignment["alignment"]["phones"].empty());

  const json stats = Json(c.Get("/api/db/stats"));
  EXPECT_EQ(stats["takes"], 24);
  EXPECT_GT(stats["nodes"].get<int>(), 100);
  const json aa = Json(c.Get("/api/db/nodes?phoneme=aa"));
  ASSERT_FALSE(aa.empty());
  for (const json& n : aa) EXPECT_EQ(n["phoneme"], "aa");
  const json status = Json(c.Get("/api/status"));
  EXPECT_EQ(status["device"]["kind"], "none");
  EXPECT_EQ(status["recording"]["active"], false);

  ExpectError(c.Get("/api/db/nodes?phoneme=qq"), 400, "qq");
  const json layout = Json(c.Get("/api/layout"));  // no device: nothing announced
  EXPECT_TRUE(layout["markers"].empty());
  EXPECT_TRUE(layout["frame"].empty());
  EXPECT_TRUE(Json(c.Get("/api/jobs")).empty());
  EXPECT_TRUE(Json(c.Get("/api/recordings")).empty());
  ExpectError(c.Get("/api/takes/nosuch"), 404, "nosuch");
  ExpectError(c.Get("/api/takes/nosuch/frames"), 404, "nosuch");
  ExpectError(c.Get("/api/takes/" + id + "/frames?stage=cooked"), 400, "cooked");
  ExpectError(c.Get("/api/nothing"), 404, "/api/nothing");
  ExpectError(
      c.Post("/api/record/start", R"({"id":"x"})", "application/json"), 409, "no stage device");
  ExpectError(c.Post("/api/record/stop", "", "application/json"), 409, "not recording");
}

TEST(Server, LiveFramesFromTheSimulatedStage) {
  ServerOptions o;
  o.db = RebuiltDatabase();
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  std::string received;
  std::vector<int64_t> indices;
  std::vector<double> times;
  const auto start = std::chrono::steady_clock::now();
  auto r = c.Get("/api/events?names=frame,status", [&](const char* data, size_t n) {
    received.append(data, n);
    size_t end;
    while ((end = received.find("\n\n")) != std::string::npos) {
      const std::string event = received.substr(0, end);
      received.erase(0, end + 2);
      const size_t d = event.find("data: ");
      if (event.rfind("event: frame", 0) == 0 && d != std::string::npos) {
        const json f = json::parse(event.substr(d + 6));
        indices.push_back(f["i"]);
        times.push_back(f["t"]);
        EXPECT_EQ(f["m"].size(), 102u * 3);
      }
    }
    return std::chrono::steady_clock::now() - start < std::chrono::seconds(3);
  });
  ASSERT_GT(indices.size(), 120u) << "frames in 3 s";
  for (size_t i = 1; i < indices.size(); ++i) ASSERT_EQ(indices[i], indices[i - 1] + 1) << i;
  // Stamped with the wall clock when they arrived: at 120 Hz.
  const double rate =
      1000.0 * static_cast<double>(indices.size() - 1) / (times.back() - times.front());
  EXPECT_NEAR(rate, 120.0, 6.0);
  const json status = Json(c.Get("/api/status"));
  EXPECT_EQ(status["device"]["connected"], true);
  EXPECT_EQ(status["device"]["markers"], 102);
  EXPECT_NEAR(status["device"]["nominal_rate_hz"].get<double>(), 120.0, 1e-6);
  const json layout = Json(c.Get("/api/layout"));
  EXPECT_EQ(layout["markers"].size(), 102u);
  EXPECT_EQ(layout["frame"].size(), 102u * 3);
}

TEST(Server, RecordsATakeIntoTheDatabase) {
  const fs::path dir = pipeline::TestDir();
  ServerOptions o;
  o.db = CopyOfDatabase(dir);
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  ASSERT_TRUE(
      WaitFor([&] { return Json(c.Get("/api/status"))["device"]["connected"] == true; }, 10));
  const std::string body =
      R"({"id":"live_001","sentence":"s900","text":"A live line.","emotion":"happy","notes":"first"})";
  auto started = c.Post("/api/record/start", body, "application/json");
  ASSERT_TRUE(started);
  ASSERT_EQ(started->status, 200) << started->body;
  ExpectError(c.Post("/api/record/start", R"({"id":"live_002"})", "application/json"),
              409,
              "already recording");
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const json during = Json(c.Get("/api/status"));
  EXPECT_EQ(during["recording"]["active"], true);
  EXPECT_EQ(during["recording"]["take"], "live_001");
  const json stopped = Json(c.Post("/api/record/stop", "", "application/json"));
  EXPECT_EQ(stopped["take"], "live_001");
  EXPECT_NEAR(stopped["frames"].get<double>(), 180, 30);
  const int64_t job = stopped["job"];
  ASSERT_TRUE(WaitFor(
      [&] {
        for (const json& j : Json(c.Get("/api/jobs"))) {
          if (j["id"] == job && (j["state"] == "done" || j["state"] == "failed")) return true;
        }
        return false;
      },
      60));
  for (const json& j : Json(c.Get("/api/jobs"))) {
    if (j["id"] == job) {
      EXPECT_EQ(j["state"], "done") << j.dump();
    }
  }
  bool found = false;
  for (const json& t : Json(c.Get("/api/takes"))) {
    if (t["id"] != "live_001") continue;
    found = true;
    EXPECT_EQ(t["state"], "clean");
    EXPECT_EQ(t["emotion"], "happy");
    EXPECT_EQ(t["sentence"], "s900");
    EXPECT_EQ(t["frames"], stopped["frames"]);
  }
  EXPECT_TRUE(found);
  // The simulated stage's microphone: the take's speech, as long as its frames.
  auto audio = c.Get("/api/takes/live_001/audio");
  ASSERT_TRUE(audio);
  ASSERT_EQ(audio->status, 200) << audio->body;
  ASSERT_GE(audio->body.size(), 44u);
  EXPECT_EQ(audio->body.substr(0, 4), "RIFF");
  const auto u32 = [&](size_t at) {
    uint32_t v = 0;
    for (int k = 3; k >= 0; --k) v = (v << 8) | static_cast<uint8_t>(audio->body[at + k]);
    return v;
  };
  const double audio_s = u32(40) / 2.0 / u32(24);
  EXPECT_NEAR(audio_s, stopped["frames"].get<double>() / 120.0, 1e-3);
  const json recordings = Json(c.Get("/api/recordings"));
  ASSERT_EQ(recordings.size(), 1u);
  EXPECT_EQ(recordings[0]["state"], "ingested");
  // The same id again is refused: it is a take now.
  ExpectError(c.Post("/api/record/start", R"({"id":"live_001"})", "application/json"),
              409,
              "already in the database");
}

TEST(Server, RecordsTheCameraAndKeepsTheTakeWhenTheCameraIsLost) {
  const fs::path dir = pipeline::TestDir();
  ServerOptions o;
  o.db = CopyOfDatabase(dir);
  o.camera = "sim:unplug=75";  // each plug-in lasts 2.5 s at 30 fps
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  ASSERT_TRUE(WaitFor(
      [&] {
        const json s = Json(c.Get("/api/status"));
        return s["device"]["connected"] == true && s["camera"]["frames"].get<int>() >= 30;
      },
      10));
  auto live = c.Get("/api/stage/camera.jpg");
  ASSERT_TRUE(live);
  EXPECT_EQ(live->status, 200);
  EXPECT_EQ(live->get_header_value("Content-Type"), "image/jpeg");
  ASSERT_EQ(c.Post("/api/record/start", R"({"id":"cam_001"})", "application/json")->status, 200);
  std::this_thread::sleep_for(std::chrono::milliseconds(2500));  // the camera is lost meanwhile
  const json stopped = Json(c.Post("/api/record/stop", "", "application/json"));
  EXPECT_NEAR(stopped["frames"].get<double>(), 300, 40) << "the take keeps its markers";
  EXPECT_THAT(stopped["video"].get<std::string>(), HasSubstr("the video ends at"))
      << stopped.dump();
  ASSERT_TRUE(JobsFinish(c, 60));
  const json times = Json(c.Get("/api/takes/cam_001/video"));
  ASSERT_TRUE(times.is_object()) << times.dump();
  const int frames = times["frames"];
  EXPECT_GT(frames, 10);
  EXPECT_LT(frames, 60);
  EXPECT_EQ(times["decoded_frames"], frames) << "the video file ends cleanly";
  EXPECT_THAT(times["ended"].get<std::string>(), HasSubstr("disappeared"));
  const double ended_at = times["ended_at_s"];
  EXPECT_GT(ended_at, 0.2);
  EXPECT_LT(ended_at, 2.4);
  EXPECT_LE(times["time_s"][frames - 1].get<double>(), ended_at);
  auto picture = c.Get("/api/takes/cam_001/video/0.jpg");
  ASSERT_TRUE(picture);
  EXPECT_EQ(picture->status, 200);
  EXPECT_EQ(picture->body.substr(0, 2), std::string("\xFF\xD8"));
  ExpectError(
      c.Get("/api/takes/cam_001/video/" + std::to_string(frames) + ".jpg"), 404, "video frames");
  const json take = Json(c.Get("/api/takes/cam_001"));
  bool logged = false;
  for (const json& e : take["log"]) logged = logged || e["step"] == "video";
  EXPECT_TRUE(logged) << take.dump();
  // The camera is back a second after it was lost: the status says it streams.
  EXPECT_TRUE(
      WaitFor([&] { return Json(c.Get("/api/status"))["camera"]["streaming"] == true; }, 5));
  ExpectError(c.Get("/api/takes/s001_happy/video"), 404, "has no video");
}

TEST(Server, SynthesisAndRebuildJobs) {
  const fs::path dir = pipeline::TestDir();
  ServerOptions o;
  o.db = CopyOfDatabase(dir);
  o.device = "none";
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  c.set_read_timeout(60, 0);
  const json alignment = Json(c.Get("/api/takes/s002_sad/alignment"));
  std::string lab = "#\n";
  for (const json& p : alignment["alignment"]["phones"]) {
    lab += std::to_string(p["end"].get<double>()) + " 100 " + p["phone"].get<std::string>() + "\n";
  }
  json request = {{"phonemes", lab}, {"emotions", "0.5 angry\n10 sad\n"}};
  const json r = Json(c.Post("/api/synth", request.dump(), "application/json"));
  ASSERT_TRUE(r.contains("path")) << r.dump();
  EXPECT_EQ(r["path"].size(), alignment["alignment"]["phones"].size());
  EXPECT_GT(r["candidates"].get<int>(), 0);
  EXPECT_EQ(r["markers"].size(), 90u);
  auto frames = c.Get(r["frames_url"].get<std::string>());
  ASSERT_TRUE(frames);
  EXPECT_EQ(frames->body.size(), r["frames"].get<size_t>() * 90 * 3 * sizeof(float));
  EXPECT_TRUE(r["audio_url"].is_null());
  // Again with a constraint: the node is there.
  int index = -1;
  int64_t node = 0;
  for (const json& p : r["path"]) {
    if (!p["node"].is_null()) {
      index = p["index"];
      node = p["node"];
    }
  }
  request["constraints"] = std::to_string(index) + " " + std::to_string(node) + "\n";
  const json again = Json(c.Post("/api/synth", request.dump(), "application/json"));
  EXPECT_EQ(again["path"][index]["node"], node);
  EXPECT_EQ(again["path"][index]["constrained"], true);
  EXPECT_EQ(again["timings"]["matrices_computed"], 0);
  // Bad input: 400 with the reason.
  ExpectError(
      c.Post("/api/synth", R"({"phonemes":"#\n0.5 100 qq\n"})", "application/json"), 400, "qq");
  ExpectError(c.Post("/api/synth", R"({})", "application/json"), 400, "give one of text");
  ExpectError(c.Post("/api/synth", R"({"phonemes":1})", "application/json"), 400, "phonemes");
  request["constraints"] = "999 1\n";
  ExpectError(c.Post("/api/synth", request.dump(), "application/json"), 400, "999");
  ExpectError(c.Get("/api/synth/12345/frames"), 404, "12345");

  auto rebuild = c.Post("/api/db/rebuild", R"({"full":true})", "application/json");
  ASSERT_TRUE(rebuild);
  EXPECT_EQ(rebuild->status, 202) << rebuild->body;
  const int64_t job = json::parse(rebuild->body)["job"];
  // The API answers while the rebuild runs.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(Json(c.Get("/api/takes")).size(), 24u);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(2));
  ASSERT_TRUE(WaitFor(
      [&] {
        for (const json& j : Json(c.Get("/api/jobs"))) {
          if (j["id"] == job) return j["state"] == "done";
        }
        return false;
      },
      120));
}

TEST(Server, BadRequestsGetClearAnswers) {
  ServerOptions o;
  o.db = RebuiltDatabase();
  o.device = "none";
  o.max_body_bytes = 4096;
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  ExpectError(c.Post("/api/synth", "{not json", "application/json"), 400, "not JSON");
  ExpectError(c.Post("/api/synth", "[1,2]", "application/json"), 400, "JSON object");
  ExpectError(c.Post("/api/record/start", R"({"sentence":"s1"})", "application/json"), 400, "id");
  ExpectError(c.Post("/api/record/start", R"({"id":"../x"})", "application/json"), 400, "id");
  ExpectError(c.Post("/api/record/start", R"({"id":"x","emotion":"bored"})", "application/json"),
              400,
              "bored");
  ExpectError(c.Post("/api/db/rebuild", "{\"full\":", "application/json"), 400, "not JSON");
  // Answered before the body is read, and the connection closed after it: a client of its own.
  const std::string big = "{\"phonemes\":\"" + std::string(8000, 'a') + "\"}";
  ExpectError(
      httplib::Client("127.0.0.1", server->port()).Post("/api/synth", big, "application/json"),
      413,
      "larger");
  ExpectError(c.Post("/api/db/rebuild", R"({"full":"yes"})", "application/json"), 400, "full");
  ExpectError(c.Get("/api/synth/99999999999999999999/frames"), 404, "no such result");
  // Only JSON posts, with their length announced: a form or text/plain post (which another
  // site's page may send without asking) and a chunked one are refused before any work.
  ExpectError(c.Post("/api/record/stop", "{}", "text/plain"), 415, "application/json");
  ExpectError(c.Post("/api/record/stop", "id=x", "application/x-www-form-urlencoded"),
              415,
              "application/json");
  // A chunked one is answered as soon as its headers arrive, before any of its body is sent
  // (sent later, the body would race the server's closing of the connection).
  const std::string chunked =
      RawExchange(server->port(),
                  "POST /api/synth HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(server->port()) +
                      "\r\nContent-Type: application/json\r\n"
                      "Transfer-Encoding: chunked\r\n\r\n");
  EXPECT_EQ(chunked.rfind("HTTP/1.1 411", 0), 0u) << chunked;
  EXPECT_THAT(chunked, HasSubstr("with a Content-Length, not in chunks")) << chunked;
  // A request addressed to another host name (DNS rebinding) is refused.
  ExpectError(c.Get("/api/takes", {{"Host", "attacker.example:8080"}}), 403, "attacker.example");
  // The server is still there.
  EXPECT_EQ(Json(c.Get("/api/takes")).size(), 24u);
}

TEST(Server, ServesOnlyTheUiFolder) {
  const fs::path dir = pipeline::TestDir();
  const fs::path web = dir / "web";
  fs::create_directories(web / "js");
  std::ofstream(web / "index.html") << "<!doctype html><title>stage</title>";
  std::ofstream(web / "js" / "app.js") << "export const x = 1;";
  std::ofstream(dir / "secret.txt") << "secret";
  ServerOptions o;
  o.db = RebuiltDatabase();
  o.device = "none";
  o.web_root = web.string();
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  auto index = c.Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_EQ(index->get_header_value("Content-Type"), "text/html; charset=utf-8");
  auto js = c.Get("/js/app.js");
  ASSERT_TRUE(js);
  EXPECT_EQ(js->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
  EXPECT_EQ(js->body, "export const x = 1;");
  for (const char* path : {"/../secret.txt",
                           "/js/../../secret.txt",
                           "/%2e%2e/secret.txt",
                           "/js/%2e%2e/%2e%2e/secret.txt",
                           "/..%2fsecret.txt",
                           "/%2e%2e%2fsecret.txt",
                           "//etc/passwd",
                           "/js/..%5c..%5csecret.txt",
                           "/nothing.html",
                           "/%00secret.txt"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
    EXPECT_EQ(r->body.find("secret\""), std::string::npos) << path;
    EXPECT_EQ(r->body.find("root:"), std::string::npos) << path;
    EXPECT_NE(r->body, "secret") << path;
  }
  // A symbolic link inside the folder that leads out of it is not followed.
  fs::create_symlink(dir / "secret.txt", web / "link.txt");
  auto link = c.Get("/link.txt");
  ASSERT_TRUE(link);
  EXPECT_EQ(link->status, 404);
}

TEST(Server, ATokenGuardsEveryRequest) {
  ServerOptions o;
  o.db = RebuiltDatabase();
  o.device = "none";
  o.token = "0123456789abcdefXYZ";
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  EXPECT_THAT(server->url(), HasSubstr("?token=0123456789abcdefXYZ"));
  httplib::Client c("127.0.0.1", server->port());
  ExpectError(c.Get("/api/takes"), 401, "token");
  ExpectError(c.Get("/"), 401, "token");
  ExpectError(c.Get("/api/takes", {{"Authorization", "Bearer wrong-token-0000000"}}), 401, "token");
  auto with_header = c.Get("/api/takes", {{"Authorization", "Bearer 0123456789abcdefXYZ"}});
  ASSERT_TRUE(with_header);
  EXPECT_EQ(with_header->status, 200);
  auto with_query = c.Get("/?token=0123456789abcdefXYZ");
  ASSERT_TRUE(with_query);
  EXPECT_EQ(with_query->status, 200);
  const std::string cookie = with_query->get_header_value("Set-Cookie");
  EXPECT_THAT(cookie, HasSubstr("efase_token=0123456789abcdefXYZ"));
  EXPECT_THAT(cookie, HasSubstr("HttpOnly"));
  auto with_cookie = c.Get("/api/takes", {{"Cookie", "efase_token=0123456789abcdefXYZ"}});
  ASSERT_TRUE(with_cookie);
  EXPECT_EQ(with_cookie->status, 200);
}

TEST(Server, OptionsAreChecked) {
  ServerOptions o;
  o.db = RebuiltDatabase();
  o.device = "none";
  o.bind = "0.0.0.0";
  EXPECT_THAT(o.Check().message(), HasSubstr("--token"));
  o.token = "short";
  EXPECT_THAT(o.Check().message(), HasSubstr("--token"));
  o.token = "0123456789abcdef";
  EXPECT_TRUE(o.Check().ok());
  o.token = "0123456789abcdef/";
  EXPECT_THAT(o.Check().message(), HasSubstr("--token"));
  ServerOptions p;
  p.db = RebuiltDatabase();
  p.bind = "localhost";
  EXPECT_THAT(p.Check().message(), HasSubstr("--bind localhost"));
  p.bind = "127.0.0.1";
  p.port = 70000;
  EXPECT_THAT(p.Check().message(), HasSubstr("--port"));
  p.port = 0;
  p.device = "camera";
  auto bad_device = Server::Start(p);
  ASSERT_FALSE(bad_device.ok());
  EXPECT_THAT(bad_device.message(), HasSubstr("camera"));
  p.device = "none";
  p.db = (pipeline::TestDir() / "missing.sqlite").string();
  auto missing = Server::Start(p);
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("missing.sqlite"));
  // A port in use.
  ServerOptions q;
  q.db = RebuiltDatabase();
  q.device = "none";
  auto first = StartOrDie(q);
  ASSERT_TRUE(first);
  q.port = first->port();
  auto second = Server::Start(q);
  ASSERT_FALSE(second.ok());
  EXPECT_THAT(second.message(), HasSubstr(std::to_string(first->port())));
}

}  // namespace
}  // namespace efase::preview
