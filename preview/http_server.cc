// The stage server's transport: one I/O thread runs every connection with Boost.Asio (accepting,
// reading with Beast's HTTP/1.1 parser under size limits and deadlines, writing answers and
// event streams); handlers run on a pool of workers. The heavy Boost headers stay in this file.

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <future>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <unordered_map>
#include <utility>  // before Asio: its awaitable.hpp uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/socket.h>

#include "base/text.h"
#include "preview/events.h"
#include "preview/http.h"

namespace efase::preview::http {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace bhttp = boost::beast::http;
using tcp = asio::ip::tcp;
using boost::system::error_code;

// ---- Request, Response, Router ----------------------------------------------------------------

namespace {

bool SameName(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

}  // namespace

bool Request::has_header(std::string_view name) const {
  return std::any_of(
      headers.begin(), headers.end(), [&](const auto& h) { return SameName(h.first, name); });
}

std::string Request::get_header_value(std::string_view name) const {
  for (const auto& [n, v] : headers) {
    if (SameName(n, name)) return v;
  }
  return "";
}

bool Request::has_param(const std::string& name) const { return params.count(name) > 0; }

std::string Request::get_param_value(const std::string& name) const {
  auto it = params.find(name);
  return it == params.end() ? "" : it->second;
}

bool Request::client_gone() const { return gone_probe && gone_probe(); }

void Response::set_header(const std::string& name, const std::string& value) {
  for (auto& h : headers) {
    if (SameName(h.first, name)) {
      h.second = value;
      return;
    }
  }
  headers.emplace_back(name, value);
}

std::string Response::get_header_value(std::string_view name) const {
  for (const auto& [n, v] : headers) {
    if (SameName(n, name)) return v;
  }
  return "";
}

void Response::set_content(std::string body, const std::string& type) {
  auto owner = std::make_shared<const std::string>(std::move(body));
  size_ = owner->size();
  data_ = std::shared_ptr<const char>(owner, owner->data());
  set_header("Content-Type", type);
}

void Response::set_shared_content(std::shared_ptr<const char> data,
                                  size_t size,
                                  const std::string& type) {
  data_ = std::move(data);
  size_ = size;
  set_header("Content-Type", type);
}

void Response::set_event_stream(std::shared_ptr<Subscription> subscription) {
  events_ = std::move(subscription);
  data_.reset();
  size_ = 0;
  set_header("Content-Type", "text/event-stream");
}

void Router::Get(const std::string& pattern, Handler handler) {
  routes_.push_back({"GET", std::regex(pattern), std::move(handler)});
}
void Router::Post(const std::string& pattern, Handler handler) {
  routes_.push_back({"POST", std::regex(pattern), std::move(handler)});
}
void Router::Put(const std::string& pattern, Handler handler) {
  routes_.push_back({"PUT", std::regex(pattern), std::move(handler)});
}
void Router::Delete(const std::string& pattern, Handler handler) {
  routes_.push_back({"DELETE", std::regex(pattern), std::move(handler)});
}

bool Router::Dispatch(Request& req, Response& res) const {
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  for (const Route& r : routes_) {
    if (r.method != method) continue;
    std::smatch m;
    if (!std::regex_match(req.path, m, r.pattern)) continue;
    req.matches.assign(m.begin(), m.end());
    r.handler(req, res);
    return true;
  }
  return false;
}

bool Router::PathKnown(const std::string& path) const {
  return std::any_of(routes_.begin(), routes_.end(), [&](const Route& r) {
    return std::regex_match(path, r.pattern);
  });
}

// ---- the server -------------------------------------------------------------------------------

namespace {

using Clock = std::chrono::steady_clock;

std::chrono::steady_clock::duration Seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

const char* Reason(int status) {
  static const std::unordered_map<int, const char*> reasons = {
      {200, "OK"},
      {201, "Created"},
      {202, "Accepted"},
      {204, "No Content"},
      {206, "Partial Content"},
      {400, "Bad Request"},
      {401, "Unauthorized"},
      {403, "Forbidden"},
      {404, "Not Found"},
      {405, "Method Not Allowed"},
      {409, "Conflict"},
      {411, "Length Required"},
      {413, "Content Too Large"},
      {415, "Unsupported Media Type"},
      {416, "Range Not Satisfiable"},
      {417, "Expectation Failed"},
      {422, "Unprocessable Content"},
      {431, "Request Header Fields Too Large"},
      {500, "Internal Server Error"},
      {503, "Service Unavailable"}};
  auto it = reasons.find(status);
  return it == reasons.end() ? "" : it->second;
}

void ErrorAnswer(Response& res, int status, const std::string& message) {
  res.status = status;
  std::string escaped;
  for (char c : message) {
    if (c == '"' || c == '\\') {
      escaped += '\\';
      escaped += c;
    } else if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7F) {
      escaped += ' ';  // the transport's messages are ASCII; anything else is not echoed
    } else {
      escaped += c;
    }
  }
  res.set_content("{\"error\":\"" + escaped + "\"}", "application/json");
}

// A worker pool with a bounded queue. Stop discards what is still queued and waits for the
// running tasks.
class Workers {
 public:
  Workers(int threads, int max_queued) : max_queued_(static_cast<size_t>(max_queued)) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
  }
  ~Workers() { Stop(); }
  bool Submit(std::function<void()> task) {
    {
      std::lock_guard lock(mu_);
      if (stopped_ || queue_.size() >= max_queued_) return false;
      queue_.push_back(std::move(task));
    }
    ready_.notify_one();
    return true;
  }
  void Stop() {
    std::deque<std::function<void()>> dropped;
    {
      std::lock_guard lock(mu_);
      if (stopped_) return;
      stopped_ = true;
      dropped.swap(queue_);
    }
    ready_.notify_all();
    for (std::thread& t : threads_) t.join();
  }

