#pragma once

// The stage server's HTTP/1.1 transport (internal to preview/): requests and answers as the
// route files see them, a router by method and path pattern, and a server that reads and writes
// every connection on one event-driven I/O thread (Boost.Asio and Boost.Beast's parser, inside
// http_server.cc) and runs handlers on a bounded pool of workers. A connection holds a worker
// only while its handler runs: reading a request, writing an answer and serving an event stream
// hold none. Everything a client sends is bounded while it is read (see HttpLimits); request
// bodies come with a Content-Length (chunked requests are refused, 411). A GET's
// answer honours one byte range (`Range: bytes=A-B`, `A-`, `-N`); a request for several ranges
// gets the whole body, as HTTP allows.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <regex>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/status.h"

namespace efase::preview {
class Subscription;
}

namespace efase::preview::http {

class Request {
 public:
  std::string method;  // as sent ("GET", "POST", ...)
  std::string target;  // as sent: path and query
  std::string path;    // percent-decoded, valid UTF-8
  std::string body;
  std::string remote_address;  // the client's numeric address
  // The groups of the route's pattern that matched `path` (0: the whole path).
  std::vector<std::string> matches;
  // Query parameters, percent-decoded ('+' is a space), valid UTF-8; a name may repeat.
  std::multimap<std::string, std::string> params;
  // Header fields in the order sent (names as sent, values trimmed).
  std::vector<std::pair<std::string, std::string>> headers;

  bool has_header(std::string_view name) const;               // names compare without case
  std::string get_header_value(std::string_view name) const;  // the first one; "" when absent
  bool has_param(const std::string& name) const;
  std::string get_param_value(const std::string& name) const;  // the first one; "" when absent
  // True once the client has closed its side of the connection (it will not read the answer):
  // long handlers ask, to stop work nobody waits for. Thread-safe.
  bool client_gone() const;

  std::function<bool()> gone_probe;  // set by the server
};

class Response {
 public:
  int status = 200;
  // Header fields to send; set_header replaces a field of the same name (without case).
  std::vector<std::pair<std::string, std::string>> headers;

  void set_header(const std::string& name, const std::string& value);
  std::string get_header_value(std::string_view name) const;
  // The answer's body and its Content-Type.
  void set_content(std::string body, const std::string& type);
  // A body shared with its owner (`data` keeps it alive: e.g. an aliasing pointer into a cached
  // view), sent without a copy.
  void set_shared_content(std::shared_ptr<const char> data, size_t size, const std::string& type);
  // The answer is a Server-Sent Events stream of `subscription`'s events (text/event-stream,
  // chunked), until the subscription or the connection ends.
  void set_event_stream(std::shared_ptr<Subscription> subscription);

  std::string_view body() const { return {data_.get(), size_}; }
  const std::shared_ptr<const char>& data() const { return data_; }
  size_t size() const { return size_; }
  const std::shared_ptr<Subscription>& event_stream() const { return events_; }

 private:
  std::shared_ptr<const char> data_;
  size_t size_ = 0;
  std::shared_ptr<Subscription> events_;
};

using Handler = std::function<void(const Request&, Response&)>;

// Routes by method and a regular expression that must match the whole decoded path; the first
// route added that matches is taken. HEAD is answered by the GET route, without its body.
class Router {
 public:
  void Get(const std::string& pattern, Handler handler);
  void Post(const std::string& pattern, Handler handler);
  void Put(const std::string& pattern, Handler handler);
  void Delete(const std::string& pattern, Handler handler);
  // Runs the route of `req` (filling req.matches); false when no route matches.
  bool Dispatch(Request& req, Response& res) const;
  // Whether some route matches the path in another method (for 405).
  bool PathKnown(const std::string& path) const;

 private:
  struct Route {
    std::string method;
    std::regex pattern;
    Handler handler;
  };
  std::vector<Route> routes_;
};

struct HttpLimits {
  size_t max_header_bytes = size_t{16} << 10;  // the request line and header fields together
  int max_header_fields = 100;
  size_t max_body_bytes = size_t{1} << 20;  // any method, with a Content-Length (chunks: 411)
  size_t max_body_bytes_in_flight = size_t{64} << 20;  // bodies being read, over all clients
  double header_timeout_s = 10;  // from a connection's first byte (or its last answer) to the
                                 // end of the next request's header, idle time included
  double body_timeout_s = 30;    // to read a whole body
  double write_timeout_s = 10;   // for each piece written (256 KiB); a client that stops
                                 // reading is dropped
  double keep_alive_s = 15;      // an event stream's comment when nothing else was sent
  int max_connections = 4096;    // open at once, over all clients
  int max_connections_per_address = 256;  // open at once from one client address
  int max_event_streams = 2048;           // event streams open at once
  int workers = 48;                       // handlers running at once
  int max_queued_requests = 1024;         // waiting for a worker; more: 503
};

struct HttpCounters {
  int64_t connections_open = 0;
  int64_t connections_refused = 0;  // over a connection limit
  int64_t event_streams = 0;        // open now
  int64_t requests = 0;
  int64_t timeouts = 0;  // connections dropped for a deadline
  int64_t rejected = 0;  // requests answered 4xx/5xx by the transport (limits, malformed)
};

class HttpServer {
 public:
  // Called on the I/O thread when a request's header is read, before its body: false refuses it
  // with the answer it set (the connection is then closed if a body was announced).
  using Admit = std::function<bool(const Request&, Response&)>;
  // Called on every answer before it is sent (the transport's own included): security headers.
  using Finish = std::function<void(const Request&, Response&)>;

  // Binds `address` (numeric IPv4) and `port` (0: any free port) to serve `router` once Serve
  // is called.
  static Result<std::unique_ptr<HttpServer>> Bind(const std::string& address,
                                                  int port,
                                                  const HttpLimits& limits,
                                                  std::shared_ptr<const Router> router,
                                                  Admit admit,
                                                  Finish finish);
  virtual ~HttpServer() = default;
  virtual int port() const = 0;
  // Starts accepting, on a thread of the server's own.
  virtual void Serve() = 0;
  // Stops accepting, closes every connection and waits for running handlers; idempotent.
  virtual void Stop() = 0;
  virtual HttpCounters counters() const = 0;
};

// The text of requests (http_text.cc, free of the transport's headers):
// `s` with %XX decoded (and '+' as a space when `plus_is_space`); false when an escape is bad.
bool PercentDecode(std::string_view s, bool plus_is_space, std::string& out);
// A request target split into its decoded path and query parameters; "" when it is an absolute
// path whose path and every name and value are percent-encoded UTF-8, else what is wrong.
std::string DecodeTarget(std::string_view target,
                         std::string& path,
                         std::multimap<std::string, std::string>& params);
// What a Range header asks of a body of `size` bytes: the whole body (no header, one that is
// not a single well-formed byte range, or several ranges), bytes first..last (inclusive; within
// the body), or a range beyond it.
struct ByteRange {
  enum Kind { kWhole, kPart, kUnsatisfiable } kind = kWhole;
  size_t first = 0, last = 0;
};
ByteRange ParseByteRange(std::string_view header, size_t size);

}  // namespace efase::preview::http
