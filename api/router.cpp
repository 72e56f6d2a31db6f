// The router of api/router.hpp. The checks run in the order the API has always refused in:
// path ids, a file body, the query, run hashes, a cancel's body.
#include "api/router.hpp"

#include <algorithm>
#include <sstream>

#include "api/request_checks.hpp"
#include "api/static_files.hpp"
#include "engine/util/hex.hpp"

namespace ss::api {

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string part;
  std::stringstream in(s);
  while (std::getline(in, part, sep)) out.push_back(part);
  if (!s.empty() && s.back() == sep) out.emplace_back();
  return out;
}

// The pattern's {parameters} taken from `segments` if the path has the pattern's shape:
// as many segments, the literal ones equal, every parameter non-empty.
bool matches(const std::string& pattern, const std::vector<std::string>& segments,
             std::vector<std::string>& args) {
  const auto parts = split(pattern.substr(1), '/');
  if (parts.size() != segments.size()) return false;
  args.clear();
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (parts[i].size() > 2 && parts[i].front() == '{' && parts[i].back() == '}') {
      if (segments[i].empty()) return false;
      args.push_back(segments[i]);
    } else if (parts[i] != segments[i]) {
      return false;
    }
  }
  return true;
}

std::string allow_header(const std::vector<const Route*>& routes) {
  std::string allow;
  for (const Route* r : routes) {
    const std::string m = r->method;
    allow += (allow.empty() ? "" : ", ") + m + (m == "GET" ? ", HEAD" : "");
  }
  return allow;
}

// What is not an API path is a file of the dashboard, read-only.
Response static_request(Services& s, const Request& req) {
  if (req.method == "GET" || req.method == "HEAD") return serve_static(s.options.static_dir, req);
  Response r = error_response(405, "method_not_allowed",
                              req.method + " is not allowed on static files; use GET", "");
  r.headers.emplace_back("Allow", "GET, HEAD");
  return r;
}

// The route's checks on the request, in the API's order of refusals; the checked values in the
// Call. A file body is read before the query: httplib files a form-encoded body's fields among
// the query parameters, and such a body is refused as not JSON.
Call checked_call(const Route& route, const Request& req, const std::vector<std::string>& args) {
  Call call{req};
  for (std::size_t i = 0; i < route.path_params.size(); ++i)
    if (route.path_params[i].kind == PathParam::Kind::positive_id)
      call.id = parse_positive_id(args[i], route.path_params[i].what);
  if (route.body == Body::json_file) call.body = parse_json_body(req);
  std::vector<std::string> query;
  for (const auto& q : route.query) query.push_back(q.name);
  check_query(req, query);
  for (std::size_t i = 0; i < route.path_params.size(); ++i) {
    const PathParam& p = route.path_params[i];
    if (p.kind != PathParam::Kind::sha256_hex) continue;
    if (args[i].size() != 64 || !is_lowercase_hex(args[i]))
      fail(400, "invalid_id",
           std::string("a ") + p.what + " id is the " + p.what +
               "'s SHA-256 as 64 lowercase hex digits, got " + quote_for_message(args[i]),
           p.name);
    call.hash = args[i];
  }
  if (route.body == Body::empty_object) require_no_body(req);
  return call;
}

Response serialise(Reply reply) {
  Response r;
  r.status = reply.status;
  r.headers = std::move(reply.headers);
  if (reply.media_type.empty()) {
    r.body = json_text(reply.body);
  } else {
    r.content_type = std::move(reply.media_type);
    r.body = std::move(reply.text);
  }
  return r;
}

}  // namespace

Response dispatch(Services& s, const Request& req) {
  if (req.path.rfind("/api/", 0) != 0 && req.path != "/api") return static_request(s, req);
  const auto segments = split(req.path.substr(1), '/');  // "api", ...
  std::vector<std::string> args;
  const auto& table = route_table();
  const auto matched = std::find_if(
      table.begin(), table.end(), [&](const Route& r) { return matches(r.path, segments, args); });
  if (matched == table.end())
    fail(
        404, "not_found",
        "no API endpoint at " + quote_for_message(req.path) + "; GET /api/openapi.json lists them");
  std::vector<const Route*> same_path;  // the pattern's routes, one per method
  for (const Route& r : table)
    if (std::string(r.path) == matched->path) same_path.push_back(&r);
  const std::string method = req.method == "HEAD" ? "GET" : req.method;
  const auto route = std::find_if(same_path.begin(), same_path.end(),
                                  [&](const Route* r) { return method == r->method; });
  if (route == same_path.end()) {
    const std::string allow = allow_header(same_path);
    if (req.method == "OPTIONS") {
      Response r;
      r.status = 204;
      r.content_type.clear();
      r.headers.emplace_back("Allow", allow + ", OPTIONS");
      return r;
    }
    Response r = error_response(
        405, "method_not_allowed",
        req.method + " is not allowed on " + same_path.front()->path + "; allowed: " + allow);
    r.headers.emplace_back("Allow", allow);
    return r;
  }
  return serialise((*route)->handler(s, checked_call(**route, req, args)));
}

}  // namespace ss::api