 private:
  void Run() {
    for (;;) {
      std::function<void()> task;
      {
        std::unique_lock lock(mu_);
        ready_.wait(lock, [&] { return stopped_ || !queue_.empty(); });
        if (stopped_) return;
        task = std::move(queue_.front());
        queue_.pop_front();
      }
      task();
    }
  }
  size_t max_queued_;
  std::mutex mu_;
  std::condition_variable ready_;
  std::deque<std::function<void()>> queue_;
  std::vector<std::thread> threads_;
  bool stopped_ = false;
};

class ServerImpl;

// One connection: requests read one after another, each answered before the next is read.
// Everything but the handler runs on the I/O thread.
class Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(ServerImpl& server, tcp::socket socket, std::string address);
  void Begin();
  void Close();
  const std::string& address() const { return address_; }

 private:
  void ReadHeader();
  void OnHeader(error_code ec);
  // A header that could not be read: closed, or refused with the reason.
  void OnHeaderError(error_code ec);
  void ReadBody();
  void OnBody(error_code ec);
  void Run();
  // Sends `res` (the transport adds its framing and the Finish headers); `close` ends the
  // connection after it.
  void Answer(Response res, bool close);
  void Refuse(int status, const std::string& message);
  void WriteSome(bool close);
  void Written(error_code ec, bool close);
  // Closes after an answer: the client's unread bytes are read and dropped for a moment first,
  // so that the answer is not lost to a reset.
  void Linger();
  void StartEvents();
  void PumpEvents();
  void KeepAlive();
  void ReleaseBody();

