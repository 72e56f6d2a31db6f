// The REST service end to end: `spreadsense serve` (SS_BINARY) as a child process on a free
// loopback port with a temporary store, driven by a raw HTTP/1.1 client (so malformed requests
// reach the server exactly as written). Expected values come from closed forms (the function
// scene's Ishigami and linear functions), not from the server's own output.

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "db/sqlite.hpp"
#include "engine/input_error.hpp"
#include "tests/temp_dir.hpp"

using ss::json;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

struct TempDir : ss::testing::TempDir {
  TempDir() : ss::testing::TempDir("ss-api") {}
};

struct HttpResult {
  int status = 0;                              // 0: no response
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
  json json_body() const { return json::parse(body, nullptr, false); }
};

int connect_loopback(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  timeval tv{20, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  return fd;
}

// Sends `bytes` as written and reads one response (by Content-Length, else until EOF).
// `half_close`: shut the write side after sending (a client that stops mid-body).
HttpResult raw_request(int port, const std::string& bytes, bool half_close = false) {
  HttpResult r;
  const int fd = connect_loopback(port);
  if (fd < 0) return r;
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;  // the server may answer (413) and close before reading everything
    sent += static_cast<std::size_t>(n);
  }
  if (half_close) ::shutdown(fd, SHUT_WR);
  std::string in;
  char buf[65536];
  std::size_t header_end = std::string::npos, want = std::string::npos;
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    in.append(buf, static_cast<std::size_t>(n));
    if (header_end == std::string::npos) {
      header_end = in.find("\r\n\r\n");
      if (header_end != std::string::npos) {
        std::istringstream hs(in.substr(0, header_end));
        std::string line;
        std::getline(hs, line);
        if (line.size() >= 12) r.status = std::atoi(line.substr(9, 3).c_str());
        while (std::getline(hs, line)) {
          if (!line.empty() && line.back() == '\r') line.pop_back();
          const auto colon = line.find(':');
          if (colon == std::string::npos) continue;
          std::string k = line.substr(0, colon), v = line.substr(colon + 1);
          for (auto& c : k) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
          v.erase(0, v.find_first_not_of(' '));
          r.headers[k] = v;
        }
        if (r.headers.count("content-length"))
          want = header_end + 4 + std::stoul(r.headers["content-length"]);
        else if (r.status == 204 || r.status == 304)
          want = header_end + 4;
      }
    }
    if (want != std::string::npos && in.size() >= want) break;
  }
  ::close(fd);
  if (header_end != std::string::npos) r.body = in.substr(header_end + 4);
  if (want != std::string::npos && r.body.size() > want - header_end - 4)
    r.body.resize(want - header_end - 4);
  return r;
}

HttpResult request(int port, const std::string& method, const std::string& target,
                   const std::string& body = "",
                   const std::map<std::string, std::string>& headers = {},
                   bool send_length = true) {
  std::string req = method + " " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
  for (const auto& [k, v] : headers) req += k + ": " + v + "\r\n";
  if (send_length && (!body.empty() || method == "POST" || method == "PUT" || method == "PATCH"))
    req += "Content-Length: " + std::to_string(body.size()) + "\r\n";
  req += "\r\n" + body;
  return raw_request(port, req);
}

const std::map<std::string, std::string> kJson = {{"Content-Type", "application/json"}};

HttpResult post_json(int port, const std::string& target, const json& body,
                     std::map<std::string, std::string> headers = kJson) {
  return request(port, "POST", target, body.dump(), headers);
}

// `spreadsense serve` on a free loopback port; its first stdout line gives the URL.
class ServerProcess {
 public:
  ServerProcess(const std::string& db, std::vector<std::string> extra = {}) {
    std::vector<std::string> args = {
        SS_BINARY, "serve",     "--db", db,         "--port",
        "0",       "--workers", "2",    "--static", std::string(SS_SOURCE_DIR) + "/web_static"};
    args.insert(args.end(), extra.begin(), extra.end());
    int out[2];
    EXPECT_EQ(::pipe2(out, O_CLOEXEC), 0);
    log_ = db + ".serve.log";
    pid_ = ::fork();
    if (pid_ == 0) {
      const int err = ::open(log_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(out[1], STDOUT_FILENO);
      ::dup2(err, STDERR_FILENO);
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    ::close(out[1]);
    out_fd_ = out[0];
    std::string line;
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (line.find('\n') == std::string::npos && std::chrono::steady_clock::now() < deadline) {
      pollfd p{out_fd_, POLLIN, 0};
      if (::poll(&p, 1, 200) <= 0) continue;
      char c[256];
      const ssize_t n = ::read(out_fd_, c, sizeof c);
      if (n <= 0) break;
      line.append(c, static_cast<std::size_t>(n));
    }
    const auto at = line.find("http://127.0.0.1:");
    if (at != std::string::npos) port_ = std::atoi(line.c_str() + at + 17);
  }
  ~ServerProcess() { stop(SIGTERM); }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  int port() const { return port_; }
  // Returns the exit status (or 128 + signal).
  int stop(int sig) {
    if (pid_ <= 0) return exit_;
    ::kill(pid_, sig);
    int status = 0;
    for (int i = 0; i < 300; ++i) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) break;
      if (i == 299) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
      }
      std::this_thread::sleep_for(50ms);
    }
    pid_ = -1;
    if (out_fd_ >= 0) ::close(out_fd_);
    out_fd_ = -1;
    exit_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    return exit_;
  }
  std::string log() const {
    std::ifstream f(log_);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  }

 private:
  pid_t pid_ = -1;
  int out_fd_ = -1;
  int port_ = 0;
  int exit_ = -1;
  std::string log_;
};

// Runs `spreadsense ARGS...`, returns the exit code and stderr.
std::pair<int, std::string> run_cli(std::vector<std::string> args, const std::string& err_path) {
  args.insert(args.begin(), SS_BINARY);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, STDOUT_FILENO);
    ::dup2(err, STDERR_FILENO);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  std::ifstream f(err_path);
  std::stringstream ss;
  ss << f.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), ss.str()};
}

json wait_for_campaign(int port, std::int64_t id, const std::set<std::string>& until,
                       std::chrono::seconds limit = 120s) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  json c;
  while (std::chrono::steady_clock::now() < deadline) {
    c = request(port, "GET", "/api/campaigns/" + std::to_string(id)).json_body();
    if (c.is_object() && until.count(c.value("status", ""))) return c;
    std::this_thread::sleep_for(100ms);
  }
  ADD_FAILURE() << "campaign " << id << " did not reach the wanted status: " << c.dump();
  return c;
}

// What the store holds, table by table, plus SQLite's integrity check.
std::map<std::string, std::int64_t> row_counts(const std::string& db) {
  ss::db::Connection conn(db);
  std::map<std::string, std::int64_t> out;
  for (const char* table : {"campaigns", "runs", "campaign_runs", "metrics", "series", "events"}) {
    auto st = conn.prepare(std::string("SELECT count(*) FROM ") + table);
    st.step();
    out[table] = st.int64_at(0);
  }
  auto st = conn.prepare("PRAGMA integrity_check");
  st.step();
  out[std::string("integrity:") + st.text_at(0)] = 1;
  return out;
}

json function_oat(const std::string& name) {
  return {{"name", name},
          {"base", {{"preset", "function"}}},
          {"factors",
           {{{"param", "x1"}, {"levels", {-1.0, 0.0, 1.0}}},
            {{"param", "x2"}, {"levels", {-1.0, 0.0, 1.0}}}}},
          {"design", {{"type", "oat"}}},
          {"replicates", {{"same_initial_state", 3}}},
          {"limits", {{"max_runs", 100}, {"run_timeout_s", 60}}}};
}

// Ishigami at x3 = 0 (a = 7, b = 0.1): sin x1 + 7 sin^2 x2.
double ishigami(double x1, double x2) { return std::sin(x1) + 7.0 * std::sin(x2) * std::sin(x2); }

std::vector<std::vector<std::string>> parse_csv(const std::string& text) {
  std::vector<std::vector<std::string>> rows(1);
  std::string field;
  bool quoted = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      rows.back().push_back(field);
      field.clear();
    } else if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') {
      rows.back().push_back(field);
      field.clear();
      rows.emplace_back();
      ++i;
    } else {
      field += c;
    }
  }
  if (rows.back().empty()) rows.pop_back();
  return rows;
}

// ---------------------------------------------------------------- calibrations

// y = c . x on the function scene, without noise: a closed form to check the fit against.
json linear_fn_scene(std::vector<double> c) {
  json s = {{"kind", "function"}, {"name", "linear"}, {"coefficients", c},
            {"noise_std", 0.0},   {"seed", 1},        {"replicate", 0}};
  for (std::size_t i = 0; i < c.size(); ++i) s["x" + std::to_string(i + 1)] = 0.0;
  return s;
}

