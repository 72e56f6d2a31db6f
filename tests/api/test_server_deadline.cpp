// The HTTP server's whole-request deadline: a client that trickles its request (each byte
// inside httplib's per-read timeout) is answered 408 and cut off once the request has taken
// longer than ServerOptions::request_timeout_s, while others are served meanwhile and a
// keep-alive connection's clock restarts with every response.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include "api/api.hpp"
#include "api/server.hpp"
#include "db/store.hpp"
#include "tests/temp_dir.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// A blocking TCP client with a receive timeout.
class Client {
 public:
  explicit Client(int port) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd_ < 0) throw std::runtime_error("socket failed");
    timeval tv{5, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0)
      throw std::runtime_error("connect failed");
  }
  ~Client() { ::close(fd_); }
  bool send(const std::string& s) {
    return ::send(fd_, s.data(), s.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(s.size());
  }
  // Reads until the peer closes or `until` appears; "" on timeout with nothing read.
  std::string receive(const std::string& until = "") {
    std::string out;
    char buf[4096];
    for (;;) {
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) break;
      out.append(buf, static_cast<size_t>(n));
      if (!until.empty() && out.find(until) != std::string::npos) break;
    }
    return out;
  }
  // One keep-alive GET; returns the response head and body (/api/health's is small).
  std::string get(const std::string& path) {
    if (!send("GET " + path + " HTTP/1.1\r\nHost: x\r\n\r\n")) return "";
    return receive("}");
  }

 private:
  int fd_ = -1;
};

class ServerFixture {
 public:
  explicit ServerFixture(double request_timeout_s)
      : store_(dir_.file("store.db")), api_({}, store_, runner()) {
    ss::api::ServerOptions o;
    o.port = 0;
    o.request_timeout_s = request_timeout_s;
    server_ = std::make_unique<ss::api::Server>(o, api_);
    std::string error;
    if (!server_->bind(error)) throw std::runtime_error(error);
    thread_ = std::thread([this] { server_->serve(); });
  }
  ~ServerFixture() {
    server_->stop();
    thread_.join();
  }
  int port() const { return server_->port(); }
  ss::api::Server& server() { return *server_; }

 private:
  static ss::api::RunnerControl runner() {
    ss::api::RunnerControl r;
    r.active_campaign = [] { return std::int64_t{0}; };
    r.active_calibration = [] { return std::int64_t{0}; };
    r.wake = [] {};
    r.wake_calibrations = [] {};
    return r;
  }
  ss::testing::TempDir dir_{"ss-api-deadline"};
  ss::db::Store store_;
  ss::api::Api api_;
  std::unique_ptr<ss::api::Server> server_;
  std::thread thread_;
};

}  // namespace

TEST(ServerDeadline, TricklingHeadersAreAnswered408AtTheLimitWhileOthersAreServed) {
  const double limit = 1.0;
  ServerFixture f(limit);
  Client slow(f.port());
  ASSERT_TRUE(slow.send("GET /api/health HTTP/1.1\r\nHost: x\r\nX-Slow: "));
  const auto t0 = Clock::now();
  // One byte every 100 ms: far inside httplib's 5 s per-read timeout.
  bool cut = false;
  while (seconds_since(t0) < 4 * limit) {
    if (!slow.send("a")) {
      cut = true;
      break;
    }
    // Another client is served normally meanwhile.
    if (seconds_since(t0) > 0.3 && seconds_since(t0) < 0.5) {
      Client other(f.port());
      EXPECT_NE(other.get("/api/health").find("HTTP/1.1 200"), std::string::npos);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  const std::string reply = slow.receive();
  const double waited = seconds_since(t0);
  EXPECT_TRUE(cut || waited < 4 * limit);
  EXPECT_NE(reply.find("HTTP/1.1 408"), std::string::npos) << reply;
  EXPECT_NE(reply.find("\"request_timeout\""), std::string::npos) << reply;
  // Not before the limit, and within the watchdog's tick (limit/4) plus scheduling slack.
  EXPECT_GE(waited, limit);
  EXPECT_LT(waited, 3 * limit);
  EXPECT_EQ(f.server().requests_timed_out(), 1u);
}

TEST(ServerDeadline, ATrickledBodyIsCutOffToo) {
  const double limit = 1.0;
  ServerFixture f(limit);
  Client slow(f.port());
  ASSERT_TRUE(slow.send("POST /api/campaigns HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                        "Content-Length: 200\r\n\r\n{"));
  const auto t0 = Clock::now();
  while (seconds_since(t0) < 4 * limit && slow.send(" "))
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const std::string reply = slow.receive();
  EXPECT_NE(reply.find("HTTP/1.1 408"), std::string::npos) << reply;
  EXPECT_LT(seconds_since(t0), 4 * limit);
  EXPECT_EQ(f.server().requests_timed_out(), 1u);
}

TEST(ServerDeadline, KeepAliveClockRestartsWithEveryResponse) {
  // Four requests on one connection, 0.4 s apart: 1.2 s in all, more than the 1 s limit, but
  // each request arrives within it.
  const double limit = 1.0;
  ServerFixture f(limit);
  Client c(f.port());
  for (int i = 0; i < 4; ++i) {
    if (i) std::this_thread::sleep_for(std::chrono::milliseconds(400));
    const std::string r = c.get("/api/health");
    EXPECT_NE(r.find("HTTP/1.1 200"), std::string::npos) << "request " << i << ": " << r;
  }
  EXPECT_EQ(f.server().requests_timed_out(), 0u);
}

TEST(ServerDeadline, ALimitOutsideItsRangeIsRefused) {
  ss::testing::TempDir dir{"ss-api-deadline"};
  ss::db::Store store(dir.file("store.db"));
  ss::api::Api api({}, store, {});
  for (const double bad : {0.0, -1.0, 3601.0}) {
    ss::api::ServerOptions o;
    o.port = 0;
    o.request_timeout_s = bad;
    try {
      ss::api::Server s(o, api);
      ADD_FAILURE() << "request_timeout_s " << bad << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("request_timeout_s"), std::string::npos) << e.what();
    }
  }
}
