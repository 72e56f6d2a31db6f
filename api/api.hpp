#pragma once
// The REST API as plain functions of a request: routing, validation, JSON errors. It knows the
// store, the orchestrator's spec/plan/report functions and the campaign runner, and nothing of
// sockets (api/server.cpp adapts cpp-httplib to it) or of contact laws.
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "api/answer_cache.hpp"
#include "api/http_message.hpp"
#include "db/store.hpp"

namespace ss::api {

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
  json campaign_json(const db::Campaign& c);

  ApiOptions options_;
  db::Store& store_;
  RunnerControl runner_;
  double started_at_;

  AnswerCache cache_;  // GET /api/campaigns... without a query
};

// RFC 4180 field: quoted when it holds a comma, a quote, CR or LF (quotes doubled).
std::string csv_field(const std::string& text);

}  // namespace ss::api