// Targets A = x1 + 2 x2 = 1.7 and B = 3 x1 - x2 = 0.2: the unique solution is x = (0.3, 0.7).
constexpr double kLinearSigma = 0.02;
json linear_calibration(const std::string& name) {
  return {{"name", name},
          {"free",
           {{{"param", "x1"}, {"bounds", {0.0, 1.0}}, {"start", 0.8}},
            {{"param", "x2"}, {"bounds", {0.0, 1.0}}, {"start", 0.2}}}},
          {"targets",
           {{{"name", "A"},
             {"metric", "y"},
             {"value", 1.7},
             {"sigma", kLinearSigma},
             {"scene", linear_fn_scene({1, 2})}},
            {{"name", "B"},
             {"metric", "y"},
             {"value", 0.2},
             {"sigma", kLinearSigma},
             {"scene", linear_fn_scene({3, -1})}}}},
          {"method", {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", 40}}},
          {"analysis", {{"replicates", 1}}}};
}

// A packing scene (a couple of seconds a run): slow enough to be caught running.
// A DEM calibration whose runs take about a second of CPU each (150 particles; the preset's
// 400 took 2.3 s, and under load the tests that wait for several of them ran out of time).
json packing_calibration(const std::string& name, int seed, int max_evaluations) {
  return {
      {"name", name},
      {"base",
       {{"preset", "packing"},
        {"overrides", {{"seed", seed}, {"settle_time_s", 0.004}, {"particles", 150}}}}},
      {"free", {{{"param", "restitution"}, {"contact", "po/po"}, {"bounds", {0.2, 0.9}}}}},
      {"targets", {{{"metric", "packing_fraction"}, {"value", 0.5}, {"sigma", 0.01}}}},
      {"method",
       {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", max_evaluations}}},
      {"analysis", {{"replicates", 1}}},
      {"limits", {{"run_timeout_s", 300}}}};
}

json wait_for_calibration(int port, std::int64_t id, const std::set<std::string>& until,
                          std::chrono::seconds limit = 120s) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  json c;
  while (std::chrono::steady_clock::now() < deadline) {
    c = request(port, "GET", "/api/calibrations/" + std::to_string(id)).json_body();
    if (c.is_object() && until.count(c.value("status", ""))) return c;
    std::this_thread::sleep_for(100ms);
  }
  ADD_FAILURE() << "calibration " << id << " did not reach the wanted status: " << c.dump();
  return c;
}

std::int64_t count_rows(const std::string& db, const std::string& sql) {
  ss::db::Connection conn(db);
  auto st = conn.prepare(sql);
  st.step();
  return st.int64_at(0);
}

class ApiTest : public ::testing::Test {
 protected:
  TempDir dir;
  std::string db() const { return dir.path + "/store.db"; }
};

}  // namespace

TEST_F(ApiTest, FunctionCampaignFromSubmissionToSensitivity) {
  ServerProcess server(db());
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();

  const auto health = request(port, "GET", "/api/health");
  ASSERT_EQ(health.status, 200);
  EXPECT_EQ(health.json_body()["status"], "ok");

  const auto created = post_json(port, "/api/campaigns", function_oat("oat-flow"));
  ASSERT_EQ(created.status, 201) << created.body;
  const auto id = created.json_body()["id"].get<std::int64_t>();
  EXPECT_EQ(created.headers.at("location"), "/api/campaigns/" + std::to_string(id));
  // reference + 2 levels of x1 + 2 of x2, and 2 more runs of the reference.
  EXPECT_EQ(created.json_body()["total"], 7);

  const json done = wait_for_campaign(port, id, {"done", "failed", "cancelled"});
  ASSERT_EQ(done["status"], "done") << done.dump();
  EXPECT_EQ(done["done"], 7);
  EXPECT_EQ(done["queued"], 0);
  EXPECT_EQ(done["running"], 0);
  EXPECT_EQ(done["eta_s"], 0.0);
  EXPECT_EQ(done["design"], "oat");
  EXPECT_EQ(done["factors"], json({"x1", "x2"}));
  for (const char* key : {"id", "name", "status", "total", "done", "failed", "running", "queued",
                          "unstable", "cancelled", "eta_s"})
    EXPECT_TRUE(done.contains(key)) << key;

  // Listed, with the same counts.
  const auto list = request(port, "GET", "/api/campaigns").json_body();
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["id"], id);
  EXPECT_EQ(list[0]["done"], 7);

  // Runs carry the factors and the closed-form value.
  const auto runs =
      request(port, "GET", "/api/campaigns/" + std::to_string(id) + "/runs").json_body();
  ASSERT_EQ(runs["runs"].size(), 7u);
  std::string some_hash;
  for (const auto& r : runs["runs"]) {
    EXPECT_EQ(r["status"], "done");
    const double x1 = r["factors"]["x1"], x2 = r["factors"]["x2"];
    EXPECT_NEAR(r["metrics"]["y"].get<double>(), ishigami(x1, x2), 1e-12);
    if (x1 == 1.0) some_hash = r["run_hash"];
  }
  ASSERT_FALSE(some_hash.empty());

  // One run: its resolved scene and metrics.
  const auto run = request(port, "GET", "/api/runs/" + some_hash);
  ASSERT_EQ(run.status, 200) << run.body;
  const auto rj = run.json_body();
  EXPECT_EQ(rj["scene"]["kind"], "function");
  EXPECT_EQ(rj["scene"]["x1"], 1.0);
  EXPECT_NEAR(rj["metrics"]["y"].get<double>(), std::sin(1.0), 1e-12);
  EXPECT_TRUE(rj["series"].contains("timings"));

  // results.csv: RFC 4180 (CRLF), one row per point run, factors then metrics.
  const auto csv = request(port, "GET", "/api/campaigns/" + std::to_string(id) + "/results.csv");
  ASSERT_EQ(csv.status, 200);
  EXPECT_EQ(csv.headers.at("content-type").rfind("text/csv", 0), 0u);
  EXPECT_NE(csv.body.find("\r\n"), std::string::npos);
  const auto rows = parse_csv(csv.body);
  ASSERT_EQ(rows.size(), 8u);
  const std::vector<std::string> header = {
      "point_index", "replicate_kind", "replicate_index", "run_hash", "status", "x1", "x2", "y"};
  EXPECT_EQ(rows[0], header);
  for (std::size_t i = 1; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), header.size());
    EXPECT_EQ(rows[i][4], "done");
    EXPECT_NEAR(std::stod(rows[i][7]), ishigami(std::stod(rows[i][5]), std::stod(rows[i][6])),
                1e-12);
  }

  // Sensitivity: OAT effects are max - min of the level means.
  const auto sens = request(port, "GET", "/api/campaigns/" + std::to_string(id) + "/sensitivity");
  ASSERT_EQ(sens.status, 200);
  const auto oat = sens.json_body()["oat"]["y"];
  EXPECT_NEAR(oat["x1"]["effect"].get<double>(), 2 * std::sin(1.0), 1e-12);
  EXPECT_NEAR(oat["x2"]["effect"].get<double>(), 7 * std::sin(1.0) * std::sin(1.0), 1e-12);
  EXPECT_EQ(oat["x1"]["n"], json({1, 3, 1}));  // the reference and its two replicates

  // The same file again is the same campaign, not a second one.
  const auto again = post_json(port, "/api/campaigns", function_oat("oat-flow"));
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(again.json_body()["id"], id);
  EXPECT_EQ(again.json_body()["created"], false);

  // Morris on a linear function: mu* is each coefficient, sigma 0.
  const json morris = {{"name", "morris-linear"},
                       {"base",
                        {{"preset", "function"},
                         {"overrides",
                          {{"name", "linear"},
                           {"coefficients", {1.0, -2.0, 4.0}},
                           {"a", nullptr},
                           {"b", nullptr}}}}},
                       {"factors",
                        {{{"param", "x1"}, {"bounds", {0, 1}}},
                         {{"param", "x2"}, {"bounds", {0, 1}}},
                         {{"param", "x3"}, {"bounds", {0, 1}}}}},
                       {"design", {{"type", "morris"}, {"r", 6}, {"levels", 4}, {"seed", 3}}}};
  const auto m = post_json(port, "/api/campaigns", morris);
  ASSERT_EQ(m.status, 201) << m.body;
  const auto mid = m.json_body()["id"].get<std::int64_t>();
  EXPECT_EQ(m.json_body()["total"], 6 * 4);
  ASSERT_EQ(wait_for_campaign(port, mid, {"done", "failed"})["status"], "done");
  const auto ms =
      request(port, "GET", "/api/campaigns/" + std::to_string(mid) + "/sensitivity").json_body();
  const double coef[] = {1.0, 2.0, 4.0};
  for (int i = 0; i < 3; ++i) {
    const auto e = ms["morris"]["y"]["x" + std::to_string(i + 1)];
    EXPECT_NEAR(e["mu_star"].get<double>(), coef[i], 1e-9) << e.dump();
    EXPECT_NEAR(e["sigma"].get<double>(), 0.0, 1e-9) << e.dump();
  }
  EXPECT_EQ(server.stop(SIGTERM), 0) << server.log();
}

