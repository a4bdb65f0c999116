// The stage server's transport: one I/O thread runs every connection with Boost.Asio (accepting,
// reading with Beast's HTTP/1.1 parser under size limits and deadlines, writing answers and
// event streams); handlers run on a pool of workers. The heavy Boost headers stay in this file.

#include <algorithm>
#include <array>
#include <cctype>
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
  switch (status) {
    case 200:
      return "OK";
    case 201:
      return "Created";
    case 202:
      return "Accepted";
    case 204:
      return "No Content";
    case 206:
      return "Partial Content";
    case 304:
      return "Not Modified";
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 409:
      return "Conflict";
    case 411:
      return "Length Required";
    case 413:
      return "Content Too Large";
    case 415:
      return "Unsupported Media Type";
    case 416:
      return "Range Not Satisfiable";
    case 417:
      return "Expectation Failed";
    case 422:
      return "Unprocessable Content";
    case 429:
      return "Too Many Requests";
    case 431:
      return "Request Header Fields Too Large";
    case 500:
      return "Internal Server Error";
    case 501:
      return "Not Implemented";
    case 503:
      return "Service Unavailable";
    case 504:
      return "Gateway Timeout";
    default:
      return "";
  }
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

// A worker pool with a bounded queue.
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
    {
      std::lock_guard lock(mu_);
      if (stopped_) return;
      stopped_ = true;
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
        if (queue_.empty()) return;  // stopped, and what was queued is done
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
class Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(ServerImpl& server, tcp::socket socket, std::string address);
  void Begin();
  void Close();
  const std::string& address() const { return address_; }

 private:
  void ReadHeader();
  void OnHeader(error_code ec);
  void ReadBody();
  void OnBody(error_code ec);
  void Run();
  // Sends `res` (the transport adds its framing and the Finish headers); `close` ends the
  // connection after it.
  void Answer(Response res, bool close);
  void Refuse(int status, const std::string& message);
  void Written(error_code ec, bool close);
  void StartEvents();
  void PumpEvents();
  void EventWritten(error_code ec);
  void KeepAlive();

  ServerImpl& server_;
  beast::tcp_stream stream_;
  std::string address_;
  beast::flat_buffer buffer_;
  std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
  Request request_;
  std::vector<std::pair<std::string, std::string>> admitted_headers_;
  bool keep_alive_ = true;
  bool body_expected_ = false;
  bool closed_ = false;
  std::string head_;                  // the answer's status line and header
  std::shared_ptr<const char> body_;  // what is being written
  size_t body_offset_ = 0, body_size_ = 0;
  // An event stream.
  std::shared_ptr<Subscription> events_;
  std::string chunk_;
  bool writing_ = false;
  std::optional<asio::steady_timer> keep_alive_timer_;
  std::array<char, 256> sink_{};  // what a stream's client sends (nothing, until it closes)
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
    port_ = acceptor_.local_endpoint().port();
    return Status::Ok();
  }

  void Serve() override {
    if (thread_.joinable()) return;
    Accept();
    thread_ = std::thread([this] { io_.run(); });
  }

  int port() const override { return port_; }

  void Stop() override {
    if (stopped_.exchange(true)) return;
    std::promise<void> closed;
    asio::post(io_, [this, &closed] {
      error_code ignored;
      acceptor_.close(ignored);
      std::vector<std::shared_ptr<Connection>> all;
      {
        std::lock_guard lock(mu_);
        for (auto& [c, weak] : connections_) {
          if (auto s = weak.lock()) all.push_back(s);
        }
      }
      for (auto& c : all) c->Close();
      closed.set_value();
    });
    if (thread_.joinable()) closed.get_future().wait();
    workers_.Stop();  // running handlers finish; their answers go nowhere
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

  void Gone(Connection* c) {
    std::lock_guard lock(mu_);
    auto it = connections_.find(c);
    if (it == connections_.end()) return;
    connections_.erase(it);
    auto a = per_address_.find(c->address());
    if (a != per_address_.end() && --a->second == 0) per_address_.erase(a);
    --counters_.connections_open;
  }

 private:
  void Accept() {
    acceptor_.async_accept([this](error_code ec, tcp::socket socket) {
      if (ec == asio::error::operation_aborted || stopped_) return;
      if (!ec) Accepted(std::move(socket));
      Accept();
    });
  }

  void Accepted(tcp::socket socket) {
    error_code ec;
    const auto remote = socket.remote_endpoint(ec);
    if (ec) return;
    socket.set_option(tcp::no_delay(true), ec);
    const std::string address = remote.address().to_string();
    bool over = false;
    {
      std::lock_guard lock(mu_);
      over = counters_.connections_open >= limits_.max_connections ||
             per_address_[address] >= limits_.max_connections_per_address;
      if (over) {
        ++counters_.connections_refused;
        if (per_address_[address] == 0) per_address_.erase(address);
      }
    }
    if (over) {
      // A short answer, written without waiting: the client learns why, and nothing is held.
      static const std::string busy =
          "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
          "Content-Length: 59\r\nConnection: close\r\nRetry-After: 1\r\n\r\n"
          "{\"error\":\"too many connections from this address at once\"}";
      socket.non_blocking(true, ec);
      (void)socket.send(asio::buffer(busy), 0, ec);
      socket.shutdown(tcp::socket::shutdown_both, ec);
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
  Workers workers_;
  std::thread thread_;
  int port_ = 0;
  std::atomic<bool> stopped_{false};
  mutable std::mutex mu_;
  std::unordered_map<Connection*, std::weak_ptr<Connection>> connections_;
  std::unordered_map<std::string, int> per_address_;
  HttpCounters counters_;
};

Connection::Connection(ServerImpl& server, tcp::socket socket, std::string address)
    : server_(server), stream_(std::move(socket)), address_(std::move(address)) {}

void Connection::Begin() { ReadHeader(); }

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
  stream_.close();
  server_.Gone(this);
}

void Connection::ReadHeader() {
  if (closed_) return;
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

void Connection::OnHeader(error_code ec) {
  if (closed_) return;
  if (ec) {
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
    if (ec == bhttp::error::header_limit) {
      return Refuse(431,
                    "the request's header is larger than " +
                        std::to_string(server_.limits().max_header_bytes) + " bytes");
    }
    if (ec == bhttp::error::end_of_stream || ec == asio::error::eof ||
        ec == asio::error::connection_reset || ec == asio::error::operation_aborted) {
      return Close();
    }
    return Refuse(400, "malformed request (" + ec.message() + ")");
  }
  server_.Count(&HttpCounters::requests);
  const auto& msg = parser_->get();
  request_ = Request();
  request_.remote_address = address_;
  request_.method = std::string(msg.method_string());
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
  body_expected_ = parser_->chunked() || (parser_->content_length() && *parser_->content_length());
  if (parser_->content_length() && *parser_->content_length() > server_.limits().max_body_bytes) {
    return Refuse(413,
                  "the request body is larger than " +
                      std::to_string(server_.limits().max_body_bytes) + " bytes");
  }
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
    if (ec == bhttp::error::end_of_stream || ec == asio::error::eof ||
        ec == asio::error::connection_reset) {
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
  // Whether the client closed its side: a peek that finds the end of the stream. The I/O
  // thread does not read this socket while the handler runs.
  request_.gone_probe = [fd] {
    char c;
    const ssize_t n = ::recv(fd, &c, 1, MSG_PEEK | MSG_DONTWAIT);
    return n == 0;
  };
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
      ErrorAnswer(res, 500, std::string("internal error: ") + e.what());
    }
    asio::post(self->server_.io(),
               [self, res = std::move(res)]() mutable { self->Answer(std::move(res), false); });
  });
  if (!accepted) Refuse(503, "the server is busy: try again");
}

