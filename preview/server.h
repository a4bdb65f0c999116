#pragma once

// The stage server (`efase serve`): an HTTP server on one database with a JSON API over the
// modules, a live event stream (Server-Sent Events at /api/events) and the browser UI's static
// files (preview/web/). Handlers are thin: they parse the request, call a module function and
// serialize its result; long work (ingest, rebuild) runs as background jobs (jobs.h).
//
// Security (docs/http-api.md has the whole list): it binds to 127.0.0.1 unless
// told otherwise, and any other address needs a token,
// which every request must then carry (an "Authorization: Bearer TOKEN" header, a "token" query
// parameter, or the cookie the server sets when a page is opened with ?token=); without a token
// only requests addressed to a loopback name are answered (no DNS rebinding); a POST must be
// JSON (so another site's page cannot post to it without asking), with its length announced
// and within the limit (411, 413); only files inside the UI folder are served; malformed JSON
// gets a 400 with a message. Every request is bounded while it is read (header size, fields and
// time; body size for any method and encoding; connections per address and in all), handlers
// run on a pool while reading, writing and event streams hold no thread (http.h); every answer
// carries security headers, and pages a Content-Security-Policy that allows only their own
// scripts. The API is listed in docs/http-api.md.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "base/status.h"

namespace efase::preview {

struct ServerOptions {
  std::string db;                           // the motion database (must exist)
  std::string device = "sim";               // the stage device: sim, tcp://A.B.C.D:PORT or none
  std::string bind = "127.0.0.1";           // numeric IPv4 address
  int port = 8080;                          // 0: any free port (Server::port() tells)
  std::string token;                        // required when `bind` is not a loopback address
  std::string web_root;                     // the UI folder; empty: the one built in (preview/web)
  size_t max_body_bytes = size_t{1} << 20;  // request bodies (JSON)
  size_t event_queue_bytes = size_t{4} << 20;  // per event-stream client
  int threads = 48;  // requests handled at once (reading, writing and event streams hold none)
  // A request's header must arrive within this (from the connection's first byte, or the end
  // of its last answer), its body within 3 times it; seconds.
  double request_timeout_s = 10;
  int max_connections = 4096;             // open at once
  int max_connections_per_address = 256;  // open at once from one client address
  double synth_time_limit_s = 30;         // each Festival process of a synthesis request
  size_t max_synth_text_chars = 2000;     // the text a synthesis request speaks or aligns
  uint64_t seed = 1;                      // the simulated stage's sentence
  // The reference camera (StageOptions): none, sim or /dev/videoN, and what to ask it for.
  std::string camera = "none";
  std::string camera_format = "auto";
  int camera_width = 640;
  int camera_height = 480;
  double camera_fps = 30;
  std::string trigger = "none";  // the record trigger (StageOptions): none, sim or usb:VID:PID

  // Errors name the option: a non-numeric address, a port out of range, a non-loopback address
  // without a token, a token with characters outside [A-Za-z0-9._~-], no database, limits ≤ 0.
  Status Check() const;
};

class Server {
 public:
  // Opens the database, starts the device and binds; serves on a thread of its own once it
  // returns. Errors: Check(), a database that is missing or not an efase database, the device,
  // an address in use.
  static Result<std::unique_ptr<Server>> Start(const ServerOptions& options);
  ~Server();  // Stop()
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const;
  // http://ADDRESS:PORT/ (with ?token=... when there is a token).
  std::string url() const;
  // Ends the event streams, stops accepting and waits for the running requests; idempotent.
  void Stop();

 private:
  struct State;
  explicit Server(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

// The UI folder compiled in (the source tree's preview/web).
std::string DefaultWebRoot();

namespace http {
class Response;
}
// The headers every answer carries: no content sniffing, no framing by any page, no referrer,
// and a Content-Security-Policy (a page's own is set where it is served; any other answer gets
// one that allows nothing).
void AddSecurityHeaders(http::Response& res);

}  // namespace efase::preview
