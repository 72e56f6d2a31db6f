#pragma once
// The HTTP side of the service: cpp-httplib in front of Api. Every method and path goes to
// Api::handle(), so routing, 404/405 and JSON errors live in one place; httplib's own refusals
// (oversized body, unreadable request) get the same JSON error shape.
#include <memory>
#include <string>

#include "api/api.hpp"

namespace ss::api {

struct ServerOptions {
  std::string bind = "127.0.0.1";
  int port = 8080;  // 0: any free port (see Server::port())
  std::size_t max_body_bytes = 1 << 20;
  // A request must arrive whole (request line, headers and body) within this many seconds
  // of its connection opening or of the previous response on it; otherwise it is answered
  // 408 and the connection closed. httplib's own timeout bounds each read only, so a client
  // trickling a byte every few seconds would otherwise hold a connection thread forever.
  double request_timeout_s = 10.0;
};

class Server {
 public:
  Server(ServerOptions options, Api& api);
  ~Server();
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds the socket; false (with `error` set) if the address cannot be used.
  bool bind(std::string& error);
  int port() const { return port_; }
  void serve();  // blocks until stop()
  void stop();   // from any thread
  // Connections answered 408 because their request did not arrive within request_timeout_s.
  std::size_t requests_timed_out() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  ServerOptions options_;
  int port_ = 0;
};

// Loopback addresses (127.0.0.0/8, ::1, localhost) need no token.
bool is_loopback(const std::string& address);

}  // namespace ss::api
