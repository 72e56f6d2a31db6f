// The HTTP server: cpp-httplib with request deadlines, framing checks before routing, and the
// API's error shape for httplib's own refusals; every request goes to Api::handle.
#include "api/server.hpp"

#include <arpa/inet.h>
#include <httplib.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <list>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>

// httplib::Server::process_and_close_socket(int) serves one connection (its keep-alive loop,
// then shutdown and close). It is virtual but private, so a subclass may override it and not
// call it; its definition in libcpp-httplib is called here by its symbol instead (Itanium C++
// ABI: `this` is the first argument). The link fails if the library lacks it.
extern "C++" bool httplib_serve_connection(httplib::Server* self, int sock) __asm__(
    "_ZN7httplib6Server24process_and_close_socketEi");

namespace ss::api {

namespace {

constexpr std::size_t kHttpThreads = 64;  // connections served at once

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// httplib's own refusals come with an empty body: give them the API's error shape.
std::pair<std::string, std::string> describe_status(int status, std::size_t max_body) {
  switch (status) {
    case 400:
      return {"bad_request",
              "the request could not be read (malformed request line, headers "
              "or body framing)"};
    case 404:
      return {"not_found", "not found"};
    case 405:
      return {"method_not_allowed", "method not allowed"};
    case 413:
      return {"payload_too_large", "the request body is larger than the limit of " +
                                       std::to_string(max_body) + " bytes"};
    case 414:
      return {"uri_too_long", "the request target is too long"};
    case 416:
      return {"range_not_satisfiable", "the requested range is outside the content"};
    case 431:
      return {"headers_too_large", "the request headers are too large"};
    default:
      return {"http_" + std::to_string(status), "HTTP status " + std::to_string(status)};
  }
}

void security_headers(const std::string& path, httplib::Response& res) {
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("X-Frame-Options", "DENY");
  res.set_header("Referrer-Policy", "no-referrer");
  if (path.rfind("/api/", 0) == 0) {
    res.set_header("Cache-Control", "no-store");
  } else {
    // Plotly injects <style> elements; scripts come only from this server.
    res.set_header("Content-Security-Policy",
                   "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
                   "img-src 'self' data: blob:; connect-src 'self'; object-src 'none'; "
                   "base-uri 'none'; frame-ancestors 'none'; form-action 'self'");
    res.set_header("Cache-Control", "no-cache");
  }
}


// An httplib::Server with a whole-request deadline. Every connection is registered with a
// watchdog while httplib serves it; from the moment it opens, and again from each response
// written on it, the next request must have been read (line, headers, body) within `limit`,
// otherwise the watchdog answers 408 and shuts the socket down, which ends httplib's read.
class DeadlineHttpServer final : public httplib::Server {
 public:
  using Clock = std::chrono::steady_clock;

  explicit DeadlineHttpServer(double limit_s)
      : limit_(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(limit_s))),
        watchdog_([this] { watch(); }) {}

  ~DeadlineHttpServer() override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    watchdog_.join();
  }

  // On the connection's thread: the request has been read and is being handled.
  static void request_read() { set_reading(false); }
  // On the connection's thread: a response went out; the clock of the next request starts.
  static void response_written() { set_reading(true); }

  std::size_t cut_off() const {
    std::lock_guard<std::mutex> lock(mu_);
    return cut_;
  }

 private:
  struct Conn {
    int fd;  // a duplicate of httplib's descriptor: its number cannot be reused while held
    Clock::time_point since;
    bool reading = true;
    bool cut = false;
  };
  struct Current {
    DeadlineHttpServer* server = nullptr;
    std::list<Conn>::iterator conn;
  };
  static thread_local Current current_;

  static void set_reading(bool reading) {
    DeadlineHttpServer* s = current_.server;
    if (!s) return;
    std::lock_guard<std::mutex> lock(s->mu_);
    current_.conn->reading = reading;
    current_.conn->since = Clock::now();
  }

  bool process_and_close_socket(int sock) override {
    const int fd = ::dup(sock);
    if (fd < 0) return httplib_serve_connection(this, sock);  // out of descriptors: no deadline
    {
      std::lock_guard<std::mutex> lock(mu_);
      current_.server = this;
      current_.conn = conns_.insert(conns_.end(), Conn{fd, Clock::now()});
    }
    const bool ok = httplib_serve_connection(this, sock);
    {
      std::lock_guard<std::mutex> lock(mu_);
      conns_.erase(current_.conn);
      current_.server = nullptr;
    }
    ::close(fd);
    return ok;
  }

