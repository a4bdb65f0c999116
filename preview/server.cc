#include "preview/server.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include "align/phone_set.h"
#include "base/sha256.h"
#include "base/text.h"
#include "preview/animator_routes.h"
#include "preview/change_feed.h"
#include "preview/editor_routes.h"
#include "preview/events.h"
#include "preview/face_routes.h"
#include "preview/http_common.h"
#include "preview/jobs.h"
#include "preview/map_cache.h"
#include "preview/rebuild_job.h"
#include "preview/stage.h"
#include "preview/synth_session.h"
#include "preview/video_routes.h"

#include "pipeline/importer.h"
#include "pipeline/reports.h"
#include "store/store.h"

#ifndef EFASE_WEB_ROOT
#define EFASE_WEB_ROOT "preview/web"
#endif

namespace efase::preview {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

bool IsLoopback(const std::string& address) {
  in_addr a{};
  return inet_pton(AF_INET, address.c_str(), &a) == 1 && (ntohl(a.s_addr) >> 24) == 127;
}

bool TokenCharacters(const std::string& t) {
  return !t.empty() && std::all_of(t.begin(), t.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '~' ||
           c == '-';
  });
}

// Compares without an early exit, so the time taken says nothing about the token.
bool SameToken(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

std::string CookieToken(const http::Request& req) {
  const std::string cookies = req.get_header_value("Cookie");
  const std::string key = "efase_token=";
  size_t at = 0;
  while ((at = cookies.find(key, at)) != std::string::npos) {
    if (at == 0 || cookies[at - 1] == ' ' || cookies[at - 1] == ';') {
      const size_t start = at + key.size();
      return cookies.substr(start, cookies.find(';', start) - start);
    }
    at += key.size();
  }
  return "";
}

std::string ContentType(const fs::path& p) {
  static const std::map<std::string, std::string> types = {
      {".html", "text/html; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".json", "application/json"},
      {".png", "image/png"},
      {".svg", "image/svg+xml"},
      {".wav", "audio/wav"},
      {".ico", "image/x-icon"},
      {".map", "application/json"}};
  auto it = types.find(p.extension().string());
  return it == types.end() ? "application/octet-stream" : it->second;
}

// The bytes of a hex digest.
std::string HexBytes(const std::string& hex) {
  std::string out;
  for (size_t i = 0; i + 1 < hex.size(); i += 2) {
    out += static_cast<char>(std::stoi(hex.substr(i, 2), nullptr, 16));
  }
  return out;
}

// The Content-Security-Policy of a page: scripts only from this server and the page's own
// inline scripts (its import map, an early fetch) by their SHA-256, so that a script that
// reaches the page any other way (markup built from data) does not run; no plugins, no
// framing, no form posts elsewhere.
std::string PagePolicy(const std::string& html) {
  std::string scripts = "'self'";
  size_t at = 0;
  while ((at = html.find("<script", at)) != std::string::npos) {
    const size_t open_end = html.find('>', at);
    if (open_end == std::string::npos) break;
    const size_t close = html.find("</script>", open_end);
    if (close == std::string::npos) break;
    const std::string tag = html.substr(at, open_end - at);
    if (tag.find(" src=") == std::string::npos) {
      const std::string body = html.substr(open_end + 1, close - open_end - 1);
      scripts += " 'sha256-" + EncodeBase64(HexBytes(Sha256Hex(body.data(), body.size()))) + "'";
    }
    at = close;
  }
  return "default-src 'self'; script-src " + scripts +
         "; style-src 'self'; img-src 'self' data: blob:; media-src 'self' blob:; "
         "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
         "frame-ancestors 'none'";
}

}  // namespace

void AddSecurityHeaders(http::Response& res) {
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("X-Frame-Options", "DENY");
  res.set_header("Referrer-Policy", "no-referrer");
  res.set_header("Cross-Origin-Resource-Policy", "same-origin");
  if (res.get_header_value("Content-Security-Policy").empty()) {
    res.set_header("Content-Security-Policy", "default-src 'none'; frame-ancestors 'none'");
  }
}

std::string DefaultWebRoot() { return EFASE_WEB_ROOT; }

Status ServerOptions::Check() const {
  in_addr a{};
  if (inet_pton(AF_INET, bind.c_str(), &a) != 1) {
    return Status::Error("--bind " + bind + ": expected a numeric IPv4 address");
  }
  if (port < 0 || port > 65535)
    return Status::Error("--port " + std::to_string(port) + ": expected 0 to 65535");
  if (!token.empty() && !TokenCharacters(token)) {
    return Status::Error("--token: use letters, digits and . _ ~ - only");
  }
  if (!IsLoopback(bind) && token.size() < 16) {
    return Status::Error("--bind " + bind +
                         ": an address other than loopback needs --token (16 characters or more)");
  }
  if (db.empty()) return Status::Error("--db: give the database file");
  if (max_body_bytes == 0 || event_queue_bytes == 0 || threads < 4 || !(request_timeout_s > 0) ||
      max_connections < 1 || max_connections_per_address < 1 || !(synth_time_limit_s > 0) ||
      max_synth_text_chars == 0) {
    return Status::Error("server limits must be positive (threads at least 4)");
  }
  return Status::Ok();
}

struct Server::State {
  ServerOptions options;
  fs::path web_root;
  EventHub hub;
  std::unique_ptr<Jobs> jobs;
  std::unique_ptr<Stage> stage;
  std::shared_ptr<http::Router> routes = std::make_shared<http::Router>();
  std::unique_ptr<http::HttpServer> http;
  int port = 0;
  std::atomic<bool> stopped{false};

  std::unique_ptr<SynthSession> synthesis;
  std::unique_ptr<MapCache> maps;
  std::unique_ptr<VideoCache> videos;
  std::unique_ptr<FaceRigCache> rigs;
  std::unique_ptr<ChangeFeed> changes;  // other processes' writes, published to the pages

  explicit State(const ServerOptions& o) : options(o), hub(o.event_queue_bytes) {}

  std::unique_ptr<store::Store> OpenStore() const { return preview::OpenStore(options.db); }
  void Routes();
  // The routes by what they serve: the stage and its jobs, the stored takes, recording, the
  // motion database.
  void StageRoutes(http::Router& http);
  void TakeRoutes(http::Router& http);
  void RecordRoutes(http::Router& http);
  void DatabaseRoutes(http::Router& http);
  // Whether a request may go on to its handler; otherwise the answer is set.
  bool Admit(const http::Request& req, http::Response& res) const;
  void ServeStatic(const http::Request& req, http::Response& res);
  void Events(const http::Request& req, http::Response& res);
};

bool Server::State::Admit(const http::Request& req, http::Response& res) const {
  const std::string& token = options.token;
  if (token.empty()) {
    // Loopback without a token: only requests addressed to this server by a loopback name, so
    // that a page from elsewhere cannot reach it through DNS rebinding.
    const std::string host = req.get_header_value("Host");
    const std::string p = ":" + std::to_string(port);
    if (host != "127.0.0.1" + p && host != "localhost" + p && host != "[::1]" + p &&
        host != options.bind + p) {
      SendError(res, 403, "Host \"" + host + "\": not this server's address");
      return false;
    }
  } else {
    std::string given;
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) == 0) given = auth.substr(7);
    if (given.empty() && req.has_param("token")) given = req.get_param_value("token");
    if (given.empty()) given = CookieToken(req);
    if (!SameToken(given, token)) {
      SendError(res, 401, "this server needs its token (Authorization: Bearer TOKEN, or ?token=)");
      return false;
    }
    if (req.has_param("token")) {
      res.set_header("Set-Cookie", "efase_token=" + token + "; Path=/; HttpOnly; SameSite=Strict");
    }
  }
  // A POST announces its length (the pages always do; chunks are refused); the transport holds
  // every body of any method to the limit while it reads it.
  if (req.method == "POST" &&
      (!req.has_header("Content-Length") || req.has_header("Transfer-Encoding"))) {
    SendError(res, 411, "a POST needs its Content-Length");
    return false;
  }
  return true;
}