void Connection::Answer(Response res, bool close) {
  if (closed_) return;
  if (server_.stopped()) return Close();
  server_.Finished(request_, res);
  const bool head = request_.method == "HEAD";
  if (res.event_stream() && res.status == 200) {
    events_ = res.event_stream();
    head_ = "HTTP/1.1 200 OK\r\n";
    for (const auto& [n, v] : res.headers) head_ += n + ": " + v + "\r\n";
    head_ += "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n";
    server_.Count(&HttpCounters::event_streams);
    return StartEvents();
  }
  body_ = res.data();
  body_offset_ = 0;
  body_size_ = res.size();
  int status = res.status;
  if (request_.method == "GET" && status == 200 && body_size_ > 0) {
    res.set_header("Accept-Ranges", "bytes");
    const ByteRange range = ParseByteRange(request_.get_header_value("Range"), body_size_);
    if (range.kind != ByteRange::kWhole) {
      const size_t first = range.first, last = range.last;
      if (range.kind == ByteRange::kUnsatisfiable) {
        status = 416;
        res.set_header("Content-Range", "bytes */" + std::to_string(body_size_));
        body_.reset();
        body_size_ = 0;
      } else {
        status = 206;
        res.set_header("Content-Range",
                       "bytes " + std::to_string(first) + "-" + std::to_string(last) + "/" +
                           std::to_string(body_size_));
        body_offset_ = first;
        body_size_ = last - first + 1;
      }
    }
  }
  if (close || !keep_alive_) close = true;
  if (res.get_header_value("Connection") == "close") close = true;
  head_ = "HTTP/1.1 " + std::to_string(status) + " " + Reason(status) + "\r\n";
  for (const auto& [n, v] : res.headers) {
    if (SameName(n, "Connection") || SameName(n, "Content-Length")) continue;
    head_ += n + ": " + v + "\r\n";
  }
  head_ += "Content-Length: " + std::to_string(body_size_) + "\r\n";
  head_ += close ? "Connection: close\r\n\r\n" : "\r\n";
  if (head) body_size_ = 0;
  std::array<asio::const_buffer, 2> buffers = {
      asio::buffer(head_), asio::buffer(body_ ? body_.get() + body_offset_ : nullptr, body_size_)};
  stream_.expires_after(Seconds(server_.limits().write_timeout_s));
  asio::async_write(stream_, buffers, [self = shared_from_this(), close](error_code ec, size_t) {
    self->Written(ec, close);
  });
}

void Connection::Written(error_code ec, bool close) {
  body_.reset();
  if (closed_) return;
  if (ec == beast::error::timeout) server_.Count(&HttpCounters::timeouts);
  if (ec || close) return Close();
  ReadHeader();
}

void Connection::StartEvents() {
  // The stream's client sends nothing more; anything it does send, or its closing, ends it.
  stream_.expires_never();
  stream_.socket().async_read_some(
      asio::buffer(sink_), [self = shared_from_this()](error_code, size_t) { self->Close(); });
  std::weak_ptr<Connection> weak = shared_from_this();
  asio::io_context& io = server_.io();
  events_->SetNotify([weak, &io] {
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
                      if (ec == beast::error::timeout) self->server_.Count(&HttpCounters::timeouts);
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
