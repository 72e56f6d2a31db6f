#pragma once
// The API's routes as one table: for each, its method, path pattern and parameters, what its
// request carries, the handler that answers it and what the OpenAPI document says of it. The
// router (api/router.cpp) dispatches from this table and api/openapi.cpp writes the document's
// paths from it, so a route is added, changed or documented in one place: a row of
// api/routes.cpp and its handler in api/handlers_*.cpp.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "api/api.hpp"
#include "db/store.hpp"

namespace ss::api {

// What the handlers work with: the service's options, its store and its schedulers.
struct Services {
  const ApiOptions& options;
  db::Store& store;
  const RunnerControl& runner;
  double started_at;  // unix_seconds() when the API started, for the uptime
};

// A `{name}` segment of a path pattern.
struct PathParam {
  enum class Kind {
    positive_id,  // a positive decimal integer, in Call::id
    sha256_hex,   // 64 lowercase hex digits, in Call::hash
  };
  const char* name;  // as in the pattern: "id", "hash"
  Kind kind;
  const char* what;         // whose id, for the refusal's message: "campaign", "run"
  const char* component;    // its name under components/parameters in the OpenAPI document
  const char* description;  // for the document; "" for none
};

// A query parameter the route accepts (any other is refused with 400 unknown_parameter).
struct QueryParam {
  const char* name;
  const char* description;  // for the document
};

enum class Body {
  none,          // a body, if any, is ignored
  json_file,     // required: a JSON document (a campaign or calibration file)
  empty_object,  // none, or {} (the cancels)
};

// A request that passed the route's checks, as its handler gets it.
struct Call {
  const Request& request;
  std::int64_t id = 0;    // the positive-id path parameter, if the route has one
  std::string hash = {};  // the sha256_hex path parameter, if the route has one
  json body = {};         // the parsed body of a Body::json_file route
};

// A handler's answer: a JSON value, serialised once by the router; or, when media_type is
// set, `text` with that Content-Type (the results CSV).
struct Reply {
  int status = 200;
  json body = {};
  std::vector<std::pair<std::string, std::string>> headers = {};
  std::string media_type = {};
  std::string text = {};
};

using Handler = Reply (*)(Services&, const Call&);

// A success answer as the OpenAPI document describes it.
struct DocumentedAnswer {
  int status;
  const char* description;
  json schema;
  const char* media_type = "application/json";
};

// A row of the table (written with designated initializers: what a row leaves out is empty).
struct Route {
  const char* method = "GET";               // GET or POST; HEAD is answered as GET
  const char* path = "";                    // OpenAPI-style pattern, "/api/campaigns/{id}/runs"
  std::vector<PathParam> path_params = {};  // the pattern's {segments}, in order
  std::vector<QueryParam> query = {};
  Body body = Body::none;
  const char* request_schema = "";  // Body::json_file: its document's components/schemas name
  Handler handler = nullptr;
  // For the OpenAPI document.
  const char* summary = "";
  std::vector<DocumentedAnswer> answers = {};
  std::vector<int> refusals = {};  // error statuses, each described under components/responses
};

// Every route, in the order the document and the Allow header list them (GET before POST).
const std::vector<Route>& route_table();

}  // namespace ss::api