  void watch() {
    char limit[32];
    std::snprintf(limit, sizeof limit, "%g", std::chrono::duration<double>(limit_).count());
    const std::string body =
        error_response(408, "request_timeout",
                       std::string("the request (line, headers and body) did not arrive within ") +
                           limit + " s")
            .body;
    const std::string reply = "HTTP/1.1 408 Request Timeout\r\nConnection: close\r\n"
                              "Content-Type: application/json\r\nContent-Length: " +
                              std::to_string(body.size()) + "\r\n\r\n" + body;
    const auto tick = std::min<Clock::duration>(limit_ / 4, std::chrono::milliseconds(250));
    std::unique_lock<std::mutex> lock(mu_);
    while (!cv_.wait_for(lock, tick, [this] { return stop_; })) {
      const auto now = Clock::now();
      for (Conn& c : conns_) {
        if (!c.reading || c.cut || now - c.since < limit_) continue;
        // Under the lock, so the connection's thread cannot start answering meanwhile. The
        // reply is small and the send never blocks; the shutdown wakes httplib's read.
        (void)::send(c.fd, reply.data(), reply.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        ::shutdown(c.fd, SHUT_RDWR);
        c.cut = true;
        ++cut_;
      }
    }
  }

  const Clock::duration limit_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::list<Conn> conns_;
  std::size_t cut_ = 0;
  bool stop_ = false;
  std::thread watchdog_;  // last: started once the rest is built
};

thread_local DeadlineHttpServer::Current DeadlineHttpServer::current_;

}  // namespace