  ServerImpl& server_;
  beast::tcp_stream stream_;
  std::string address_;
  beast::flat_buffer buffer_;
  std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
  Request request_;
  std::vector<std::pair<std::string, std::string>> admitted_headers_;
  bool keep_alive_ = true;
  bool body_expected_ = false;
  size_t body_reserved_ = 0;  // of the server's budget for bodies being read
  bool closed_ = false;
  bool handler_running_ = false;      // the socket stays open (shut down only) until it returns
  std::string head_;                  // the answer's status line and header
  std::shared_ptr<const char> body_;  // what is being written
  size_t body_offset_ = 0, body_size_ = 0;
  // An event stream.
  std::shared_ptr<Subscription> events_;
  std::shared_ptr<std::atomic<bool>> pump_posted_ = std::make_shared<std::atomic<bool>>(false);
  std::string chunk_;
  bool writing_ = false;
  std::optional<asio::steady_timer> keep_alive_timer_;
  std::array<char, 4096> sink_{};  // what a client sends that is not read as a request
  size_t lingered_ = 0;
};

class ServerImpl final : public HttpServer {
 public:
  ServerImpl(const HttpLimits& limits,
             std::shared_ptr<const Router> router,
             Admit admit,
             Finish finish)
      : limits_(limits),
        router_(std::move(router)),
        admit_(std::move(admit)),
        finish_(std::move(finish)),
        acceptor_(io_),
        retry_(io_),
        workers_(limits.workers, limits.max_queued_requests) {}
  ~ServerImpl() override { Stop(); }

