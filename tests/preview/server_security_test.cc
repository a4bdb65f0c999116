// The stage server as an attacker on the studio network would try it, through real loopback
// sockets: hostile names, connections that hold on (idle event streams, slow headers), bodies
// and headers without end, text that is not UTF-8, range amplification, long synthesis texts,
// framing, hidden files and the token's ways in. Each test is one finding of the server's
// security review, bounded in connections and time.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <thread>

#include <arpa/inet.h>
#include <dirent.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "base/sha256.h"
#include "base/text.h"
#include "preview/server.h"
#include "preview/synth_session.h"

#include "pipeline/importer.h"
#include "tests/app/cli_support.h"
#include "tests/preview/preview_fixture.h"
#include "tests/support/matchers.h"
#include "tests/support/model_fixture.h"

namespace efase::preview {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// A raw connection to the server from `from` (any 127.x.y.z address is this machine).
class Raw {
 public:
  explicit Raw(int port, const std::string& from = "127.0.0.1") {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in local{};
    local.sin_family = AF_INET;
    inet_pton(AF_INET, from.c_str(), &local.sin_addr);
    bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
    connected_ = connect(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  }
  ~Raw() { close(fd_); }
  Raw(const Raw&) = delete;
  Raw& operator=(const Raw&) = delete;

  bool connected() const { return connected_; }
  // False once the server has closed the connection (or reset it).
  bool Send(const std::string& bytes) {
    return send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) ==
           static_cast<ssize_t>(bytes.size());
  }
  // What arrives within `timeout_s`, until `enough` holds of it or the server closes.
  template <typename Enough>
  std::string Receive(double timeout_s, Enough enough) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    char buffer[65536];
    while (std::chrono::steady_clock::now() < end && !enough(received_)) {
      timeval t{0, 20000};
      setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &t, sizeof t);
      const ssize_t n = recv(fd_, buffer, sizeof buffer, 0);
      if (n == 0) {
        closed_ = true;
        break;
      }
      if (n > 0) received_.append(buffer, static_cast<size_t>(n));
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
        closed_ = true;
        break;
      }
    }
    return received_;
  }
  // One whole answer (header and its Content-Length body), or what came within `timeout_s`.
  std::string Answer(double timeout_s = 10) {
    return Receive(timeout_s, [](const std::string& a) {
      const size_t end = a.find("\r\n\r\n");
      if (end == std::string::npos) return false;
      const size_t length = a.find("Content-Length: ");
      return length != std::string::npos && length < end &&
             a.size() >= end + 4 + std::stoul(a.substr(length + 16));
    });
  }
  // Sends `piece` up to `count` times, stopping once the server answers (looked for every
  // `every` pieces) or closes; how many pieces went.
  int SendUntilAnswered(const std::string& piece, int count, int every) {
    int sent = 0;
    while (sent < count && Send(piece)) {
      if (++sent % every == 0 &&
          !Receive(0.01, [](const std::string& a) { return !a.empty(); }).empty()) {
        break;
      }
    }
    return sent;
  }
  // Whether the server closes the connection within `timeout_s`.
  bool ClosedWithin(double timeout_s) {
    Receive(timeout_s, [this](const std::string&) { return closed_; });
    return closed_;
  }

 private:
  int fd_ = -1;
  bool connected_ = false;
  bool closed_ = false;
  std::string received_;
};

std::string Host(int port) { return "Host: 127.0.0.1:" + std::to_string(port) + "\r\n"; }

int StatusOf(const std::string& answer) {
  return answer.rfind("HTTP/1.1 ", 0) == 0 ? std::stoi(answer.substr(9, 3)) : 0;
}

std::string HeaderOf(const std::string& answer, const std::string& name) {
  const std::string key = "\r\n" + name + ": ";
  const size_t at = answer.find(key);
  if (at == std::string::npos || at > answer.find("\r\n\r\n")) return "";
  const size_t start = at + key.size();
  return answer.substr(start, answer.find("\r\n", start) - start);
}

std::string BodyOf(const std::string& answer) {
  const size_t end = answer.find("\r\n\r\n");
  return end == std::string::npos ? "" : answer.substr(end + 4);
}

ServerOptions Options() {
  ServerOptions o;
  o.db = RebuiltDatabase();
  o.device = "none";
  return o;
}