TEST_F(ApiTest, BadRequestsAreRefusedClearlyAndChangeNothing) {
  ServerProcess server(db());
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  const auto created = post_json(port, "/api/campaigns", function_oat("kept"));
  ASSERT_EQ(created.status, 201) << created.body;
  const auto id = created.json_body()["id"].get<std::int64_t>();
  ASSERT_EQ(wait_for_campaign(port, id, {"done"})["status"], "done");
  const std::string cid = std::to_string(id);
  const std::string hash =
      request(port, "GET", "/api/campaigns/" + cid + "/runs").json_body()["runs"][0]["run_hash"];

  const std::string campaigns_before = request(port, "GET", "/api/campaigns").body;
  const auto rows_before = row_counts(db());
  ASSERT_EQ(rows_before.count("integrity:ok"), 1u);

  auto spec_with = [](const std::function<void(json&)>& edit) {
    json j = function_oat("refused");
    edit(j);
    return j.dump();
  };
  const json pull_off = {
      {"name", "range"},
      {"base", {{"preset", "pull_off"}}},
      {"factors", {{{"param", "restitution"}, {"contact", "po/po"}, {"levels", {0.5, 1.5}}}}},
      {"design", {{"type", "oat"}}}};
  std::string deep = "1";
  for (int i = 0; i < 200; ++i) deep = "[" + deep + "]";
  const std::string too_big(1100 * 1024, ' ');
  const auto J = kJson;

  struct Bad {
    std::string what, method, target, body;
    std::map<std::string, std::string> headers;
    int status;
    std::string code;
    std::string field = "";  // expected field, if the refusal names one
  };
  const std::vector<Bad> catalogue = {
      {"truncated JSON", "POST", "/api/campaigns", R"({"name":)", J, 400, "malformed_json"},
      {"not JSON at all", "POST", "/api/campaigns", "name=x", J, 400, "malformed_json"},
      {"trailing garbage", "POST", "/api/campaigns", function_oat("x").dump() + "}", J, 400,
       "malformed_json"},
      {"invalid UTF-8", "POST", "/api/campaigns", "{\"name\": \"\xff\xfe\"}", J, 400,
       "malformed_json"},
      {"empty body", "POST", "/api/campaigns", "", J, 400, "empty_body"},
      {"nesting bomb", "POST", "/api/campaigns", spec_with([&](json& j) {
         j["base"]["overrides"] = {{"x1", json::parse(deep)}};
       }),
       J, 400, "too_deep"},
      {"text/plain body",
       "POST",
       "/api/campaigns",
       function_oat("x").dump(),
       {{"Content-Type", "text/plain"}},
       415,
       "unsupported_media_type"},
      {"no content type",
       "POST",
       "/api/campaigns",
       function_oat("x").dump(),
       {},
       415,
       "unsupported_media_type"},
      {"form content type",
       "POST",
       "/api/campaigns",
       "name=x",
       {{"Content-Type", "application/x-www-form-urlencoded"}},
       415,
       "unsupported_media_type"},
      {"other charset",
       "POST",
       "/api/campaigns",
       function_oat("x").dump(),
       {{"Content-Type", "application/json; charset=latin1"}},
       415,
       "unsupported_media_type"},
      {"body is an array", "POST", "/api/campaigns", "[1, 2]", J, 422, "invalid_campaign"},
      {"body is a string", "POST", "/api/campaigns", "\"campaign\"", J, 422, "invalid_campaign"},
      {"unknown field", "POST", "/api/campaigns", spec_with([](json& j) { j["colour"] = "red"; }),
       J, 422, "invalid_campaign", "colour"},
      {"name of the wrong type", "POST", "/api/campaigns",
       spec_with([](json& j) { j["name"] = 42; }), J, 422, "invalid_campaign", "name"},
      {"empty name", "POST", "/api/campaigns", spec_with([](json& j) { j["name"] = ""; }), J, 422,
       "invalid_campaign", "name"},
      {"no factors", "POST", "/api/campaigns", spec_with([](json& j) { j.erase("factors"); }), J,
       422, "invalid_campaign", "factors"},
      {"empty factors", "POST", "/api/campaigns",
       spec_with([](json& j) { j["factors"] = json::array(); }), J, 422, "invalid_campaign",
       "factors"},
      {"unknown design", "POST", "/api/campaigns",
       spec_with([](json& j) { j["design"]["type"] = "taguchi"; }), J, 422, "invalid_campaign",
       "design.type"},
      {"unknown preset", "POST", "/api/campaigns",
       spec_with([](json& j) { j["base"]["preset"] = "nope"; }), J, 422, "invalid_campaign",
       "base.preset"},
      {"level of the wrong type", "POST", "/api/campaigns", spec_with([](json& j) {
         j["factors"][0]["levels"] = {"low", "high"};
       }),
       J, 422, "invalid_campaign"},
      {"level out of the scene's range", "POST", "/api/campaigns", pull_off.dump(), J, 422,
       "invalid_campaign", "factors[0].levels[1]"},
      {"seed as a factor", "POST", "/api/campaigns",
       spec_with([](json& j) { j["factors"][0]["param"] = "seed"; }), J, 422, "invalid_campaign",
       "factors[0].param"},
      {"unknown contact type", "POST", "/api/campaigns",
       pull_off.dump().replace(pull_off.dump().find("po/po"), 5, "po/xx"), J, 422,
       "invalid_campaign", "factors[0].contact"},
      {"design over max_runs", "POST", "/api/campaigns", spec_with([](json& j) {
         j["design"] = {{"type", "sobol"}, {"n", 4096}, {"seed", 1}};
         for (auto& f : j["factors"]) {
           f.erase("levels");
           f["bounds"] = {0, 1};
         }
         j.erase("replicates");
       }),
       J, 422, "invalid_campaign", "design"},
      {"bounds the wrong way round", "POST", "/api/campaigns", spec_with([](json& j) {
         j["design"] = {{"type", "lhs"}, {"n", 4}, {"seed", 1}};
         for (auto& f : j["factors"]) {
           f.erase("levels");
           f["bounds"] = {1, 0};
         }
         j.erase("replicates");
       }),
       J, 422, "invalid_campaign", "factors[0].bounds"},
      {"negative replicates", "POST", "/api/campaigns",
       spec_with([](json& j) { j["replicates"]["same_initial_state"] = -1; }), J, 422,
       "invalid_campaign"},
      {"query on POST", "POST", "/api/campaigns?force=1", function_oat("x").dump(), J, 400,
       "unknown_parameter", "force"},
      {"body over 1 MiB", "POST", "/api/campaigns", too_big, J, 413, "payload_too_large"},
      {"unknown campaign", "GET", "/api/campaigns/999999", "", {}, 404, "not_found", "id"},
      {"campaign id not a number", "GET", "/api/campaigns/abc", "", {}, 400, "invalid_id", "id"},
      {"campaign id zero", "GET", "/api/campaigns/0", "", {}, 400, "invalid_id", "id"},
      {"campaign id negative", "GET", "/api/campaigns/-3/runs", "", {}, 400, "invalid_id", "id"},
      {"campaign id overflowing",
       "GET",
       "/api/campaigns/99999999999999999999999",
       "",
       {},
       400,
       "invalid_id",
       "id"},
      {"report of an unknown campaign",
       "GET",
       "/api/campaigns/424242/sensitivity",
       "",
       {},
       404,
       "not_found",
       "id"},
      {"CSV of an unknown campaign",
       "GET",
       "/api/campaigns/424242/results.csv",
       "",
       {},
       404,
       "not_found",
       "id"},
      {"run id not hex", "GET", "/api/runs/not-a-hash", "", {}, 400, "invalid_id", "hash"},
      {"run id upper case",
       "GET",
       "/api/runs/" + std::string(64, 'A'),
       "",
       {},
       400,
       "invalid_id",
       "hash"},
      {"unknown run", "GET", "/api/runs/" + std::string(64, 'a'), "", {}, 404, "not_found", "hash"},
      {"unknown endpoint", "GET", "/api/campaign", "", {}, 404, "not_found"},
      {"unknown sub-resource",
       "GET",
       "/api/campaigns/" + cid + "/delete",
       "",
       {},
       404,
       "not_found"},
      {"unknown query parameter",
       "GET",
       "/api/campaigns?limit=5",
       "",
       {},
       400,
       "unknown_parameter",
       "limit"},
      {"bad series list",
       "GET",
       "/api/campaigns/" + cid + "/runs?series=H_map_um;rm",
       "",
       {},
       400,
       "invalid_parameter",
       "series"},
      {"PUT on the collection", "PUT", "/api/campaigns", "{}", J, 405, "method_not_allowed"},
      {"DELETE a campaign", "DELETE", "/api/campaigns/" + cid, "", {}, 405, "method_not_allowed"},
      {"GET on cancel",
       "GET",
       "/api/campaigns/" + cid + "/cancel",
       "",
       {},
       405,
       "method_not_allowed"},
      {"POST on health", "POST", "/api/health", "{}", J, 405, "method_not_allowed"},
      {"PATCH a run", "PATCH", "/api/runs/" + hash, "{}", J, 405, "method_not_allowed"},
      {"POST a static file", "POST", "/index.html", "{}", J, 405, "method_not_allowed"},
      {"cancel an unknown campaign",
       "POST",
       "/api/campaigns/999999/cancel",
       "",
       {},
       404,
       "not_found",
       "id"},
      {"cancel a finished campaign",
       "POST",
       "/api/campaigns/" + cid + "/cancel",
       "",
       {},
       409,
       "conflict"},
      {"cancel with a body", "POST", "/api/campaigns/" + cid + "/cancel", R"({"force": true})", J,
       422, "invalid_body"},
      {"cancel with broken JSON", "POST", "/api/campaigns/" + cid + "/cancel", "{", J, 400,
       "malformed_json"},
      // Encodings: what UTF-8 and JSON forbid, whatever the bytes look like decoded.
      {"number too large for a double", "POST", "/api/campaigns",
       R"({"name": "big", "factors": [{"param": "x1", "levels": [0, 1e400]}]})", J, 400,
       "malformed_json"},
      {"NaN literal", "POST", "/api/campaigns", R"({"name": "nan", "x": NaN})", J, 400,
       "malformed_json"},
      {"unpaired surrogate escape", "POST", "/api/campaigns", R"({"name": "\ud800"})", J, 400,
       "malformed_json"},
      {"overlong UTF-8 for '.'", "POST", "/api/campaigns", "{\"name\": \"\xc0\xae\xc0\xae\"}", J,
       400, "malformed_json"},
      {"UTF-16 body", "POST", "/api/campaigns", std::string("\xff\xfe{\0}\0", 6), J, 400,
       "malformed_json"},
      {"gzip-encoded body", "POST", "/api/campaigns", std::string("\x1f\x8b\x08\0\0\0\0\0", 8),
       {{"Content-Type", "application/json"}, {"Content-Encoding", "gzip"}}, 415,
       "unsupported_encoding"},
      {"control byte in the name", "POST", "/api/campaigns",
       spec_with([](json& j) { j["name"] = std::string("two\nlines"); }), J, 422, "invalid_campaign",
       "name"},
      // Nesting.
      {"100 000 nested arrays", "POST", "/api/campaigns",
       std::string(100000, '[') + std::string(100000, ']'), J, 400, "too_deep"},
      {"nested objects past the limit", "POST", "/api/campaigns",
       [] {
         std::string s;
         for (int i = 0; i < 70; ++i) s += "{\"a\":";
         return s + "1" + std::string(70, '}');
       }(),
       J, 400, "too_deep"},
      // Unknown fields and types below the top level.
      {"unknown field in a factor", "POST", "/api/campaigns",
       spec_with([](json& j) { j["factors"][0]["weight"] = 2; }), J, 422, "invalid_campaign"},
      {"unknown field in the limits", "POST", "/api/campaigns",
       spec_with([](json& j) { j["limits"]["max_cpu"] = 2; }), J, 422, "invalid_campaign"},
      {"levels as a string", "POST", "/api/campaigns",
       spec_with([](json& j) { j["factors"][0]["levels"] = "-1,0,1"; }), J, 422, "invalid_campaign"},
      // Ranges of the limits (spec: max_runs >= 1, run_timeout_s > 0, max_attempts in [1, 100]).
      {"max_runs of zero", "POST", "/api/campaigns",
       spec_with([](json& j) { j["limits"]["max_runs"] = 0; }), J, 422, "invalid_campaign"},
      {"negative run timeout", "POST", "/api/campaigns",
       spec_with([](json& j) { j["limits"]["run_timeout_s"] = -5; }), J, 422, "invalid_campaign"},
      {"101 attempts", "POST", "/api/campaigns",
       spec_with([](json& j) { j["limits"]["max_attempts"] = 101; }), J, 422, "invalid_campaign"},
      {"name of 201 characters", "POST", "/api/campaigns",
       spec_with([](json& j) { j["name"] = std::string(201, 'n'); }), J, 422, "invalid_campaign",
       "name"},
      // Ids in every shape that is not a plain positive decimal / 64 lowercase hex digits.
      {"campaign id with leading zeros", "GET", "/api/campaigns/00" + cid, "", {}, 400, "invalid_id",
       "id"},
      {"campaign id with a plus sign", "GET", "/api/campaigns/+" + cid, "", {}, 400, "invalid_id",
       "id"},
      {"campaign id in exponent form", "GET", "/api/campaigns/1e0", "", {}, 400, "invalid_id", "id"},
      {"campaign id with an encoded space", "GET", "/api/campaigns/%20" + cid, "", {}, 400,
       "invalid_id", "id"},
      {"run id of 65 hex digits", "GET", "/api/runs/" + hash + "a", "", {}, 400, "invalid_id", "hash"},
      {"run id with an encoded NUL", "GET", "/api/runs/" + hash.substr(0, 63) + "%00", "", {}, 400,
       "invalid_id", "hash"},
  };
  ASSERT_GE(catalogue.size(), 74u);
  for (const auto& b : catalogue) {
    const auto r = request(port, b.method, b.target, b.body, b.headers);
    EXPECT_EQ(r.status, b.status) << b.what << ": " << r.body;
    const auto j = r.json_body();
    ASSERT_TRUE(j.is_object() && j.contains("error")) << b.what << ": not a JSON error: " << r.body;
    EXPECT_EQ(j["error"]["code"], b.code) << b.what << ": " << r.body;
    EXPECT_GE(j["error"]["message"].get<std::string>().size(), 8u) << b.what;
    EXPECT_TRUE(j["error"].contains("field")) << b.what;
    if (!b.field.empty()) {
      EXPECT_EQ(j["error"]["field"], b.field) << b.what << ": " << r.body;
    }
    if (b.status == 405) {
      EXPECT_TRUE(r.headers.count("allow")) << b.what;
    }
  }

  // Requests that are broken below the JSON level.
  struct RawBad {
    std::string what, bytes;
    int status;
    bool half_close = false;
  };
  const std::vector<RawBad> raw = {
      {"garbage request line", "HELLO\r\n\r\n", 400},
      {"unknown method", "BREW /api/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n", 400},
      {"TRACE", "TRACE /api/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n", 405},
      {"HTTP/2 preface", "PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n", 400},
      {"body shorter than its Content-Length",
       "POST /api/campaigns HTTP/1.1\r\nHost: x\r\nContent-Type: "
       "application/json\r\nContent-Length: 100\r\n\r\n{\"a\":",
       400, true},
      {"chunked body (its size is not known up front)",
       "POST /api/campaigns HTTP/1.1\r\nHost: x\r\nContent-Type: "
       "application/json\r\nTransfer-Encoding: chunked\r\n"
       "Connection: close\r\n\r\n" +
           [] {
             std::string s;
             for (int i = 0; i < 20; ++i) s += "10000\r\n" + std::string(0x10000, ' ') + "\r\n";
             return s + "0\r\n\r\n";
           }(),
       411},
      {"Content-Length of 10 GB",
       "POST /api/campaigns HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
       "Content-Length: 10000000000\r\nConnection: close\r\n\r\n{}",
       413},
      {"Content-Length not a number",
       "POST /api/campaigns HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
       "Content-Length: lots\r\nConnection: close\r\n\r\n{}",
       400},
      {"two Content-Lengths that disagree (request smuggling)",
       "POST /api/campaigns HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
       "Content-Length: 2\r\nContent-Length: 30\r\nConnection: close\r\n\r\n{}",
       400},
      {"lower-case method", "get /api/health HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
       400},
      {"HTTP/9.9", "GET /api/health HTTP/9.9\r\nHost: x\r\nConnection: close\r\n\r\n", 400},
      {"a 20 kB header line",
       "GET /api/health HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(20000, 'a') +
           "\r\nConnection: close\r\n\r\n",
       400},
      {"a 20 kB request target",
       "GET /api/campaigns?" + std::string(20000, 'a') + " HTTP/1.1\r\nHost: x\r\n\r\n", 414},
  };
  for (const auto& b : raw) {
    const auto r = raw_request(port, b.bytes, b.half_close);
    // A client that hangs up mid-body may get its 400 or just the closed connection.
    if (b.half_close && r.status == 0) continue;
    EXPECT_EQ(r.status, b.status) << b.what << ": " << r.body;
    const auto j = r.json_body();
    EXPECT_TRUE(j.is_object() && j.contains("error")) << b.what << ": " << r.body;
  }

  // A slow client: headers begun, never finished. The server's 5 s read timeout cuts it off
  // and others are served meanwhile.
  {
    const int fd = connect_loopback(port);
    ASSERT_GE(fd, 0);
    const std::string partial = "GET /api/health HTTP/1.1\r\nHost: x\r\nX-Slow: ";
    ASSERT_EQ(::send(fd, partial.data(), partial.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(partial.size()));
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_EQ(request(port, "GET", "/api/health").status, 200);
    char buf[256];
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);  // SO_RCVTIMEO is 20 s
    const double waited =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ::close(fd);
    // Cut off: either the connection just closes or it gets a 400 when its read times out.
    const std::string answer(buf, static_cast<std::size_t>(std::max<ssize_t>(n, 0)));
    EXPECT_TRUE(n <= 0 || answer.rfind("HTTP/1.1 400 ", 0) == 0) << answer;
    EXPECT_GE(waited, 4.0);
    EXPECT_LT(waited, 10.0) << "a stalled client was held for " << waited << " s";
  }

  // Still healthy, and nothing changed.
  EXPECT_EQ(request(port, "GET", "/api/health").status, 200);
  EXPECT_EQ(request(port, "GET", "/api/campaigns").body, campaigns_before);
  EXPECT_EQ(row_counts(db()), rows_before);
  EXPECT_EQ(server.stop(SIGTERM), 0) << server.log();
}