  Status Listen(const std::string& address, int port) {
    error_code ec;
    const asio::ip::address a = asio::ip::make_address(address, ec);
    if (ec) return Status::Error("--bind " + address + ": expected a numeric IPv4 address");
    tcp::endpoint endpoint(a, static_cast<unsigned short>(port));
    acceptor_.open(endpoint.protocol(), ec);
    if (!ec) acceptor_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_.bind(endpoint, ec);
    if (!ec) acceptor_.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) {
      return Status::Error(port == 0
                               ? "--bind " + address + ": cannot listen (" + ec.message() + ")"
                               : "--port " + std::to_string(port) + ": cannot listen on " +
                                     address + " (" + ec.message() + ")");
    }
    // Not inherited by the processes handlers start (Festival).
    fcntl(acceptor_.native_handle(), F_SETFD, FD_CLOEXEC);
    port_ = acceptor_.local_endpoint().port();
    return Status::Ok();
  }

  void Serve() override {
    if (stopped_ || thread_.joinable()) return;
    Accept();
    thread_ = std::thread([this] {
      for (;;) {
        try {
          io_.run();
          return;
        } catch (const std::exception&) {
          // A handler of the I/O thread threw: that connection is lost, the server goes on.
        }
      }
    });
  }

  int port() const override { return port_; }

  void Stop() override {
    if (stopped_.exchange(true)) return;
    auto close_all = [this] {
      error_code ignored;
      acceptor_.close(ignored);
      retry_.cancel();
      std::vector<std::shared_ptr<Connection>> all;
      {
        std::lock_guard lock(mu_);
        for (auto& [c, weak] : connections_) {
          if (auto s = weak.lock()) all.push_back(s);
        }
      }
      for (auto& c : all) c->Close();
    };
    if (thread_.joinable()) {
      std::promise<void> closed;
      asio::post(io_, [&] {
        close_all();
        closed.set_value();
      });
      closed.get_future().wait();
    } else {
      close_all();
    }
    // Running handlers finish (their clients are shut down, so long ones see them gone); their
    // answers go nowhere; queued ones are dropped.
    workers_.Stop();
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }

  HttpCounters counters() const override {
    std::lock_guard lock(mu_);
    return counters_;
  }

  const HttpLimits& limits() const { return limits_; }
  const Router& router() const { return *router_; }
  bool Admitted(const Request& req, Response& res) const { return !admit_ || admit_(req, res); }
  void Finished(const Request& req, Response& res) const {
    if (finish_) finish_(req, res);
  }
  bool Submit(std::function<void()> task) { return workers_.Submit(std::move(task)); }
  asio::io_context& io() { return io_; }
  bool stopped() const { return stopped_; }

  void Count(int64_t HttpCounters::*field, int64_t by = 1) {
    std::lock_guard lock(mu_);
    counters_.*field += by;
  }

  // Takes `bytes` of the budget for bodies being read; false when it is spent.
  bool ReserveBody(size_t bytes) {
    std::lock_guard lock(mu_);
    if (body_bytes_ + bytes > limits_.max_body_bytes_in_flight) return false;
    body_bytes_ += bytes;
    return true;
  }
  void ReleaseBody(size_t bytes) {
    std::lock_guard lock(mu_);
    body_bytes_ -= std::min(bytes, body_bytes_);
  }
  // One more event stream, unless there are as many as allowed.
  bool OpenStream() {
    std::lock_guard lock(mu_);
    if (counters_.event_streams >= limits_.max_event_streams) return false;
    ++counters_.event_streams;
    return true;
  }

  void Gone(Connection* c, bool stream) {
    std::lock_guard lock(mu_);
    auto it = connections_.find(c);
    if (it == connections_.end()) return;
    connections_.erase(it);
    auto a = per_address_.find(c->address());
    if (a != per_address_.end() && --a->second == 0) per_address_.erase(a);
    --counters_.connections_open;
    if (stream) --counters_.event_streams;
  }

 private:
  void Accept() {
    acceptor_.async_accept([this](error_code ec, tcp::socket socket) {
      if (ec == asio::error::operation_aborted || stopped_) return;
      if (!ec) {
        Accepted(std::move(socket));
        return Accept();
      }
      // Out of descriptors or memory: the error would come back at once; try again shortly.
      retry_.expires_after(std::chrono::milliseconds(200));
      retry_.async_wait([this](error_code e) {
        if (!e && !stopped_) Accept();
      });
    });
  }

  void Accepted(tcp::socket socket) {
    error_code ec;
    const auto remote = socket.remote_endpoint(ec);
    if (ec) return;
    fcntl(socket.native_handle(), F_SETFD, FD_CLOEXEC);
    socket.set_option(tcp::no_delay(true), ec);
    const std::string address = remote.address().to_string();
    const char* over = nullptr;
    {
      std::lock_guard lock(mu_);
      if (counters_.connections_open >= limits_.max_connections) {
        over = "too many connections at once";
      } else if (per_address_[address] >= limits_.max_connections_per_address) {
        over = "too many connections from this address at once";
      }
      if (over) {
        ++counters_.connections_refused;
        if (per_address_[address] == 0) per_address_.erase(address);
      }
    }
    if (over) {
      // A short answer, written without waiting: the client learns why, and nothing is held.
      const std::string body = std::string("{\"error\":\"") + over + "\"}";
      const std::string busy =
          "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
          "Content-Length: " +
          std::to_string(body.size()) + "\r\nConnection: close\r\nRetry-After: 1\r\n\r\n" + body;
      socket.non_blocking(true, ec);
      (void)socket.send(asio::buffer(busy), 0, ec);
      socket.shutdown(tcp::socket::shutdown_send, ec);
      return;
    }
    auto c = std::make_shared<Connection>(*this, std::move(socket), address);
    {
      std::lock_guard lock(mu_);
      connections_[c.get()] = c;
      ++per_address_[address];
      ++counters_.connections_open;
    }
    c->Begin();
  }

  HttpLimits limits_;
  std::shared_ptr<const Router> router_;
  Admit admit_;
  Finish finish_;
  asio::io_context io_;
  tcp::acceptor acceptor_;
  asio::steady_timer retry_;
  Workers workers_;
  std::thread thread_;
  int port_ = 0;
  std::atomic<bool> stopped_{false};
  mutable std::mutex mu_;
  std::unordered_map<Connection*, std::weak_ptr<Connection>> connections_;
  std::unordered_map<std::string, int> per_address_;
  size_t body_bytes_ = 0;
  HttpCounters counters_;
};