TEST(ServerSecurity, IdsAreHeldToOneRuleAtEveryEntrance) {
  const fs::path dir = pipeline::TestDir();
  auto server = StartOrDie(Options());
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  // Recording (the stage page's way in).
  for (const std::string& id : {std::string("."),
                                std::string(".."),
                                std::string(5000, 'a'),
                                std::string("<img src=x>"),
                                std::string(".hidden"),
                                std::string("a b")}) {
    ExpectError(PostJson(c, "/api/record/start", {{"id", id}}), 400, "letters, digits");
    ExpectError(PostJson(c, "/api/record/arm", {{"id", id}}), 400, "letters, digits");
  }
  ExpectError(PostJson(c, "/api/record/start", {{"id", "ok_1"}, {"sentence", "<b>s</b>"}}),
              400,
              "sentence");
  // Ingest: a session whose take id or sentence id breaks the rule writes nothing, saying why.
  auto items = pipeline::ItemsFromSession((pipeline::ModelSession() / "session.json").string());
  ASSERT_TRUE(items.ok()) << items.message();
  const std::string db = (dir / "ids.sqlite").string();
  for (const auto& [field, value] : std::vector<std::pair<std::string, std::string>>{
           {"id", ".."}, {"id", "<img src=x onerror=alert(1)>"}, {"sentence", "s1/../x"}}) {
    auto store = store::Store::Open(db);
    ASSERT_TRUE(store.ok()) << store.message();
    std::vector<pipeline::ImportItem> one(items->begin(), items->begin() + 2);
    (field == "id" ? one[1].tags.id : one[1].tags.sentence_id) = value;
    pipeline::ImportOptions options;
    Result<pipeline::ImportReport> report = pipeline::ImportTakes(**store, one, options);
    ASSERT_FALSE(report.ok()) << field << " " << value;
    EXPECT_THAT(report.message(), HasSubstr(field == "id" ? "take id" : "sentence id"))
        << report.message();
    EXPECT_THAT(report.message(), HasSubstr("nothing was written"));
    EXPECT_TRUE((*store)->ListTakes()->empty());
  }
  // A file's name becomes an id by the same rule.
  EXPECT_EQ(devices::IdentifierFrom(".take 01 (best)"), "_take_01__best_");
  EXPECT_TRUE(devices::CheckIdentifier("take id", devices::IdentifierFrom("..")).ok());
}