TEST_F(ApiTest, StaticFilesNeverLeaveTheirFolder) {
  // A static folder with one page, and a secret beside it (plus a link pointing at it).
  const std::string root = dir.path + "/static", secret = dir.path + "/secret.txt";
  fs::create_directories(root + "/sub");
  std::ofstream(root + "/index.html") << "<!doctype html><title>t</title>";
  std::ofstream(root + "/sub/page.js") << "export const x = 1;";
  std::ofstream(root + "/.hidden") << "hidden";
  std::ofstream(secret) << "TOP-SECRET";
  fs::create_symlink(secret, root + "/link.txt");
  ServerProcess server(db(), {"--static", root});
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();

  const auto index = request(port, "GET", "/");
  EXPECT_EQ(index.status, 200);
  EXPECT_EQ(index.headers.at("content-type").rfind("text/html", 0), 0u);
  const auto js = request(port, "GET", "/sub/page.js");
  EXPECT_EQ(js.status, 200);
  EXPECT_EQ(js.headers.at("content-type").rfind("text/javascript", 0), 0u);
  // Revalidation: the same ETag gives 304 without a body.
  const auto again =
      request(port, "GET", "/sub/page.js", "", {{"If-None-Match", js.headers.at("etag")}});
  EXPECT_EQ(again.status, 304);

  const std::vector<std::string> attempts = {
      "/../secret.txt",
      "/sub/../../secret.txt",
      "/%2e%2e/secret.txt",
      "/%2E%2E/secret.txt",
      "/..%2fsecret.txt",
      "/sub%2f..%2f..%2fsecret.txt",
      "/%252e%252e/secret.txt",
      "/..\\secret.txt",
      "/sub/..%5c..%5csecret.txt",
      "//" + secret,
      "/" + secret,
      "/link.txt",
      "/.hidden",
      "/sub/./page.js",
      "/index.html%00.js",
      "/%c0%ae%c0%ae/secret.txt",
  };
  for (const auto& target : attempts) {
    const auto r = request(port, "GET", target);
    EXPECT_TRUE(r.status == 400 || r.status == 404) << target << " -> " << r.status;
    EXPECT_EQ(r.body.find("TOP-SECRET"), std::string::npos) << target;
    EXPECT_TRUE(r.json_body().contains("error")) << target << ": " << r.body;
  }
  EXPECT_EQ(request(port, "GET", "/missing.js").status, 404);
  EXPECT_EQ(request(port, "GET", "/api/health").status, 200);
}