Connection::Connection(ServerImpl& server, tcp::socket socket, std::string address)
    : server_(server),
      stream_(std::move(socket)),
      address_(std::move(address)),
      // The bytes read but not yet parsed: a header, or a chunk of body.
      buffer_(server.limits().max_header_bytes + (size_t{64} << 10)) {}

void Connection::Begin() { ReadHeader(); }

void Connection::ReleaseBody() {
  server_.ReleaseBody(body_reserved_);
  body_reserved_ = 0;
}

void Connection::Close() {
  if (closed_) return;
  closed_ = true;
  if (events_) {
    events_->SetNotify(nullptr);
    events_->Close();
  }
  if (keep_alive_timer_) keep_alive_timer_->cancel();
  error_code ignored;
  stream_.socket().shutdown(tcp::socket::shutdown_both, ignored);
  // While a handler runs it may still ask whether the client is gone on this descriptor: it is
  // closed once the handler returns.
  if (!handler_running_) stream_.close();
  ReleaseBody();
  server_.Gone(this, events_ != nullptr);
}

void Connection::ReadHeader() {
  if (closed_) return;
  request_ = Request();
  parser_.emplace();
  parser_->header_limit(static_cast<uint32_t>(server_.limits().max_header_bytes));
  parser_->body_limit(server_.limits().max_body_bytes);
  stream_.expires_after(Seconds(server_.limits().header_timeout_s));
  bhttp::async_read_header(
      stream_, buffer_, *parser_, [self = shared_from_this()](error_code ec, size_t) {
        self->OnHeader(ec);
      });
}

void Connection::Refuse(int status, const std::string& message) {
  server_.Count(&HttpCounters::rejected);
  Response res;
  ErrorAnswer(res, status, message);
  Answer(std::move(res), true);
}

void Connection::OnHeaderError(error_code ec) {
  if (ec == beast::error::timeout) {
    // An idle keep-alive connection, or a header that came too slowly: the stream has
    // closed the socket already.
    if (parser_->got_some()) server_.Count(&HttpCounters::timeouts);
    return Close();
  }
  if (ec == bhttp::error::body_limit) {  // its Content-Length says so already
    return Refuse(413,
                  "the request body is larger than " +
                      std::to_string(server_.limits().max_body_bytes) + " bytes");
  }
  if (ec == bhttp::error::header_limit || ec == bhttp::error::buffer_overflow) {
    return Refuse(431,
                  "the request's header is larger than " +
                      std::to_string(server_.limits().max_header_bytes) + " bytes");
  }
  if (ec == bhttp::error::end_of_stream || ec == bhttp::error::partial_message ||
      ec == asio::error::eof || ec == asio::error::connection_reset ||
      ec == asio::error::operation_aborted) {
    return Close();
  }
  return Refuse(400, "malformed request (" + ec.message() + ")");
}