TEST(ServerSecurity, IdleEventStreamsAndSlowHeadersHoldNoWorker) {
  for (const bool token : {false, true}) {
    ServerOptions o = Options();
    o.threads = 4;  // today's server held one of these per stream: 4 streams stopped it
    o.request_timeout_s = 1;
    if (token) o.token = "0123456789abcdefXYZ";
    auto server = StartOrDie(o);
    ASSERT_TRUE(server);
    const int port = server->port();
    const std::string auth = token ? "Authorization: Bearer 0123456789abcdefXYZ\r\n" : "";
    // 40 event streams filtered to an event that never fires.
    std::vector<std::unique_ptr<Raw>> streams;
    for (int i = 0; i < 40; ++i) {
      streams.push_back(std::make_unique<Raw>(port));
      ASSERT_TRUE(streams.back()->Send("GET /api/events?names=zzz HTTP/1.1\r\n" + Host(port) +
                                       auth + "\r\n"));
    }
    for (auto& s : streams) {
      const std::string opened = s->Receive(
          10, [](const std::string& a) { return a.find("efase events") != std::string::npos; });
      ASSERT_EQ(StatusOf(opened), 200) << opened;
    }
    // 40 connections that send a header line every 200 ms and never finish (before any token).
    std::vector<std::unique_ptr<Raw>> slow;
    for (int i = 0; i < 40; ++i) {
      slow.push_back(std::make_unique<Raw>(port));
      slow.back()->Send("GET /api/status HTTP/1.1\r\n");
    }
    std::atomic<bool> stop{false};
    std::thread dribble([&] {
      for (int k = 0; !stop && k < 100; ++k) {
        for (auto& s : slow) s->Send("X-Slow-" + std::to_string(k) + ": 1\r\n");
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    });
    httplib::Client c("127.0.0.1", port);
    if (token) c.set_bearer_token_auth("0123456789abcdefXYZ");
    c.set_read_timeout(5, 0);
    for (int i = 0; i < 5; ++i) {
      auto r = c.Get("/api/status");
      ASSERT_TRUE(r) << "status did not answer with " << streams.size() << " streams held";
      EXPECT_EQ(r->status, 200);
    }
    // The slow ones are dropped at their deadline, though they keep sending.
    for (auto& s : slow) EXPECT_TRUE(s->ClosedWithin(3));
    stop = true;
    dribble.join();
    // The streams are still open (an event stream has no deadline of its own).
    EXPECT_FALSE(streams.front()->ClosedWithin(0.2));
  }
}

TEST(ServerSecurity, ConnectionsAreBoundedPerAddress) {
  ServerOptions o = Options();
  o.max_connections_per_address = 8;
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  const int port = server->port();
  std::vector<std::unique_ptr<Raw>> held;
  for (int i = 0; i < 8; ++i) {
    held.push_back(std::make_unique<Raw>(port, "127.0.0.2"));
    held.back()->Send("GET /api/status HTTP/1.1\r\n");  // unfinished: held open
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  Raw ninth(port, "127.0.0.2");
  const std::string refused = ninth.Answer(5);
  EXPECT_EQ(StatusOf(refused), 503) << refused;
  EXPECT_THAT(refused, HasSubstr("too many connections"));
  // Another address is served meanwhile.
  Raw other(port, "127.0.0.3");
  other.Send("GET /api/status HTTP/1.1\r\n" + Host(port) + "\r\n");
  EXPECT_EQ(StatusOf(other.Answer()), 200);
}

TEST(ServerSecurity, BodiesAreBoundedWhileReadForEveryMethodAndEncoding) {
  ServerOptions o = Options();
  o.max_body_bytes = 4096;
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  const int port = server->port();
  // An announced length beyond the limit is refused before any of the body is read.
  for (const char* method : {"POST", "PUT", "DELETE", "PATCH"}) {
    Raw r(port);
    r.Send(std::string(method) + " /api/synth HTTP/1.1\r\n" + Host(port) +
           "Content-Type: application/json\r\nContent-Length: 100000000\r\n\r\n");
    const std::string a = r.Answer();
    EXPECT_EQ(StatusOf(a), 413) << method << ": " << a;
    EXPECT_TRUE(r.ClosedWithin(2)) << method;
  }
  // Chunks (whose framing no size limit covers while it is read) are refused for every method
  // as soon as the header says so, whatever follows: 100 MB of them are never read.
  for (const char* method : {"POST", "PUT", "DELETE", "GET"}) {
    Raw r(port);
    ASSERT_TRUE(r.Send(std::string(method) + " /api/takes/x HTTP/1.1\r\n" + Host(port) +
                       "Content-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"));
    const std::string chunk = "400\r\n" + std::string(1024, 'a') + "\r\n";
    const size_t sent = size_t{1024} * r.SendUntilAnswered(chunk, 100 << 10, 64);
    const std::string a = r.Answer(5);
    EXPECT_EQ(StatusOf(a), 411) << method << ": " << a;
    EXPECT_THAT(a, HasSubstr("Content-Length")) << a;
    EXPECT_LT(sent, size_t{8} << 20) << method << ": the server read on";
  }
  // The server is still there, and small bodies pass.
  httplib::Client c("127.0.0.1", port);
  EXPECT_EQ(c.Get("/api/status")->status, 200);
}

TEST(ServerSecurity, HeaderFieldsAreBoundedInCountAndSize) {
  for (const bool token : {false, true}) {
    ServerOptions o = Options();
    if (token) o.token = "0123456789abcdefXYZ";
    auto server = StartOrDie(o);
    ASSERT_TRUE(server);
    const int port = server->port();
    {
      std::string many = "GET /api/status HTTP/1.1\r\n" + Host(port);
      for (int i = 0; i < 150; ++i) many += "X-" + std::to_string(i) + ": 1\r\n";
      Raw r(port);
      r.Send(many + "\r\n");
      const std::string a = r.Answer();
      EXPECT_EQ(StatusOf(a), 431) << a;
      EXPECT_THAT(a, HasSubstr("more than 100 header fields")) << a;
    }
    {
      // 20,000 fields of 4 KB: refused once the header passes its size, the rest unread.
      Raw r(port);
      r.Send("GET /api/status HTTP/1.1\r\n" + Host(port));
      const std::string field = "X-Big: " + std::string(4096, 'b') + "\r\n";
      const int sent = r.SendUntilAnswered(field, 20000, 16);
      const std::string a = r.Answer(5);
      EXPECT_EQ(StatusOf(a), 431) << a;
      EXPECT_LT(sent, 1000);
    }
    httplib::Client c("127.0.0.1", port);
    if (token) c.set_bearer_token_auth("0123456789abcdefXYZ");
    EXPECT_EQ(c.Get("/api/status")->status, 200);
  }
}

TEST(ServerSecurity, TextThatIsNotUtf8IsABadRequest) {
  auto server = StartOrDie(Options());
  ASSERT_TRUE(server);
  const int port = server->port();
  const std::string json_type = "Content-Type: application/json\r\n";
  const std::string bad_body = "{\"text\":\"\xff\xfe\"}";
  for (const std::string& request : {
           std::string("GET /api/status HTTP/1.1\r\nHost: 127.0.0.1:\xff\r\n\r\n"),
           "GET /api/takes/%FF%FE HTTP/1.1\r\n" + Host(port) + "\r\n",
           "GET /api/db/nodes?phoneme=%C0%AF HTTP/1.1\r\n" + Host(port) + "\r\n",
           "GET /api/status?x=%ZZ HTTP/1.1\r\n" + Host(port) + "\r\n",
           "POST /api/synth HTTP/1.1\r\n" + Host(port) + json_type +
               "Content-Length: " + std::to_string(bad_body.size()) + "\r\n\r\n" + bad_body,
       }) {
    Raw r(port);
    r.Send(request);
    const std::string a = r.Answer();
    EXPECT_EQ(StatusOf(a), 400) << Printable(request, 80) << " → " << a;
    EXPECT_TRUE(json::accept(BodyOf(a))) << a;
  }
}

TEST(ServerSecurity, OneByteRangeAtATime) {
  auto server = StartOrDie(Options());
  ASSERT_TRUE(server);
  const int port = server->port();
  httplib::Client c("127.0.0.1", port);
  const json takes = Json(c.Get("/api/takes"));
  ASSERT_FALSE(takes.empty());
  const std::string path = "/api/takes/" + takes[0]["id"].get<std::string>() + "/audio";
  auto whole = c.Get(path);
  ASSERT_TRUE(whole && whole->status == 200);
  const std::string& full = whole->body;
  const std::string total = std::to_string(full.size());
  auto ranged = [&](const std::string& range) {
    Raw r(port);
    r.Send("GET " + path + " HTTP/1.1\r\n" + Host(port) + "Range: " + range + "\r\n\r\n");
    return r.Answer();
  };
  // 2,000 ranges of the whole: the whole body once, not 2,000 times.
  std::string many = "bytes=0-";
  for (int i = 1; i < 2000; ++i) many += ",0-";
  const std::string a = ranged(many);
  EXPECT_EQ(StatusOf(a), 200);
  EXPECT_EQ(BodyOf(a).size(), full.size());
  const std::string b = ranged("bytes=10-19");
  EXPECT_EQ(StatusOf(b), 206);
  EXPECT_EQ(HeaderOf(b, "Content-Range"), "bytes 10-19/" + total);
  EXPECT_EQ(BodyOf(b), full.substr(10, 10));
  const std::string tail = ranged("bytes=-5");
  EXPECT_EQ(HeaderOf(tail, "Content-Range"),
            "bytes " + std::to_string(full.size() - 5) + "-" + std::to_string(full.size() - 1) +
                "/" + total);
  EXPECT_EQ(BodyOf(tail), full.substr(full.size() - 5));
  for (const std::string& far : {total, std::to_string(full.size() + 50)}) {
    const std::string beyond = ranged("bytes=" + far + "-");
    EXPECT_EQ(StatusOf(beyond), 416) << far;
    EXPECT_EQ(HeaderOf(beyond, "Content-Range"), "bytes */" + total);
  }
  // A range that is not one (its end before its start) is ignored: the whole body.
  EXPECT_EQ(StatusOf(ranged("bytes=19-10")), 200);
}

// The festival processes that are children of this process.
int FestivalChildren() {
  int n = 0;
  DIR* proc = opendir("/proc");
  for (dirent* e; proc && (e = readdir(proc));) {
    std::ifstream stat(std::string("/proc/") + e->d_name + "/stat");
    std::string line;
    if (!std::getline(stat, line)) continue;
    const size_t close = line.rfind(')');
    if (line.find("(festival)") == std::string::npos || close == std::string::npos) continue;
    std::istringstream rest(line.substr(close + 2));
    char state;
    int ppid = 0;
    rest >> state >> ppid;
    n += ppid == getpid();
  }
  if (proc) closedir(proc);
  return n;
}

std::string LongText(size_t chars) {
  std::string text;
  while (text.size() < chars) text += "The quick brown fox jumps over the lazy dog again. ";
  return text.substr(0, chars);
}

TEST(ServerSecurity, SynthesisIsBoundedInTextTimeAndWhatIsKept) {
  ServerOptions o = Options();
  o.synth_time_limit_s = 0.05;  // far less than any Festival run of 1,900 characters
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  const int port = server->port();
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(60, 0);
  ExpectError(PostJson(c, "/api/synth", {{"text", LongText(2001)}}), 400, "at most 2000");
  // Characters, not bytes: 1,000 two-byte letters pass the length check.
  std::string accents;
  for (int i = 0; i < 1000; ++i) accents += "\xc3\xa9";
  auto r = PostJson(c, "/api/synth", {{"text", accents}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->body.find("at most"), std::string::npos) << r->body;
  // Festival past its time limit is stopped.
  ExpectError(PostJson(c, "/api/synth", {{"text", LongText(1900)}}), 503, "time limit");
  EXPECT_TRUE(WaitFor([] { return FestivalChildren() == 0; }, 5));
}

TEST(ServerSecurity, SynthesisStopsWhenTheClientGoesAway) {
  ServerOptions o = Options();
  o.synth_time_limit_s = 120;
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  const int port = server->port();
  const std::string body = json{{"text", LongText(1900)}}.dump();
  {
    Raw r(port);
    r.Send("POST /api/synth HTTP/1.1\r\n" + Host(port) +
           "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
           "\r\n\r\n" + body);
    ASSERT_TRUE(WaitFor([] { return FestivalChildren() > 0; }, 10));
  }  // the client gives up
  EXPECT_TRUE(WaitFor([] { return FestivalChildren() == 0; }, 5))
      << "festival went on for a client that was gone";
}

TEST(ServerSecurity, KeptResultsAreBoundedInBytes) {
  SynthLimits limits;
  limits.keep_bytes = 1;  // less than any result: only the newest stays
  SynthSession session(RebuiltDatabase(), pipeline::TestDir(), limits);
  auto store = store::OpenOrDie(RebuiltDatabase());
  const std::string take = store->ListTakes()->front().meta.id;
  int status = 0;
  SynthRequest request;
  request.take = take;
  auto first = session.Synthesize(request, status);
  ASSERT_TRUE(first.ok()) << first.message();
  auto second = session.Synthesize(request, status);
  ASSERT_TRUE(second.ok()) << second.message();
  EXPECT_EQ(session.Find((*first)["id"].get<int64_t>()), nullptr);
  EXPECT_NE(session.Find((*second)["id"].get<int64_t>()), nullptr);
}

TEST(ServerSecurity, OtherEmotionsArePreparedAfterAPrunedSearchAndRequestsGoFirst) {
  SynthLimits limits;
  limits.dense_pairs = 0;  // the pruned search, as for a whole capture day
  SynthSession session(RebuiltDatabase(), pipeline::TestDir(), limits);
  auto store = store::OpenOrDie(RebuiltDatabase());
  int status = 0;
  SynthRequest request;
  request.take = store->ListTakes()->front().meta.id;
  request.emotion = "neutral";
  auto first = session.Synthesize(request, status);
  ASSERT_TRUE(first.ok()) << first.message();
  EXPECT_EQ((*first)["timings"]["search"], "pruned");
  // Requests meanwhile are answered (the preparer yields between its steps).
  const int64_t id = (*first)["id"].get<int64_t>();
  for (int i = 0; i < 5; ++i) EXPECT_NE(session.Find(id), nullptr);
  ASSERT_TRUE(WaitFor([&] { return !session.preparing(); }, 30));
  EXPECT_GT(session.steps_prepared(), 0);
  // The phrase in another emotion is read off what was prepared.
  for (const char* emotion : {"happy", "sad"}) {
    SynthRequest again;
    again.from = id;
    again.emotion = emotion;
    auto other = session.Synthesize(again, status);
    ASSERT_TRUE(other.ok()) << other.message();
    EXPECT_EQ((*other)["timings"]["steps_computed"], 0) << emotion;
    ASSERT_TRUE(WaitFor([&] { return !session.preparing(); }, 30));
  }
}

TEST(ServerSecurity, EveryAnswerCarriesSecurityHeadersAndPagesAllowOnlyTheirOwnScripts) {
  const fs::path web = pipeline::TestDir() / "web";
  fs::create_directories(web / ".git");
  const std::string inline_script = "window.early = 1;";
  std::ofstream(web / "index.html")
      << "<!doctype html><script type=\"importmap\">{}</script><script>" << inline_script
      << "</script><script type=\"module\" src=\"/app.js\"></script>";
  std::ofstream(web / "app.js") << "export const x = 1;";
  std::ofstream(web / ".env") << "SECRET=1";
  std::ofstream(web / ".git" / "config") << "[core]";
  ServerOptions o = Options();
  o.web_root = web.string();
  auto server = StartOrDie(o);
  ASSERT_TRUE(server);
  httplib::Client c("127.0.0.1", server->port());
  for (const char* path : {"/", "/app.js", "/api/status", "/api/nothing", "/.env"}) {
    auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->get_header_value("X-Frame-Options"), "DENY") << path;
    EXPECT_EQ(r->get_header_value("X-Content-Type-Options"), "nosniff") << path;
    EXPECT_THAT(r->get_header_value("Content-Security-Policy"), HasSubstr("frame-ancestors 'none'"))
        << path;
  }
  // The page's policy: scripts from the server and its two inline ones by their hashes.
  const std::string policy = c.Get("/")->get_header_value("Content-Security-Policy");
  auto hash = [](const std::string& s) {
    const std::string hex = Sha256Hex(s.data(), s.size());
    std::string bytes;
    for (size_t i = 0; i < hex.size(); i += 2) {
      bytes += static_cast<char>(std::stoi(hex.substr(i, 2), nullptr, 16));
    }
    return "'sha256-" + EncodeBase64(bytes) + "'";
  };
  EXPECT_THAT(policy, HasSubstr("script-src 'self' " + hash("{}") + " " + hash(inline_script)))
      << policy;
  EXPECT_EQ(policy.find("unsafe-inline"), std::string::npos) << policy;
  EXPECT_EQ(policy.find("unsafe-eval"), std::string::npos) << policy;
  // No hidden files.
  for (const char* path : {"/.env", "/.git/config", "/%2Egit/config"}) {
    EXPECT_EQ(c.Get(path)->status, 404) << path;
  }
  // JSON means application/json, with or without parameters.
  ExpectError(c.Post("/api/record/stop", "{}", "application/jsonp"), 415, "application/json");
  ExpectError(c.Post("/api/record/stop", "{}", "application/json-seq"), 415, "application/json");
  EXPECT_NE(c.Post("/api/record/stop", "{}", "application/json; charset=utf-8")->status, 415);
}

// A free loopback port (bound and let go: a server started right after gets it).
int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a);
  socklen_t size = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &size);
  close(fd);
  return ntohs(a.sin_port);
}

