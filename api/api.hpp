#pragma once
// The REST API as a plain function of a request: authentication, the answer cache and the
// JSON errors around the router (api/router.hpp), which dispatches from the route table
// (api/routes.hpp) to the handlers (api/handlers_*.cpp). It knows the store, the
// orchestrator's spec/plan/report functions and the schedulers' controls, and nothing of
// sockets (api/server.cpp adapts cpp-httplib to it) or of contact laws.
#include <cstdint>
#include <functional>
#include <string>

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
  // Any request, answered: a refusal is a JSON error, never an exception.
  Response handle(const Request& req);

 private:
  ApiOptions options_;
  db::Store& store_;
  RunnerControl runner_;
  double started_at_;
  AnswerCache cache_;  // GET /api/campaigns... without a query
};

}  // namespace ss::api