TEST_F(ApiTest, TokenGuardsEveryPost) {
  // A non-loopback address without a token is refused before anything listens.
  const std::string err = dir.path + "/err.txt";
  auto [code, text] = run_cli({"serve", "--db", db(), "--bind", "0.0.0.0", "--port", "0"}, err);
  EXPECT_EQ(code, 2);
  EXPECT_NE(text.find("refusing to listen on 0.0.0.0 without a token"), std::string::npos) << text;
  std::tie(code, text) = run_cli({"serve", "--db", db(), "--bind", "10.1.2.3", "--port", "0"}, err);
  EXPECT_EQ(code, 2) << text;
  std::tie(code, text) = run_cli({"serve", "--db", db(), "--token", "short", "--port", "0"}, err);
  EXPECT_EQ(code, 2);
  EXPECT_NE(text.find("16 to 4096"), std::string::npos) << text;

  const std::string token = "s3cret-token-0123456789abcdef";
  ServerProcess server(db(), {"--token", token});
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  EXPECT_EQ(request(port, "GET", "/api/health").json_body()["auth_required"], true);
  EXPECT_EQ(request(port, "GET", "/api/campaigns").status, 200);  // reads stay open

  const json spec = function_oat("guarded");
  auto with_auth = [](const std::string& value) {
    auto h = kJson;
    h["Authorization"] = value;
    return h;
  };
  const std::vector<std::pair<std::string, std::map<std::string, std::string>>> refused = {
      {"no Authorization", kJson},
      {"wrong token", with_auth("Bearer wrong-token-0123456789abcdef")},
      {"token prefix", with_auth("Bearer " + token.substr(0, token.size() - 1))},
      {"token plus a byte", with_auth("Bearer " + token + "x")},
      {"Basic scheme", with_auth("Basic " + token)},
      {"bare token", with_auth(token)},
  };
  for (const auto& [what, headers] : refused) {
    const auto r = post_json(port, "/api/campaigns", spec, headers);
    EXPECT_EQ(r.status, 401) << what << ": " << r.body;
    EXPECT_EQ(r.json_body()["error"]["code"], "unauthorized") << what;
    EXPECT_TRUE(r.headers.count("www-authenticate")) << what;
  }
  // Cancel is guarded too, even for a campaign that does not exist.
  EXPECT_EQ(request(port, "POST", "/api/campaigns/1/cancel").status, 401);
  EXPECT_EQ(request(port, "GET", "/api/campaigns").json_body().size(), 0u);

  const auto ok = post_json(port, "/api/campaigns", spec, with_auth("Bearer " + token));
  EXPECT_EQ(ok.status, 201) << ok.body;
  EXPECT_EQ(request(port, "GET", "/api/campaigns").json_body().size(), 1u);

  // Calibrations: submitting and cancelling need the token as well.
  const json fit = linear_calibration("guarded-fit");
  for (const auto& [what, headers] : refused) {
    const auto r = post_json(port, "/api/calibrations", fit, headers);
    EXPECT_EQ(r.status, 401) << what << ": " << r.body;
  }
  EXPECT_EQ(request(port, "POST", "/api/calibrations/1/cancel").status, 401);
  EXPECT_EQ(request(port, "GET", "/api/calibrations").json_body(), json::array());
  const auto cal = post_json(port, "/api/calibrations", fit, with_auth("Bearer " + token));
  EXPECT_EQ(cal.status, 201) << cal.body;
  EXPECT_EQ(request(port, "GET", "/api/calibrations").json_body().size(), 1u);
}

TEST_F(ApiTest, OpenApiDocumentMatchesTheRoutes) {
  ServerProcess server(db());
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  const auto created = post_json(port, "/api/campaigns", function_oat("doc"));
  ASSERT_EQ(created.status, 201);
  const auto id = std::to_string(created.json_body()["id"].get<std::int64_t>());
  ASSERT_EQ(wait_for_campaign(port, std::stoll(id), {"done"})["status"], "done");
  const std::string hash =
      request(port, "GET", "/api/campaigns/" + id + "/runs").json_body()["runs"][0]["run_hash"];
  const auto calibrated = post_json(port, "/api/calibrations", linear_calibration("doc"));
  ASSERT_EQ(calibrated.status, 201) << calibrated.body;
  const auto cal_id = std::to_string(calibrated.json_body()["id"].get<std::int64_t>());
  ASSERT_EQ(wait_for_calibration(port, std::stoll(cal_id), {"done"})["status"], "done");

  const auto doc = request(port, "GET", "/api/openapi.json").json_body();
  ASSERT_TRUE(doc.is_object());
  EXPECT_EQ(doc["openapi"].get<std::string>().substr(0, 2), "3.");
  const std::map<std::string, std::set<std::string>> served = {
      {"/api/health", {"get"}},
      {"/api/openapi.json", {"get"}},
      {"/api/presets", {"get"}},
      {"/api/designs", {"get"}},
      {"/api/campaigns", {"get", "post"}},
      {"/api/campaigns/{id}", {"get"}},
      {"/api/campaigns/{id}/cancel", {"post"}},
      {"/api/campaigns/{id}/runs", {"get"}},
      {"/api/campaigns/{id}/sensitivity", {"get"}},
      {"/api/campaigns/{id}/results.csv", {"get"}},
      {"/api/runs/{hash}", {"get"}},
      {"/api/calibrations", {"get", "post"}},
      {"/api/calibrations/{id}", {"get"}},
      {"/api/calibrations/{id}/cancel", {"post"}},
  };
  std::map<std::string, std::set<std::string>> documented;
  for (auto it = doc["paths"].begin(); it != doc["paths"].end(); ++it)
    for (auto m = it->begin(); m != it->end(); ++m) documented[it.key()].insert(m.key());
  EXPECT_EQ(documented, served);

  // Every documented operation answers (not 404/405); every other method is 405.
  for (const auto& [templ, methods] : served) {
    std::string path = templ;
    if (auto p = path.find("{id}"); p != std::string::npos)
      path.replace(p, 4, templ.rfind("/api/calibrations", 0) == 0 ? cal_id : id);
    if (auto p = path.find("{hash}"); p != std::string::npos) path.replace(p, 6, hash);
    for (const std::string m : {"get", "post", "put", "delete", "patch"}) {
      std::string upper = m;
      for (auto& c : upper) c = static_cast<char>(std::toupper(c));
      const auto r = request(port, upper, path, m == "get" ? "" : "{}",
                             m == "get" ? std::map<std::string, std::string>{} : kJson);
      if (methods.count(m)) {
        EXPECT_NE(r.status, 404) << upper << " " << path;
        EXPECT_NE(r.status, 405) << upper << " " << path;
        const std::string code = std::to_string(r.status);
        EXPECT_TRUE(doc["paths"][templ][m]["responses"].contains(code))
            << upper << " " << templ << " answered " << code
            << ", which the document does not list";
      } else {
        EXPECT_EQ(r.status, 405) << upper << " " << path;
      }
    }
  }
  const auto presets = request(port, "GET", "/api/presets").json_body();
  std::set<std::string> names;
  for (const auto& p : presets["presets"]) names.insert(p["name"].get<std::string>());
  EXPECT_TRUE(names.count("function") && names.count("spreading-smoke"));
  // The fidelity study's verdict travels with the presets: standard alone is the default for
  // sensitivity campaigns.
  for (const auto& p : presets["presets"]) {
    const std::string n = p["name"];
    if (n.rfind("spreading-", 0) != 0) continue;
    ASSERT_TRUE(p.contains("use")) << n;
    EXPECT_EQ(p["use"]["sensitivity_default"].get<bool>(), n == "spreading-standard") << n;
    EXPECT_FALSE(p["use"]["note"].get<std::string>().empty()) << n;
  }
}