TEST(ServerSecurity, TheTokenComesFromAFileOrTheEnvironment) {
  const fs::path dir = pipeline::TestDir();
  const fs::path file = dir / "token";
  std::ofstream(file) << "0123456789abcdefTOKEN\n";
  for (const bool from_file : {true, false}) {
    const int port = FreePort();
    std::vector<std::string> args = {"serve",
                                     "--db",
                                     RebuiltDatabase(),
                                     "--device",
                                     "none",
                                     "--port",
                                     std::to_string(port),
                                     "--seconds",
                                     "3"};
    if (from_file) {
      args.insert(args.end(), {"--token-file", file.string()});
    } else {
      setenv("EFASE_TOKEN", "0123456789abcdefTOKEN", 1);
    }
    testing::CommandRun run;
    std::thread serve([&] { run = testing::Efase(args); });
    httplib::Client c("127.0.0.1", port);
    ASSERT_TRUE(WaitFor([&] { return static_cast<bool>(c.Get("/api/status")); }, 5));
    EXPECT_EQ(c.Get("/api/status")->status, 401);
    c.set_bearer_token_auth("0123456789abcdefTOKEN");
    EXPECT_EQ(c.Get("/api/status")->status, 200);
    serve.join();
    unsetenv("EFASE_TOKEN");
    EXPECT_EQ(run.exit_code, 0) << run.err;
    EXPECT_EQ(run.err.find("visible"), std::string::npos) << run.err;
  }
  // On the command line it works, with a warning.
  const testing::CommandRun shown = testing::Efase({"serve",
                                                    "--db",
                                                    RebuiltDatabase(),
                                                    "--device",
                                                    "none",
                                                    "--port",
                                                    "0",
                                                    "--token",
                                                    "0123456789abcdefTOKEN",
                                                    "--seconds",
                                                    "0.5"});
  EXPECT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_THAT(shown.err, HasSubstr("visible to every user")) << shown.err;
  const testing::CommandRun missing =
      testing::Efase({"serve", "--db", RebuiltDatabase(), "--token-file", (dir / "none").string()});
  testing::ExpectOneErrorLine(missing, "--token-file");
}

}  // namespace
}  // namespace efase::preview