void Connection::OnHeader(error_code ec) {
  if (closed_) return;
  request_.method = parser_->is_header_done() ? std::string(parser_->get().method_string()) : "";
  if (ec) return OnHeaderError(ec);
  server_.Count(&HttpCounters::requests);
  const auto& msg = parser_->get();
  request_.remote_address = address_;
  request_.target = std::string(msg.target());
  keep_alive_ = msg.keep_alive();
  int fields = 0;
  for (const auto& f : msg) {
    if (++fields > server_.limits().max_header_fields) {
      return Refuse(431,
                    "the request has more than " +
                        std::to_string(server_.limits().max_header_fields) + " header fields");
    }
    const auto value = f.value();
    request_.headers.emplace_back(std::string(f.name_string()),
                                  std::string(Trim(std::string_view(value.data(), value.size()))));
  }
  for (const auto& [name, value] : request_.headers) {
    if (!ValidUtf8(value)) return Refuse(400, "header " + Printable(name) + ": not UTF-8");
  }
  if (const std::string bad = DecodeTarget(request_.target, request_.path, request_.params);
      !bad.empty()) {
    return Refuse(400, bad);
  }
  // A body comes with its length: chunks (whose framing no limit covers while it is read) are
  // refused, whatever the method.
  if (parser_->chunked() || request_.has_header("Transfer-Encoding")) {
    return Refuse(411, "send the request body with a Content-Length, not in chunks");
  }
  const size_t length = parser_->content_length() ? *parser_->content_length() : 0;
  body_expected_ = length > 0;
  Response admitted;
  if (!server_.Admitted(request_, admitted)) {
    server_.Count(&HttpCounters::rejected);
    return Answer(std::move(admitted), body_expected_ || !keep_alive_);
  }
  admitted_headers_ = std::move(admitted.headers);  // e.g. a cookie: they go with the answer
  const std::string expect = request_.get_header_value("Expect");
  if (!expect.empty() && Lower(expect) != "100-continue") {
    return Refuse(417, "Expect: only 100-continue is understood");
  }
  if (!body_expected_) return Run();
  // Bodies being read share one budget, so that many connections announcing large bodies
  // cannot hold more memory than it.
  if (!server_.ReserveBody(length)) return Refuse(503, "the server is busy: try again");
  body_reserved_ = length;
  if (!expect.empty()) {
    // The client waits for this before it sends the body.
    static const std::string go_on = "HTTP/1.1 100 Continue\r\n\r\n";
    stream_.expires_after(Seconds(server_.limits().write_timeout_s));
    asio::async_write(
        stream_, asio::buffer(go_on), [self = shared_from_this()](error_code e, size_t) {
          if (e) return self->Close();
          self->ReadBody();
        });
    return;
  }
  ReadBody();
}

void Connection::ReadBody() {
  if (closed_) return;
  stream_.expires_after(Seconds(server_.limits().body_timeout_s));
  bhttp::async_read(stream_, buffer_, *parser_, [self = shared_from_this()](error_code ec, size_t) {
    self->OnBody(ec);
  });
}

void Connection::OnBody(error_code ec) {
  if (closed_) return;
  if (ec) {
    if (ec == beast::error::timeout) {  // the socket is closed already
      server_.Count(&HttpCounters::timeouts);
      return Close();
    }
    if (ec == bhttp::error::body_limit) {
      return Refuse(413,
                    "the request body is larger than " +
                        std::to_string(server_.limits().max_body_bytes) + " bytes");
    }
    if (ec == bhttp::error::end_of_stream || ec == bhttp::error::partial_message ||
        ec == asio::error::eof || ec == asio::error::connection_reset) {
      return Close();
    }
    return Refuse(400, "malformed request body (" + ec.message() + ")");
  }
  request_.body = std::move(parser_->get().body());
  Run();
}

void Connection::Run() {
  stream_.expires_never();
  auto self = shared_from_this();
  const int fd = stream_.socket().native_handle();
  // Whether the client closed its side (or reset it): a peek that finds the end of the stream
  // or an error. The I/O thread does not read this socket while the handler runs, and keeps it
  // open until the handler returns. A client that only shuts down its sending side after its
  // request counts as gone.
  request_.gone_probe = [fd] {
    char c;
    const ssize_t n = ::recv(fd, &c, 1, MSG_PEEK | MSG_DONTWAIT);
    return n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR);
  };
  handler_running_ = true;
  const bool accepted = server_.Submit([self] {
    Response res;
    res.headers = std::move(self->admitted_headers_);
    try {
      if (!self->server_.router().Dispatch(self->request_, res)) {
        if (self->server_.router().PathKnown(self->request_.path)) {
          ErrorAnswer(res, 405, "method " + self->request_.method + " is not allowed here");
        } else {
          ErrorAnswer(res, 404, "not found");
        }
      }
    } catch (const std::exception& e) {
      res = Response();
      ErrorAnswer(res, 500, std::string("internal error: ") + e.what());
    } catch (...) {
      res = Response();
      ErrorAnswer(res, 500, "internal error");
    }
    asio::post(self->server_.io(), [self, res = std::move(res)]() mutable {
      self->handler_running_ = false;
      if (self->closed_) {
        self->stream_.close();
        return;
      }
      self->Answer(std::move(res), false);
    });
  });
  if (!accepted) {
    handler_running_ = false;
    Refuse(503, "the server is busy: try again");
  }
}