bool is_loopback(const std::string& address) {
  if (lower(address) == "localhost" || address == "::1" || address == "[::1]") return true;
  in_addr v4{};
  if (::inet_pton(AF_INET, address.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (::inet_pton(AF_INET6, address.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6);
  return false;
}

struct Server::Impl {
  explicit Impl(double request_timeout_s) : http(request_timeout_s) {}
  DeadlineHttpServer http;
};

namespace {

using HandlerResponse = httplib::Server::HandlerResponse;

// The API's answer to one request httplib has read.
void forward_to_api(Api& api, const httplib::Request& req, httplib::Response& res) {
  DeadlineHttpServer::request_read();
  Request r;
  r.method = req.method;
  r.path = req.path;
  r.raw_target = req.target;
  for (const auto& [k, v] : req.params) r.query.emplace(k, v);
  for (const auto& [k, v] : req.headers) r.headers.emplace(lower(k), v);  // first one wins
  r.body = req.body;
  const Response out = api.handle(r);
  res.status = out.status;
  for (const auto& [k, v] : out.headers) res.set_header(k, v);
  if (out.status != 204 && out.status != 304) res.set_content(out.body, out.content_type);
  security_headers(req.path, res);
}

// A request refused before routing, in the API's error shape; the connection is closed
// because its body (if any) was not read.
HandlerResponse refuse_and_close(const httplib::Request& req, httplib::Response& res, int status,
                                 const std::string& code, const std::string& message) {
  const Response e = error_response(status, code, message);
  res.status = status;
  res.set_header("Connection", "close");
  res.set_content(e.body, e.content_type);
  security_headers(req.path, res);
  return HandlerResponse::Handled;
}

// Checks on a request's framing and encoding before httplib reads its body; answers the
// body-less requests httplib would otherwise wait on.
HandlerResponse before_routing(Api& api, const httplib::Request& req, httplib::Response& res) {
  // httplib compresses with brotli at quality 11 when a client accepts it, which takes tens
  // of seconds on Plotly's 4.8 MB bundle; gzip takes a fraction of a second. The request is a
  // local object of httplib's (not const), so dropping `br` from it here is well defined.
  auto& headers = const_cast<httplib::Headers&>(req.headers);
  if (const auto it = headers.find("Accept-Encoding"); it != headers.end()) {
    const bool gzip = it->second.find("gzip") != std::string::npos;
    headers.erase("Accept-Encoding");
    if (gzip) headers.emplace("Accept-Encoding", "gzip");
  }
  // httplib 0.11 applies its payload limit to Content-Length bodies only and would buffer a
  // chunked one of any size: bodies must come with their length (fetch and curl do that).
  if (req.has_header("Transfer-Encoding"))
    return refuse_and_close(req, res, 411, "length_required",
                            "send the body with Content-Length; chunked request "
                            "bodies are not accepted");
  // Two different lengths leave the body's end ambiguous (RFC 9112 6.3: request smuggling).
  if (req.get_header_value_count("Content-Length") > 1) {
    const auto range = req.headers.equal_range("Content-Length");
    for (auto it = range.first; it != range.second; ++it) {
      if (it->second == range.first->second) continue;
      return refuse_and_close(req, res, 400, "bad_request",
                              "the request has Content-Length headers that disagree");
    }
  }
  // httplib would inflate a gzip or deflate body (a small upload can expand without bound);
  // the API's bodies are small JSON, so only uncompressed ones are taken.
  if (const auto enc = lower(req.get_header_value("Content-Encoding"));
      !enc.empty() && enc != "identity")
    return refuse_and_close(req, res, 415, "unsupported_encoding",
                            "Content-Encoding '" + enc.substr(0, 40) +
                                "' is not accepted; send the body uncompressed");
  // A request without Content-Length or Transfer-Encoding has no body (RFC 9112 6.3), but
  // httplib would wait for one until its read timeout: answer those before it tries.
  const bool may_have_body = req.method == "POST" || req.method == "PUT" ||
                             req.method == "PATCH" || req.method == "DELETE";
  if (!may_have_body || req.has_header("Content-Length")) return HandlerResponse::Unhandled;
  forward_to_api(api, req, res);
  return HandlerResponse::Handled;
}

// httplib's own refusals (empty body) in the API's error shape.
HandlerResponse answer_http_error(const httplib::Request& req, httplib::Response& res,
                                  std::size_t max_body) {
  if (!res.body.empty()) return HandlerResponse::Unhandled;  // Api's own
  static const std::set<std::string> known = {"GET",   "HEAD",   "POST",   "PUT",
                                              "PATCH", "DELETE", "OPTIONS"};
  if (res.status == 400 && (req.method == "TRACE" || req.method == "CONNECT")) {
    res.status = 405;
    res.set_header("Allow", "GET, HEAD, POST, OPTIONS");
    const Response e = error_response(405, "method_not_allowed",
                                      req.method + " is not served here; use GET or POST");
    res.set_content(e.body, e.content_type);
    security_headers(req.path, res);
    return HandlerResponse::Handled;
  }
  if (res.status == 400 && !req.method.empty() && !known.count(req.method)) {
    // httplib refuses a method it does not know before it reads the path.
    const Response e = error_response(400, "bad_request",
                                      "the request line could not be read: unknown method '" +
                                          req.method.substr(0, 20) +
                                          "' (use GET, POST, ...) or a malformed line");
    res.set_content(e.body, e.content_type);
    security_headers(req.path, res);
    return HandlerResponse::Handled;
  }
  const auto [code, message] = describe_status(res.status, max_body);
  const Response e = error_response(res.status, code, message);
  res.set_content(e.body, e.content_type);
  security_headers(req.path, res);
  return HandlerResponse::Handled;
}

// An exception out of a handler: 500 with its message.
void answer_exception(const httplib::Request& req, httplib::Response& res,
                      std::exception_ptr ep) {
  std::string what = "unknown error";
  try {
    if (ep) std::rethrow_exception(ep);
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
  }
  const Response e = error_response(500, "internal_error", what);
  res.status = 500;
  res.set_content(e.body, e.content_type);
  security_headers(req.path, res);
}

}  // namespace

Server::Server(ServerOptions options, Api& api)
    : options_(std::move(options)) {
  if (!(options_.request_timeout_s > 0 && options_.request_timeout_s <= 3600))
    throw std::invalid_argument("request_timeout_s must be in (0, 3600] s, got " +
                                std::to_string(options_.request_timeout_s));
  impl_ = std::make_unique<Impl>(options_.request_timeout_s);
  auto& http = impl_->http;
  http.set_payload_max_length(options_.max_body_bytes);
  http.set_read_timeout(5);
  http.set_write_timeout(10);
  http.set_keep_alive_timeout(2);
  // httplib holds a pool thread per connection until it ends, and its default pool on a 2-core
  // machine has 8 threads: 8 clients stalled mid-headers (each cut off only after the 5 s read
  // timeout) kept every other request waiting 5 s, 40 of them 34 s. 64 threads raise that bar.
  http.new_task_queue = [] { return new httplib::ThreadPool(kHttpThreads); };
  // httplib sends headers and body in separate writes: with Nagle's algorithm the body waited
  // for the client's delayed ACK, 40 ms on every keep-alive response.
  http.set_tcp_nodelay(true);
  const std::size_t max_body = options_.max_body_bytes;

  http.set_logger([](const httplib::Request&, const httplib::Response&) {
    DeadlineHttpServer::response_written();  // httplib logs after writing the response
  });
  const auto handler = [&api](const httplib::Request& req, httplib::Response& res) {
    forward_to_api(api, req, res);
  };
  http.set_pre_routing_handler([&api](const httplib::Request& req, httplib::Response& res) {
    return before_routing(api, req, res);
  });
  // Every path, every method: Api does the routing (and answers 404/405 itself).
  const std::string any = R"([\s\S]*)";
  http.Get(any, handler);
  http.Post(any, handler);
  http.Put(any, handler);
  http.Patch(any, handler);
  http.Delete(any, handler);
  http.Options(any, handler);
  http.set_error_handler(httplib::Server::HandlerWithResponse(
      [max_body](const httplib::Request& req, httplib::Response& res) {
        return answer_http_error(req, res, max_body);
      }));
  http.set_exception_handler(answer_exception);
}

Server::~Server() = default;

bool Server::bind(std::string& error) {
  auto& http = impl_->http;
  errno = 0;
  bool ok = false;
  if (options_.port == 0) {
    port_ = http.bind_to_any_port(options_.bind);
    ok = port_ > 0;
  } else {
    ok = http.bind_to_port(options_.bind, options_.port);
    port_ = options_.port;
  }
  if (!ok) {
    error = "cannot listen on " + options_.bind + ":" + std::to_string(options_.port) +
            (errno ? std::string(" (") + std::strerror(errno) + ")" : std::string());
  }
  return ok;
}

void Server::serve() { impl_->http.listen_after_bind(); }

void Server::stop() { impl_->http.stop(); }

std::size_t Server::requests_timed_out() const { return impl_->http.cut_off(); }

}  // namespace ss::api