TEST_F(ApiTest, CancelStopsACampaignAndRestartResumesAnother) {
  // Small packings take a couple of seconds each: long enough to be caught running. Different
  // seeds: the two campaigns share no run (a shared run stays queued for the campaign that still
  // wants it).
  auto packing = [](const std::string& name, const json& levels, int seed) {
    return json{
        {"name", name},
        {"base",
         {{"preset", "packing"}, {"overrides", {{"seed", seed}, {"settle_time_s", 0.004}}}}},
        {"factors", {{{"param", "restitution"}, {"contact", "po/po"}, {"levels", levels}}}},
        {"design", {{"type", "oat"}}},
        {"limits", {{"run_timeout_s", 300}}}};
  };
  std::int64_t resumed_id = 0;
  {
    ServerProcess server(db(), {"--workers", "1"});
    ASSERT_GT(server.port(), 0) << server.log();
    const int port = server.port();
    const auto a = post_json(port, "/api/campaigns", packing("to-cancel", {0.3, 0.4, 0.5}, 11));
    ASSERT_EQ(a.status, 201) << a.body;
    const auto b = post_json(port, "/api/campaigns", packing("to-resume", {0.35}, 12));
    ASSERT_EQ(b.status, 201) << b.body;
    const auto aid = a.json_body()["id"].get<std::int64_t>();
    resumed_id = b.json_body()["id"].get<std::int64_t>();
    EXPECT_EQ(b.json_body()["status"], "queued");  // campaigns run one after another

    wait_for_campaign(port, aid, {"running"});
    const auto c = request(port, "POST", "/api/campaigns/" + std::to_string(aid) + "/cancel");
    ASSERT_EQ(c.status, 200) << c.body;
    EXPECT_EQ(c.json_body()["status"], "cancelled");
    EXPECT_EQ(request(port, "POST", "/api/campaigns/" + std::to_string(aid) + "/cancel").status,
              409);
    // Its worker is stopped; nothing of it is left queued or running.
    json after;
    for (int i = 0; i < 200; ++i) {
      after = request(port, "GET", "/api/campaigns/" + std::to_string(aid)).json_body();
      if (after["running"] == 0) break;
      std::this_thread::sleep_for(50ms);
    }
    EXPECT_EQ(after["status"], "cancelled");
    EXPECT_EQ(after["queued"], 0) << after.dump();
    EXPECT_EQ(after["running"], 0) << after.dump();
    EXPECT_GE(after["cancelled"].get<int>(), 1) << after.dump();

    // The next campaign starts; kill the service hard while its first run is in flight.
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    json s;
    while (std::chrono::steady_clock::now() < deadline) {
      s = request(port, "GET", "/api/campaigns/" + std::to_string(resumed_id)).json_body();
      if (s.value("running", 0) > 0) break;
      std::this_thread::sleep_for(50ms);
    }
    ASSERT_GT(s.value("running", 0), 0) << s.dump();
    server.stop(SIGKILL);
  }
  ServerProcess server(db(), {"--workers", "1"});
  ASSERT_GT(server.port(), 0) << server.log();
  const auto done = wait_for_campaign(server.port(), resumed_id, {"done", "failed"}, 180s);
  EXPECT_EQ(done["status"], "done") << done.dump();
  EXPECT_EQ(done["done"], done["total"]);
  // The run the kill interrupted was launched again.
  const auto runs =
      request(server.port(), "GET", "/api/campaigns/" + std::to_string(resumed_id) + "/runs")
          .json_body();
  int relaunched = 0;
  for (const auto& r : runs["runs"]) relaunched += r["attempts"].get<int>() > 1;
  EXPECT_GE(relaunched, 1) << runs.dump();
  // The cancelled one stays cancelled.
  EXPECT_EQ(request(server.port(), "GET", "/api/campaigns/1").json_body()["status"], "cancelled");
}

TEST_F(ApiTest, FunctionCalibrationFromSubmissionToResult) {
  ServerProcess server(db());
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  EXPECT_EQ(request(port, "GET", "/api/calibrations").json_body(), json::array());

  const auto created = post_json(port, "/api/calibrations", linear_calibration("linear"));
  ASSERT_EQ(created.status, 201) << created.body;
  const json cj = created.json_body();
  const auto id = cj["id"].get<std::int64_t>();
  EXPECT_EQ(created.headers.at("location"), "/api/calibrations/" + std::to_string(id));
  EXPECT_EQ(cj["created"], true);
  EXPECT_EQ(cj["name"], "linear");
  EXPECT_TRUE(cj["status"] == "queued" || cj["status"] == "running" || cj["status"] == "done")
      << cj.dump();
  // The same file again: the same calibration, nothing new stored.
  const auto again = post_json(port, "/api/calibrations", linear_calibration("linear"));
  ASSERT_EQ(again.status, 200) << again.body;
  EXPECT_EQ(again.json_body()["id"], id);
  EXPECT_EQ(again.json_body()["created"], false);

  const json c = wait_for_calibration(port, id, {"done", "failed", "cancelled"});
  ASSERT_EQ(c["status"], "done") << c.dump();
  // Gauss-Newton on a linear model, no noise, as many targets as parameters (dof 0, unscaled):
  // cov = sigma^2 (A^T A)^-1 with A = [[1, 2], [3, -1]], A^T A = [[10, -1], [-1, 5]], det 49.
  const double std1 = kLinearSigma * std::sqrt(5.0 / 49.0);
  const double std2 = kLinearSigma * std::sqrt(10.0 / 49.0);
  const double u1 = c["uncertainty"]["x1"].get<double>(), u2 = c["uncertainty"]["x2"].get<double>();
  EXPECT_NEAR(u1, std1, 0.02 * std1);
  EXPECT_NEAR(u2, std2, 0.02 * std2);
  const double b1 = c["best"]["x1"].get<double>(), b2 = c["best"]["x2"].get<double>();
  EXPECT_LT(std::fabs(b1 - 0.3), u1) << c["best"].dump();
  EXPECT_LT(std::fabs(b2 - 0.7), u2) << c["best"].dump();
  EXPECT_EQ(c["identifiable"], json({{"x1", true}, {"x2", true}}));
  // Residuals: fitted - target, well inside sigma at the solution.
  EXPECT_LT(std::fabs(c["residuals"]["A"].get<double>()), 0.1 * kLinearSigma);
  EXPECT_LT(std::fabs(c["residuals"]["B"].get<double>()), 0.1 * kLinearSigma);
  EXPECT_NEAR(c["residuals"]["A"].get<double>(), b1 + 2 * b2 - 1.7, 1e-9);
  EXPECT_NEAR(c["residuals"]["B"].get<double>(), 3 * b1 - b2 - 0.2, 1e-9);
  // What the dashboard draws against: free parameters with bounds, targets.
  ASSERT_EQ(c["free"].size(), 2u);
  EXPECT_EQ(c["free"][0]["name"], "x1");
  EXPECT_EQ(c["free"][1]["bounds"], json({0.0, 1.0}));
  EXPECT_EQ(c["targets"][1]["name"], "B");
  EXPECT_FALSE(c["result"].contains("history"));

  // The history: every evaluation with its parameters and a misfit that is the closed form's.
  const json& h = c["history"];
  ASSERT_EQ(h.size(), c["result"]["evaluations"].get<std::size_t>());
  EXPECT_EQ(c["evaluations"], h.size());
  ASSERT_GT(h.size(), 4u);
  double best_misfit = 1e300;
  std::set<std::string> phases;
  for (std::size_t i = 0; i < h.size(); ++i) {
    const auto& e = h[i];
    EXPECT_EQ(e["seq"].get<std::size_t>(), i);
    phases.insert(e["phase"].get<std::string>());
    const double x1 = e["params"]["x1"], x2 = e["params"]["x2"];
    EXPECT_GE(x1, 0.0);
    EXPECT_LE(x1, 1.0);
    const double ra = (x1 + 2 * x2 - 1.7) / kLinearSigma, rb = (3 * x1 - x2 - 0.2) / kLinearSigma;
    const double misfit = ra * ra + rb * rb;
    EXPECT_NEAR(e["misfit"].get<double>(), misfit, 1e-9 * (1 + misfit)) << e.dump();
    EXPECT_NEAR(e["outputs"]["A"].get<double>(), x1 + 2 * x2, 1e-12);
    best_misfit = std::min(best_misfit, misfit);
  }
  EXPECT_EQ(h[0]["params"], json({{"x1", 0.8}, {"x2", 0.2}}));  // the fit starts at `start`
  EXPECT_TRUE(phases.count("fit") && phases.count("sensitivity") && phases.count("replicate"));
  EXPECT_NEAR(c["best_misfit"].get<double>(), best_misfit, 1e-9 * (1 + best_misfit));

  // The list: one calibration, without the result; its runs sit in a campaign of their own.
  const json list = request(port, "GET", "/api/calibrations").json_body();
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0]["id"], id);
  EXPECT_EQ(list[0]["status"], "done");
  EXPECT_FALSE(list[0].contains("result"));
  const auto campaign = c["campaign_id"].get<std::int64_t>();
  const json camp = request(port, "GET", "/api/campaigns/" + std::to_string(campaign)).json_body();
  EXPECT_EQ(camp["status"], "done") << camp.dump();
  EXPECT_EQ(camp["failed"], 0);
  EXPECT_EQ(camp["calibration_id"], id);
  // Its runs: one per distinct scene the fit asked for, named by the free parameters.
  const json runs =
      request(port, "GET", "/api/campaigns/" + std::to_string(campaign) + "/runs").json_body();
  EXPECT_EQ(runs["factors"], json({"x1", "x2"}));
  EXPECT_GE(runs["runs"].size(), 2u);
  const auto sens =
      request(port, "GET", "/api/campaigns/" + std::to_string(campaign) + "/sensitivity");
  EXPECT_EQ(sens.status, 200) << sens.body;
  EXPECT_NE(sens.body.find("/api/calibrations/" + std::to_string(id)), std::string::npos);
  // A finished calibration cannot be cancelled.
  const auto late = request(port, "POST", "/api/calibrations/" + std::to_string(id) + "/cancel");
  EXPECT_EQ(late.status, 409) << late.body;
  EXPECT_EQ(late.json_body()["error"]["code"], "conflict");
  const auto health = request(port, "GET", "/api/health").json_body();
  EXPECT_TRUE(health.contains("active_calibration"));
}

