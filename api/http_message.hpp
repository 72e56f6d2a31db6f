#pragma once
// A request and a response as the API sees them, without sockets (api/server.cpp adapts
// cpp-httplib to these), and the JSON error every refusal answers.
#include <map>
#include <string>
#include <utility>
#include <vector>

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

// Compact JSON text that never throws on odd bytes (replaced): a message may quote what the
// client sent.
std::string json_text(const json& j);

}  // namespace ss::api