void Server::State::ServeStatic(const http::Request& req, http::Response& res) {
  std::string path = req.path;
  if (path.empty() || path.back() == '/') path += "index.html";
  // Only plain relative paths inside the UI folder: no "..", no backslashes, no NUL.
  const fs::path rel = fs::path(path.substr(1)).lexically_normal();
  if (path.find('\0') != std::string::npos || path.find('\\') != std::string::npos || rel.empty() ||
      rel.is_absolute() || *rel.begin() == "..") {
    SendError(res, 404, "not found");
    return;
  }
  // No hidden files or folders (.git, .env, an editor's backup).
  for (const fs::path& part : rel) {
    if (part.string().rfind('.', 0) == 0) {
      SendError(res, 404, "not found: " + req.path);
      return;
    }
  }
  std::error_code ec;
  const fs::path file = fs::weakly_canonical(web_root / rel, ec);
  const std::string root = web_root.string() + "/";
  if (ec || file.string().compare(0, root.size(), root) != 0 || !fs::is_regular_file(file, ec)) {
    SendError(res, 404, "not found: " + req.path);
    return;
  }
  res.set_header("Cache-Control", "no-cache");
  std::string bytes = ReadFileBytes(file.string());
  if (file.extension() == ".html") res.set_header("Content-Security-Policy", PagePolicy(bytes));
  SendBody(res, std::move(bytes), ContentType(file));
}