// A header value as it may be sent: no line breaks or NUL (which would split the answer).
std::string HeaderValue(const std::string& value) {
  std::string out = value;
  for (char& c : out) {
    if (c == '\r' || c == '\n' || c == '\0') c = ' ';
  }
  return out;
}

void Connection::Answer(Response res, bool close) {
  if (closed_) return;
  if (server_.stopped()) return Close();
  ReleaseBody();
  server_.Finished(request_, res);
  const bool head = request_.method == "HEAD";
  if (res.event_stream() && res.status == 200 && !head) {
    if (!server_.OpenStream()) {
      res.event_stream()->Close();
      return Refuse(503, "too many event streams at once");
    }
    events_ = res.event_stream();
    head_ = "HTTP/1.1 200 OK\r\n";
    for (const auto& [n, v] : res.headers) head_ += n + ": " + HeaderValue(v) + "\r\n";
    head_ += "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n";
    return StartEvents();
  }
  if (res.event_stream()) res.event_stream()->Close();  // HEAD: the header only
  body_ = res.data();
  body_offset_ = 0;
  body_size_ = res.size();
  int status = res.status;
  if (request_.method == "GET" && status == 200 && body_size_ > 0) {
    res.set_header("Accept-Ranges", "bytes");
    const ByteRange range = ParseByteRange(request_.get_header_value("Range"), body_size_);
    if (range.kind == ByteRange::kUnsatisfiable) {
      status = 416;
      res.set_header("Content-Range", "bytes */" + std::to_string(body_size_));
      body_.reset();
      body_size_ = 0;
    } else if (range.kind == ByteRange::kPart) {
      status = 206;
      res.set_header("Content-Range",
                     "bytes " + std::to_string(range.first) + "-" + std::to_string(range.last) +
                         "/" + std::to_string(body_size_));
      body_offset_ = range.first;
      body_size_ = range.last - range.first + 1;
    }
  }
  if (!keep_alive_ || res.get_header_value("Connection") == "close") close = true;
  head_ = "HTTP/1.1 " + std::to_string(status) + " " + Reason(status) + "\r\n";
  for (const auto& [n, v] : res.headers) {
    if (SameName(n, "Connection") || SameName(n, "Content-Length")) continue;
    head_ += n + ": " + HeaderValue(v) + "\r\n";
  }
  head_ += "Content-Length: " + std::to_string(body_size_) + "\r\n";
  head_ += close ? "Connection: close\r\n\r\n" : "\r\n";
  if (head) body_size_ = 0;
  WriteSome(close);
}

// Writes the header with the first piece of the body, then the body a piece at a time, each
// with a deadline of its own: a slow client gets its answer as long as it keeps reading.
void Connection::WriteSome(bool close) {
  constexpr size_t kPiece = size_t{256} << 10;
  const size_t n = std::min(kPiece, body_size_);
  std::array<asio::const_buffer, 2> buffers = {
      asio::buffer(head_), asio::buffer(body_ ? body_.get() + body_offset_ : nullptr, n)};
  stream_.expires_after(Seconds(server_.limits().write_timeout_s));
  asio::async_write(stream_, buffers, [self = shared_from_this(), close, n](error_code ec, size_t) {
    self->head_.clear();
    self->body_offset_ += n;
    self->body_size_ -= n;
    if (!ec && self->body_size_ > 0 && !self->closed_) return self->WriteSome(close);
    self->Written(ec, close);
  });
}

void Connection::Written(error_code ec, bool close) {
  body_.reset();
  if (closed_) return;
  if (ec == beast::error::timeout) server_.Count(&HttpCounters::timeouts);
  if (ec) return Close();
  if (close) return Linger();
  ReadHeader();
}