TEST_F(ApiTest, BadCalibrationsAreRefusedAndChangeNothing) {
  ServerProcess server(db());
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  struct Case {
    std::string what;
    std::function<void(json&)> edit;
    std::string field;     // the JSON path the error must name
    std::string mentions;  // and a word of its message
  };
  const std::vector<Case> cases = {
      {"unknown top-level field", [](json& j) { j["colour"] = "red"; }, "colour", "unknown"},
      {"unknown field in a target", [](json& j) { j["targets"][0]["sigm"] = 1; }, "targets[0].sigm",
       "unknown"},
      {"bounds reversed",
       [](json& j) {
         j["free"][0]["bounds"] = {1.0, 0.0};
       },
       "free[0].bounds", "lo < hi"},
      {"start outside the bounds", [](json& j) { j["free"][1]["start"] = 2.0; }, "free[1].start",
       "within bounds"},
      {"negative sigma", [](json& j) { j["targets"][1]["sigma"] = -1; }, "targets[1].sigma", "0"},
      {"neither sigma nor weight", [](json& j) { j["targets"][0].erase("sigma"); }, "targets[0]",
       "sigma"},
      {"a parameter no scene has", [](json& j) { j["free"][0]["param"] = "x9"; }, "free[0].param",
       "x9"},
      {"levels instead of bounds",
       [](json& j) {
         j["free"][0].erase("bounds");
         j["free"][0]["levels"] = {0.1, 0.2};
       },
       "free[0].levels", "bounds"},
      {"unknown algorithm", [](json& j) { j["method"]["algorithm"] = "newton"; },
       "method.algorithm", "newton"},
      {"no targets", [](json& j) { j["targets"] = json::array(); }, "targets", "1 to 64"},
      {"no method", [](json& j) { j.erase("method"); }, "method", ""},
      {"empty name", [](json& j) { j["name"] = ""; }, "name", "non-empty"},
      {"a surrogate on a campaign that does not exist",
       [](json& j) {
         j["method"] = {{"type", "surrogate"}, {"surrogate", {{"campaign_id", 99}}}};
       },
       "method.surrogate.campaign_id", "99"},
  };
  for (const auto& c : cases) {
    json body = linear_calibration("bad");
    c.edit(body);
    const auto r = post_json(port, "/api/calibrations", body);
    EXPECT_EQ(r.status, 422) << c.what << ": " << r.body;
    const json e = r.json_body();
    ASSERT_TRUE(e.is_object() && e.contains("error")) << c.what << ": " << r.body;
    EXPECT_EQ(e["error"]["code"], "invalid_calibration") << c.what;
    EXPECT_EQ(e["error"]["field"], c.field) << c.what << ": " << r.body;
    const std::string msg = e["error"]["message"];
    EXPECT_NE(msg.find(c.field), std::string::npos) << c.what << ": " << msg;
    EXPECT_NE(msg.find(c.mentions), std::string::npos) << c.what << ": " << msg;
  }
  // Bodies that are not calibration files at all.
  EXPECT_EQ(post_json(port, "/api/calibrations", json::array({1})).status, 422);
  EXPECT_EQ(request(port, "POST", "/api/calibrations", "{\"name\": ", kJson).status, 400);
  EXPECT_EQ(request(port, "POST", "/api/calibrations", "").status, 415);
  EXPECT_EQ(post_json(port, "/api/calibrations", linear_calibration("x"),
                      {{"Content-Type", "text/plain"}})
                .status,
            415);
  EXPECT_EQ(post_json(port, "/api/calibrations?x=1", linear_calibration("x")).status, 400);
  // Nothing was stored.
  EXPECT_EQ(request(port, "GET", "/api/calibrations").json_body(), json::array());
  EXPECT_EQ(count_rows(db(), "SELECT count(*) FROM calibrations"), 0);
  EXPECT_EQ(count_rows(db(), "SELECT count(*) FROM campaigns"), 0);

  // Unknown or malformed ids.
  for (const std::string path : {"/api/calibrations/99", "/api/calibrations/99/cancel"}) {
    const auto r = request(port, path.find("cancel") != std::string::npos ? "POST" : "GET", path);
    EXPECT_EQ(r.status, 404) << path << ": " << r.body;
    EXPECT_EQ(r.json_body()["error"]["code"], "not_found") << path;
    EXPECT_EQ(r.json_body()["error"]["field"], "id") << path;
  }
  const auto bad_id = request(port, "GET", "/api/calibrations/abc");
  EXPECT_EQ(bad_id.status, 400);
  EXPECT_NE(bad_id.json_body()["error"]["message"].get<std::string>().find("calibration id"),
            std::string::npos);
  EXPECT_EQ(request(port, "GET", "/api/calibrations/1/best").status, 404);
  EXPECT_EQ(request(port, "DELETE", "/api/calibrations").status, 405);
  EXPECT_EQ(request(port, "GET", "/api/calibrations?verbose=1").status, 400);

  // A metric no run reports is only known once the first run is back: the calibration is
  // accepted, then fails naming the target and the metrics the scene does report.
  json unknown = linear_calibration("unknown-metric");
  unknown["targets"][0]["metric"] = "nope";
  const auto r = post_json(port, "/api/calibrations", unknown);
  ASSERT_EQ(r.status, 201) << r.body;
  const json f = wait_for_calibration(port, r.json_body()["id"], {"failed", "done"});
  EXPECT_EQ(f["status"], "failed");
  const std::string reason = f["reason"];
  EXPECT_NE(reason.find("targets[0].metric"), std::string::npos) << reason;
  EXPECT_NE(reason.find("'nope'"), std::string::npos) << reason;
  EXPECT_NE(reason.find("y"), std::string::npos) << reason;
}