void Server::State::Events(const http::Request& req, http::Response& res) {
  std::vector<std::string> names;
  if (req.has_param("names")) {
    std::stringstream ss(req.get_param_value("names"));
    for (std::string n; std::getline(ss, n, ',');) {
      if (!n.empty()) names.push_back(n);
    }
  }
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");
  // The transport writes the events as they come, without holding a worker.
  res.set_event_stream(hub.Subscribe(names));
}

namespace {

// The tags of a take to record from a request body: id (letters, digits, . _ -), sentence,
// text, actor, session, notes, emotion.
RecordRequest RecordRequestOf(const json& body, bool id_required) {
  RecordRequest r;
  r.meta.id = StringField(body, "id", id_required);
  if (!r.meta.id.empty()) {
    if (Status st = devices::CheckIdentifier("id", r.meta.id); !st.ok()) {
      throw HttpError{400, st.message()};
    }
  }
  r.meta.sentence_id = StringField(body, "sentence");
  if (!r.meta.sentence_id.empty()) {
    if (Status st = devices::CheckIdentifier("sentence", r.meta.sentence_id); !st.ok()) {
      throw HttpError{400, st.message()};
    }
  }
  r.meta.text = StringField(body, "text");
  r.meta.actor = StringField(body, "actor");
  r.meta.session = StringField(body, "session");
  r.notes = StringField(body, "notes");
  if (const std::string e = StringField(body, "emotion"); !e.empty()) {
    auto emotion = devices::ParseEmotion(e);
    if (!emotion.ok()) throw HttpError{400, "emotion: " + emotion.message()};
    r.meta.emotion = emotion.value();
  }
  return r;
}

}  // namespace

void Server::State::StageRoutes(http::Router& http) {
  http.Get("/api/status", Wrap([this](const http::Request&, http::Response& res) {
             json s = stage->Report();
             s["db"] = store::Store::Redacted(options.db);
             s["jobs"] = jobs->List();
             SendJson(res, s);
           }));
  http.Get("/api/layout", Wrap([this](const http::Request&, http::Response& res) {
             SendJson(res, stage->Layout());
           }));
  http.Get("/api/events",
           [this](const http::Request& req, http::Response& res) { Events(req, res); });
  http.Get("/api/jobs", Wrap([this](const http::Request&, http::Response& res) {
             SendJson(res, jobs->List());
           }));
}