void Connection::Linger() {
  error_code ignored;
  stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
  stream_.expires_after(std::chrono::seconds(2));
  stream_.async_read_some(asio::buffer(sink_),
                          [self = shared_from_this()](error_code ec, size_t n) {
                            self->lingered_ += n;
                            if (ec || self->lingered_ > (size_t{1} << 20)) return self->Close();
                            self->Linger();
                          });
}

void Connection::StartEvents() {
  // The stream's client sends nothing more; anything it does send, or its closing, ends it.
  stream_.expires_never();
  stream_.socket().async_read_some(
      asio::buffer(sink_), [self = shared_from_this()](error_code, size_t) { self->Close(); });
  std::weak_ptr<Connection> weak = shared_from_this();
  asio::io_context& io = server_.io();
  // One pump posted at a time, however many events come meanwhile.
  events_->SetNotify([weak, &io, posted = pump_posted_] {
    if (posted->exchange(true)) return;
    asio::post(io, [weak] {
      if (auto self = weak.lock()) self->PumpEvents();
    });
  });
  keep_alive_timer_.emplace(server_.io());
  chunk_ = ": efase events\nretry: 1000\n\n";
  writing_ = false;
  PumpEvents();
  KeepAlive();
}

void Connection::KeepAlive() {
  keep_alive_timer_->expires_after(Seconds(server_.limits().keep_alive_s));
  keep_alive_timer_->async_wait(
      [weak = std::weak_ptr<Connection>(shared_from_this())](error_code ec) {
        auto self = weak.lock();
        if (ec || !self || self->closed_) return;
        if (!self->writing_ && self->chunk_.empty()) self->chunk_ = ": keep-alive\n\n";
        self->PumpEvents();
        self->KeepAlive();
      });
}

void Connection::PumpEvents() {
  pump_posted_->store(false);
  if (closed_ || writing_) return;
  std::string text = std::move(chunk_);
  chunk_.clear();
  // False once the hub closed (the server stops): the stream then ends properly.
  const bool open = events_->Take(text, 0, size_t{256} << 10);
  std::string out;
  out.swap(head_);  // the answer's header, before the first chunk
  if (!text.empty()) {
    char size[32];
    std::snprintf(size, sizeof size, "%zx\r\n", text.size());
    out += size;
    out += text;
    out += "\r\n";
  }
  if (!open) out += "0\r\n\r\n";
  if (out.empty()) return;
  writing_ = true;
  auto buffer = std::make_shared<std::string>(std::move(out));
  stream_.expires_after(Seconds(server_.limits().write_timeout_s));
  asio::async_write(stream_,
                    asio::buffer(*buffer),
                    [self = shared_from_this(), buffer, open](error_code ec, size_t) {
                      self->writing_ = false;
                      if (ec == beast::error::timeout) {
                        self->server_.Count(&HttpCounters::timeouts);
                      }
                      if (ec || !open) return self->Close();
                      self->stream_.expires_never();
                      self->PumpEvents();
                    });
}

}  // namespace

Result<std::unique_ptr<HttpServer>> HttpServer::Bind(const std::string& address,
                                                     int port,
                                                     const HttpLimits& limits,
                                                     std::shared_ptr<const Router> router,
                                                     Admit admit,
                                                     Finish finish) {
  // Every connection is a descriptor: allow as many as the system lets this process have.
  rlimit files{};
  if (getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur < files.rlim_max) {
    files.rlim_cur = files.rlim_max;
    setrlimit(RLIMIT_NOFILE, &files);
  }
  auto server =
      std::make_unique<ServerImpl>(limits, std::move(router), std::move(admit), std::move(finish));
  EFASE_RETURN_IF_ERROR(server->Listen(address, port));
  return std::unique_ptr<HttpServer>(std::move(server));
}

}  // namespace efase::preview::http
