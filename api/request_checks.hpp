#pragma once
// The checks every route's request goes through before its handler runs (ids, query
// parameters, JSON bodies), and HttpError, the refusal they throw: Api::handle turns it into
// the JSON error {"error": {"code", "message", "field"}}.
#include <cstdint>
#include <string>
#include <vector>

#include "api/http_message.hpp"
#include "engine/input_error.hpp"

namespace ss::api {

struct HttpError {
  int status;
  std::string code, message, field;
};

[[noreturn]] void fail(int status, std::string code, std::string message, std::string field = "");

// 'text', cut at 80 characters: a message may quote what the client sent.
std::string quote_for_message(const std::string& text);

// 400 unknown_parameter for a query parameter not in `allowed`.
void check_query(const Request& req, const std::vector<std::string>& allowed);

// A positive decimal id (no sign, no leading zero, at most 18 digits); 400 invalid_id naming
// `what` ("campaign", "calibration") otherwise.
std::int64_t parse_positive_id(const std::string& text, const std::string& what);

// The body as JSON: 415 unless it is application/json (charset=utf-8 allowed), 400 when it is
// empty, nested deeper than 64 or not JSON.
json parse_json_body(const Request& req);

// No body, or an empty JSON object (422 invalid_body otherwise): what a cancel takes.
void require_no_body(const Request& req);

// Deepest nesting of arrays/objects in JSON text (strings skipped), to refuse bodies whose
// nesting would make recursive processing run out of stack.
int json_nesting_depth(const std::string& text);

}  // namespace ss::api