void Server::State::TakeRoutes(http::Router& http) {
  http.Get("/api/takes", Wrap([this](const http::Request&, http::Response& res) {
             auto store = OpenStore();
             SendJson(res, OrHttp(pipeline::TakesJson(*store), 500));
           }));
  http.Get(TakeRoute(""), Wrap([this](const http::Request& req, http::Response& res) {
             auto store = OpenStore();
             const std::string id = TakeId(req);
             RequireTake(*store, id);
             store::LoadParts parts;
             parts.raw = parts.clean = parts.poses = parts.attachments = false;
             const store::TakeRecord t = OrHttp(store->LoadTake(id, parts), 500);
             json out;
             for (const store::TakeSummary& s : OrHttp(store->ListTakes(), 500)) {
               if (s.meta.id == id) out = pipeline::TakeJson(s);
             }
             out["raw_markers"] = t.raw_layout.names;
             auto layout = OrHttp(store->Layout(), 500);
             out["clean_markers"] = layout ? json(layout->names) : json::array();
             json log = json::array();
             for (const store::LogEntry& e : t.log)
               log.push_back({{"step", e.step}, {"message", e.message}});
             out["log"] = log;
             SendJson(res, out);
           }));
  http.Get(TakeRoute("/frames"), Wrap([this](const http::Request& req, http::Response& res) {
             auto store = OpenStore();
             const std::string id = TakeId(req);
             RequireTake(*store, id);
             const std::string stage_name =
                 req.has_param("stage") ? req.get_param_value("stage") : "clean";
             if (stage_name != "clean" && stage_name != "raw") {
               throw HttpError{400, "stage " + stage_name + ": expected clean or raw"};
             }
             const devices::Take take =
                 OrHttp(pipeline::ExportTake(*store, id, stage_name == "clean"), 409);
             SendFrames(res, take.xyz.data(), take.xyz.size(), take.markers(), take.meta.rate_hz);
           }));
  http.Get(TakeRoute("/audio"), Wrap([this](const http::Request& req, http::Response& res) {
             auto store = OpenStore();
             const std::string id = TakeId(req);
             RequireTake(*store, id);
             store::LoadParts parts;
             parts.raw = parts.clean = parts.poses = false;
             const store::TakeRecord t = OrHttp(store->LoadTake(id, parts), 500);
             for (const store::Attachment& a : t.attachments) {
               if (a.kind == store::AttachmentKind::kAudio) {
                 res.set_content(std::string(a.bytes.begin(), a.bytes.end()), "audio/wav");
                 return;
               }
             }
             throw HttpError{404, "take \"" + id + "\" has no audio"};
           }));
}

void Server::State::RecordRoutes(http::Router& http) {
  http.Get("/api/recordings", Wrap([this](const http::Request&, http::Response& res) {
             auto store = OpenStore();
             SendJson(res, OrHttp(pipeline::RecordingsJson(*store), 500));
           }));
  http.Post("/api/record/start", Wrap([this](const http::Request& req, http::Response& res) {
              const RecordRequest r = RecordRequestOf(ParseBody(req), true);
              Result<json> started = stage->StartRecording(r);
              if (!started.ok()) throw HttpError{409, started.message()};
              SendJson(res, started.value());
            }));
  http.Post("/api/record/arm", Wrap([this](const http::Request& req, http::Response& res) {
              const RecordRequest r = RecordRequestOf(ParseBody(req), false);
              stage->Arm(r);
              SendJson(res, {{"armed", r.meta.id}});
            }));
  http.Post("/api/record/stop", Wrap([this](const http::Request& req, http::Response& res) {
              (void)ParseBody(req);  // no fields, but JSON like every post
              Result<json> stopped = stage->StopRecording();
              if (!stopped.ok()) throw HttpError{409, stopped.message()};
              SendJson(res, stopped.value());
            }));
}

void Server::State::DatabaseRoutes(http::Router& http) {
  http.Get("/api/db/stats", Wrap([this](const http::Request&, http::Response& res) {
             auto store = OpenStore();
             SendJson(res, OrHttp(pipeline::StatsJson(*store), 500));
           }));
  http.Get("/api/db/nodes", Wrap([this](const http::Request& req, http::Response& res) {
             const std::string phone = req.get_param_value("phoneme");
             if (!phone.empty() && !align::IsPhoneLabel(phone)) {
               throw HttpError{
                   400,
                   "phoneme " + phone +
                       ": not a phone of Festival's US English set, nor a non-speech label"};
             }
             auto store = OpenStore();
             SendJson(res, OrHttp(pipeline::NodesJson(*store, phone), 500));
           }));
  http.Post("/api/db/rebuild", Wrap([this](const http::Request& req, http::Response& res) {
              const json body = ParseBody(req);
              if (body.contains("full") && !body["full"].is_boolean()) {
                throw HttpError{400, "full: expected true or false"};
              }
              const bool full = body.value("full", false);
              if (jobs->Pending("rebuild"))
                throw HttpError{409, "a rebuild is already queued or running"};
              const int64_t id =
                  SubmitRebuild(*jobs, options.db, full, full ? "full" : "incremental");
              SendJson(res, {{"job", id}}, 202);
            }));
}

