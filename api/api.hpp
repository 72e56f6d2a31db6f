#pragma once
// The REST API as plain functions of a request: routing, validation, JSON errors. It knows the
// store, the orchestrator's spec/plan/report functions and the campaign runner, and nothing of
// sockets (api/server.cpp adapts cpp-httplib to it) or of contact laws.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "db/store.hpp"
#include "engine/input_error.hpp"

namespace ss::api {

struct Request {
  std::string method;      // GET, HEAD, POST, ...
  std::string path;        // percent-decoded path, no query
  std::string raw_target;  // as sent on the request line, for the static-file checks
  std::multimap<std::string, std::string> query;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
  std::string header(const std::string& lower_name) const;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

// {"error": {"code", "message", "field"}} with the status.
Response error_response(int status, const std::string& code, const std::string& message,
                        const std::string& field = "");

struct ApiOptions {
  std::string static_dir;  // web_static/: the only folder files are served from
  std::string token;       // empty: no authentication
  int workers = 0;
  std::string version = "0.1.0";
};

// What the API asks of the embedded scheduler.
struct RunnerControl {
  std::function<void()> wake;                        // a campaign was submitted
  std::function<std::int64_t()> active_campaign;     // 0 when idle
  std::function<void()> wake_calibrations;           // a calibration was submitted or cancelled
  std::function<std::int64_t()> active_calibration;  // 0 when idle
};

class Api {
 public:
  Api(ApiOptions options, db::Store& store, RunnerControl runner);
  Response handle(const Request& req);

  // Routes as (method, OpenAPI-style path template): what openapi.json must describe.
  static std::vector<std::pair<std::string, std::string>> routes();

 private:
  Response dispatch(const Request& req);
  Response create_campaign(const Request& req);
  Response list_campaigns(const Request& req);
  Response get_campaign(std::int64_t id);
  Response cancel_campaign(const Request& req, std::int64_t id);
  Response campaign_runs(std::int64_t id);
  Response campaign_sensitivity(std::int64_t id);
  Response campaign_csv(std::int64_t id);
  Response get_run(const std::string& hash);
  Response create_calibration(const Request& req);
  Response list_calibrations(const Request& req);
  Response get_calibration(std::int64_t id);
  Response cancel_calibration(const Request& req, std::int64_t id);
  json calibration_summary(std::int64_t id, bool detail);
  Response presets();
  Response health();
  Response static_file(const Request& req);
  json campaign_json(const db::Campaign& c);
  bool authorized(const Request& req, Response& refusal) const;

  ApiOptions options_;
  db::Store& store_;
  RunnerControl runner_;
  double started_at_;

  // Answers of the campaign read endpoints (GET /api/campaigns..., no query), kept with the
  // store's change stamp and the active campaign they were computed from: a repeated read of
  // unchanged data costs a stamp check instead of queries and serialisation. Only 200s.
  struct DataKey {
    std::int64_t stamp = 0;   // db::Store::change_stamp()
    std::int64_t active = 0;  // the active campaign
    bool operator==(const DataKey&) const = default;
  };
  struct Cached {
    DataKey key;
    Response response;
  };
  std::mutex cache_mutex_;
  std::condition_variable cache_cv_;
  std::unordered_map<std::string, Cached> cache_;
  // One computation per path and data at a time: when the data change, the requests in
  // flight wait for the first one's answer instead of all querying the store at once.
  std::unordered_map<std::string, DataKey> in_flight_;
};

// RFC 4180 field: quoted when it holds a comma, a quote, CR or LF (quotes doubled).
std::string csv_field(const std::string& text);

// Equal-length-independent comparison whose time does not depend on where the texts differ.
bool constant_time_equal(const std::string& a, const std::string& b);

// Deepest nesting of arrays/objects in JSON text (strings skipped), to refuse bodies whose
// nesting would make recursive processing run out of stack.
int json_nesting_depth(const std::string& text);

}  // namespace ss::api