TEST_F(ApiTest, CancelStopsARunningCalibration) {
  ServerProcess server(db(), {"--workers", "1"});
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  const auto created =
      post_json(port, "/api/calibrations", packing_calibration("to-cancel", 21, 20));
  ASSERT_EQ(created.status, 201) << created.body;
  const auto id = created.json_body()["id"].get<std::int64_t>();
  const json running = wait_for_calibration(port, id, {"running"});
  ASSERT_EQ(running["status"], "running");
  const auto campaign = running["campaign_id"].get<std::int64_t>();
  // Its first run is in flight.
  json camp;
  for (int i = 0; i < 1200; ++i) {
    camp = request(port, "GET", "/api/campaigns/" + std::to_string(campaign)).json_body();
    if (camp.value("running", 0) > 0) break;
    std::this_thread::sleep_for(25ms);
  }
  ASSERT_GT(camp.value("running", 0), 0) << camp.dump();

  const auto c = request(port, "POST", "/api/calibrations/" + std::to_string(id) + "/cancel");
  ASSERT_EQ(c.status, 200) << c.body;
  EXPECT_EQ(c.json_body()["status"], "cancelled");
  EXPECT_EQ(request(port, "POST", "/api/calibrations/" + std::to_string(id) + "/cancel").status,
            409);
  // The worker is stopped, nothing is left to run, and the fit does not come back to life.
  for (int i = 0; i < 200; ++i) {
    camp = request(port, "GET", "/api/campaigns/" + std::to_string(campaign)).json_body();
    if (camp["running"] == 0 && camp["queued"] == 0) break;
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_EQ(camp["status"], "cancelled") << camp.dump();
  EXPECT_EQ(camp["running"], 0) << camp.dump();
  EXPECT_EQ(camp["queued"], 0) << camp.dump();
  std::this_thread::sleep_for(500ms);
  const json after = request(port, "GET", "/api/calibrations/" + std::to_string(id)).json_body();
  EXPECT_EQ(after["status"], "cancelled") << after.dump();
  EXPECT_TRUE(after["best"].is_null());
  EXPECT_EQ(after["active"], false);
}

TEST_F(ApiTest, SigtermStopsACalibrationAndARestartResumesIt) {
  std::int64_t id = 0;
  json before;
  {
    ServerProcess server(db(), {"--workers", "1"});
    ASSERT_GT(server.port(), 0) << server.log();
    const int port = server.port();
    const auto created =
        post_json(port, "/api/calibrations", packing_calibration("to-resume", 22, 4));
    ASSERT_EQ(created.status, 201) << created.body;
    id = created.json_body()["id"].get<std::int64_t>();
    // Stop it after its first evaluation, while a later run is in flight.
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while (std::chrono::steady_clock::now() < deadline) {
      before = request(port, "GET", "/api/calibrations/" + std::to_string(id)).json_body();
      if (before.value("evaluations", 0) >= 1 || before.value("status", "") == "done") break;
      std::this_thread::sleep_for(50ms);
    }
    ASSERT_EQ(before["status"], "running") << before.dump();
    ASSERT_GE(before["evaluations"].get<int>(), 1) << before.dump();
    EXPECT_EQ(server.stop(SIGTERM), 0) << server.log();
  }
  // Stopped cleanly: queued again with a reason that says so, no run left running.
  {
    ss::db::Connection conn(db());
    auto st = conn.prepare("SELECT status, reason FROM calibrations WHERE id = ?");
    st.bind(1, id);
    ASSERT_TRUE(st.step());
    EXPECT_EQ(st.text_at(0), "queued");
    EXPECT_NE(st.text_at(1).find("resumes when the service starts again"), std::string::npos)
        << st.text_at(1);
  }
  EXPECT_EQ(count_rows(db(), "SELECT count(*) FROM runs WHERE status = 'running'"), 0);
  const auto stored =
      count_rows(db(), "SELECT count(*) FROM calibration_evaluations WHERE calibration_id = " +
                           std::to_string(id));
  EXPECT_GE(stored, 1);
  // The runs that were done before the stop, with their attempts and end times.
  auto done_runs = [&] {
    std::map<std::string, std::pair<std::int64_t, double>> out;
    ss::db::Connection conn(db());
    auto st = conn.prepare("SELECT hash, attempts, ended_at FROM runs WHERE status = 'done'");
    while (st.step()) out[st.text_at(0)] = {st.int64_at(1), st.double_at(2)};
    return out;
  };
  const auto done_before = done_runs();
  EXPECT_GE(done_before.size(), 1u);

  ServerProcess server(db(), {"--workers", "1"});
  ASSERT_GT(server.port(), 0) << server.log();
  const json c = wait_for_calibration(server.port(), id, {"done", "failed", "cancelled"}, 240s);
  ASSERT_EQ(c["status"], "done") << c.dump();
  // The stored evaluations were replayed, not recomputed: same points first, and every run
  // that was done before the stop ran once.
  for (std::int64_t i = 0; i < stored; ++i)
    EXPECT_EQ(c["history"][i]["params"], before["history"][i]["params"]) << i;
  const auto done_after = done_runs();
  EXPECT_GT(done_after.size(), done_before.size());
  for (const auto& [hash, run] : done_before) {
    ASSERT_TRUE(done_after.count(hash)) << hash;
    EXPECT_EQ(done_after.at(hash), run) << "run " << hash << " ran again";
  }
  EXPECT_EQ(count_rows(db(), "SELECT count(*) FROM events WHERE kind = 'calibration_stopped'"), 1);
  EXPECT_EQ(count_rows(db(), "SELECT count(*) FROM events WHERE kind = 'calibration_resumed'"), 1);
  EXPECT_TRUE(c["uncertainty"]["restitution@po/po"].is_number() ||
              c["identifiable"]["restitution@po/po"] == false);
}

TEST_F(ApiTest, DemCalibrationRecoversRestitutionFromAMeasuredRebound) {
  // The measurement: the simulator's rebound coefficient of a particle dropped on a plate at a
  // known restitution (0.45), taken from a one-point campaign; the fit starts at 0.8.
  ServerProcess server(db());
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  const json collision = {{"preset", "collision"},
                          {"overrides", {{"target", "plate"}, {"radii_um", {10.0}}}}};
  const double e_true = 0.45;
  const json truth = {
      {"name", "truth"},
      {"base", collision},
      {"factors", {{{"param", "restitution"}, {"contact", "po/pl"}, {"levels", {e_true}}}}},
      {"design", {{"type", "full_factorial"}}},
      {"metrics", {"restitution_measured"}}};
  const auto t = post_json(port, "/api/campaigns", truth);
  ASSERT_EQ(t.status, 201) << t.body;
  const auto tid = t.json_body()["id"].get<std::int64_t>();
  ASSERT_EQ(wait_for_campaign(port, tid, {"done", "failed"})["status"], "done");
  const json runs =
      request(port, "GET", "/api/campaigns/" + std::to_string(tid) + "/runs").json_body();
  ASSERT_EQ(runs["runs"].size(), 1u) << runs.dump();
  const double measured = runs["runs"][0]["metrics"]["restitution_measured"];
  ASSERT_GT(measured, 0.2);
  ASSERT_LT(measured, 0.9);

  // restitution@po/pl from the rebound; rolling_friction@po/po acts in no particle-plate
  // collision: the targets cannot determine it.
  const json file = {
      {"name", "rebound"},
      {"base", collision},
      {"free",
       {{{"param", "restitution"}, {"contact", "po/pl"}, {"bounds", {0.2, 0.9}}, {"start", 0.8}},
        {{"param", "rolling_friction"}, {"contact", "po/po"}, {"bounds", {0.0, 0.2}}}}},
      {"targets", {{{"metric", "restitution_measured"}, {"value", measured}, {"sigma", 0.005}}}},
      {"method", {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", 30}}},
      {"analysis", {{"replicates", 1}}}};
  const auto created = post_json(port, "/api/calibrations", file);
  ASSERT_EQ(created.status, 201) << created.body;
  const json c =
      wait_for_calibration(port, created.json_body()["id"], {"done", "failed", "cancelled"}, 240s);
  ASSERT_EQ(c["status"], "done") << c.dump();
  const double best = c["best"]["restitution@po/pl"], sd = c["uncertainty"]["restitution@po/pl"];
  EXPECT_GT(sd, 0.0);
  EXPECT_LT(sd, 0.05);
  EXPECT_LT(std::fabs(best - e_true), std::max(3 * sd, 1e-3)) << c["result"].dump();
  EXPECT_EQ(c["identifiable"]["restitution@po/pl"], true);
  EXPECT_EQ(c["identifiable"]["rolling_friction@po/po"], false);
  EXPECT_TRUE(c["uncertainty"]["rolling_friction@po/po"].is_null());
  EXPECT_LT(
      std::fabs(
          c["result"]["targets"]["restitution_measured"]["normalised_residual"].get<double>()),
      1.0);
}

TEST_F(ApiTest, CampaignsAndCalibrationsTakeTurnsOnTheStore) {
  // One scheduler on the store at a time: a calibration submitted while a campaign runs waits
  // for it, then runs; the campaign's runs are not disturbed.
  ServerProcess server(db(), {"--workers", "1"});
  ASSERT_GT(server.port(), 0) << server.log();
  const int port = server.port();
  const json packing = {
      {"name", "first"},
      {"base",
       {{"preset", "packing"},
        {"overrides", {{"seed", 31}, {"settle_time_s", 0.004}, {"particles", 150}}}}},
      {"factors", {{{"param", "restitution"}, {"contact", "po/po"}, {"levels", {0.3, 0.4}}}}},
      {"design", {{"type", "oat"}}},
      {"limits", {{"run_timeout_s", 300}}}};
  const auto a = post_json(port, "/api/campaigns", packing);
  ASSERT_EQ(a.status, 201) << a.body;
  const auto aid = a.json_body()["id"].get<std::int64_t>();
  ASSERT_EQ(wait_for_campaign(port, aid, {"running", "done"})["status"], "running");
  const auto c = post_json(port, "/api/calibrations", linear_calibration("second"));
  ASSERT_EQ(c.status, 201) << c.body;
  const auto cid = c.json_body()["id"].get<std::int64_t>();
  std::this_thread::sleep_for(300ms);
  const json waiting = request(port, "GET", "/api/calibrations/" + std::to_string(cid)).json_body();
  const json camp = request(port, "GET", "/api/campaigns/" + std::to_string(aid)).json_body();
  if (camp["status"] == "running") {
    EXPECT_EQ(waiting["status"], "queued") << waiting.dump();
    EXPECT_EQ(waiting["evaluations"], 0);
  }
  // The campaign ends first (the calibration waits for it), so each wait gets its own time.
  const json first = wait_for_campaign(port, aid, {"done", "failed"});
  EXPECT_EQ(first["status"], "done");
  EXPECT_EQ(first["done"], first["total"]);
  const json done = wait_for_calibration(port, cid, {"done", "failed", "cancelled"});
  EXPECT_EQ(done["status"], "done") << done.dump();
  // The calibration's first run started after the campaign's last run ended.
  const auto events = [&] {
    ss::db::Connection conn(db());
    auto st = conn.prepare(
        "SELECT (SELECT max(ended_at) FROM runs r JOIN campaign_runs l ON l.run_hash = r.hash "
        "WHERE l.campaign_id = ?), (SELECT min(started_at) FROM runs r JOIN campaign_runs l ON "
        "l.run_hash = r.hash WHERE l.campaign_id = ?)");
    st.bind(1, aid);
    st.bind(2, done["campaign_id"].get<std::int64_t>());
    st.step();
    return std::pair<double, double>{st.double_at(0), st.double_at(1)};
  }();
  EXPECT_LE(events.first, events.second) << "the calibration's first run started before the "
                                            "campaign's last run ended";
}