void Server::State::Routes() {
  http::Router& http = *routes;
  StageRoutes(http);
  TakeRoutes(http);
  RecordRoutes(http);
  DatabaseRoutes(http);
  AddEditorRoutes(http, {options.db, &hub, jobs.get()});
  const AnimatorContext animator{options.db, &hub, jobs.get(), maps.get(), synthesis.get()};
  AddMapRoutes(http, animator);
  AddSynthRoutes(http, animator);
  AddVideoRoutes(http, {options.db, stage.get(), videos.get()});
  AddFaceRoutes(http, {options.db, rigs.get(), synthesis.get()});
  http.Get(R"(/api/.*)", [](const http::Request& req, http::Response& res) {
    SendError(res, 404, "no such endpoint: GET " + req.path);
  });
  http.Get(R"(/.*)",
           [this](const http::Request& req, http::Response& res) { ServeStatic(req, res); });
}

Server::Server(std::unique_ptr<State> state) : state_(std::move(state)) {}

Server::~Server() { Stop(); }

Result<std::unique_ptr<Server>> Server::Start(const ServerOptions& options) {
  EFASE_RETURN_IF_ERROR(options.Check());
  if (!store::Store::IsServer(options.db) && !fs::exists(options.db)) {
    return Status::Error(options.db + ": no such database");  // a file: nothing to hide
  }
  {
    auto store = store::Store::Open(options.db);
    if (!store.ok()) return store.status();
  }
  auto state = std::make_unique<State>(options);
  State& s = *state;
  std::error_code ec;
  s.web_root =
      fs::weakly_canonical(options.web_root.empty() ? DefaultWebRoot() : options.web_root, ec);
  if (ec || !fs::is_directory(s.web_root)) {
    return Status::Error("the UI folder " + s.web_root.string() + " is missing");
  }
  SynthLimits synth_limits;
  synth_limits.festival_time_limit_s = options.synth_time_limit_s;
  synth_limits.max_text_chars = options.max_synth_text_chars;
  s.synthesis = std::make_unique<SynthSession>(options.db, fs::temp_directory_path(), synth_limits);
  s.maps = std::make_unique<MapCache>(options.db);
  s.videos = std::make_unique<VideoCache>();
  s.rigs = std::make_unique<FaceRigCache>();
  s.jobs = std::make_unique<Jobs>(s.hub);
  StageOptions so;
  so.db = options.db;
  so.device = options.device;
  so.seed = options.seed;
  so.camera = options.camera;
  so.camera_format = options.camera_format;
  so.camera_width = options.camera_width;
  so.camera_height = options.camera_height;
  so.camera_fps = options.camera_fps;
  so.trigger = options.trigger;
  auto stage = Stage::Open(so, s.hub, *s.jobs);
  if (!stage.ok()) return stage.status();
  s.stage = std::move(stage).value();

  s.Routes();
  http::HttpLimits limits;
  limits.max_body_bytes = options.max_body_bytes;
  limits.workers = options.threads;
  limits.header_timeout_s = options.request_timeout_s;
  limits.body_timeout_s = 3 * options.request_timeout_s;
  limits.max_connections = options.max_connections;
  limits.max_connections_per_address = options.max_connections_per_address;
  State* sp = state.get();
  auto server = http::HttpServer::Bind(
      options.bind,
      options.port,
      limits,
      s.routes,
      [sp](const http::Request& req, http::Response& res) { return sp->Admit(req, res); },
      [](const http::Request&, http::Response& res) { AddSecurityHeaders(res); });
  if (!server.ok()) return server.status();
  s.http = std::move(server).value();
  s.port = s.http->port();
  s.http->Serve();
  s.changes = std::make_unique<ChangeFeed>(
      options.db, s.hub, [sp](const std::string& phone) { sp->maps->Drop(phone); });
  return std::unique_ptr<Server>(new Server(std::move(state)));
}

int Server::port() const { return state_->port; }

std::string Server::url() const {
  std::string u = "http://" + state_->options.bind + ":" + std::to_string(state_->port) + "/";
  if (!state_->options.token.empty()) u += "?token=" + state_->options.token;
  return u;
}

void Server::Stop() {
  State& s = *state_;
  if (s.stopped.exchange(true)) return;
  s.changes.reset();
  s.hub.Close();  // event streams end, so their connections let go
  if (s.http) s.http->Stop();
  s.stage.reset();
  s.jobs.reset();
  s.synthesis.reset();
}

}  // namespace efase::preview
