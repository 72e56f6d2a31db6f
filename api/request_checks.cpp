// The request checks of api/request_checks.hpp: what a client sent, refused with the status,
// code, message and field the API documents (api/README.md, "Every error is JSON").
#include "api/request_checks.hpp"

#include <algorithm>
#include <cctype>

namespace ss::api {

namespace {

constexpr int kMaxJsonDepth = 64;

// nlohmann's messages start with "[json.exception.parse_error.101] "; the rest is the useful part.
std::string parse_error_text(const std::string& what) {
  const auto close = what.find("] ");
  return close != std::string::npos && what.rfind("[json.exception", 0) == 0
             ? what.substr(close + 2)
             : what;
}

// "application/json", "application/json; charset=utf-8": anything else is refused with 415.
bool is_json_content_type(const std::string& header, std::string& why) {
  std::string t;
  for (char c : header) t += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto semi = t.find(';');
  std::string media = t.substr(0, semi);
  media.erase(std::remove(media.begin(), media.end(), ' '), media.end());
  if (media != "application/json") {
    why = header.empty()
              ? "a JSON body needs Content-Type: application/json"
              : "Content-Type must be application/json, got " + quote_for_message(header);
    return false;
  }
  if (semi != std::string::npos) {
    std::string params = t.substr(semi + 1);
    params.erase(std::remove(params.begin(), params.end(), ' '), params.end());
    if (!params.empty() && params != "charset=utf-8") {
      why = "only charset=utf-8 is accepted, got " + quote_for_message(header);
      return false;
    }
  }
  return true;
}

bool is_blank(const std::string& body) {
  return body.find_first_not_of(" \t\r\n") == std::string::npos;
}

}  // namespace

void fail(int status, std::string code, std::string message, std::string field) {
  throw HttpError{status, std::move(code), std::move(message), std::move(field)};
}

std::string quote_for_message(const std::string& text) {
  return "'" + (text.size() > 80 ? text.substr(0, 80) + "..." : text) + "'";
}

void check_query(const Request& req, const std::vector<std::string>& allowed) {
  for (const auto& [key, value] : req.query) {
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
      fail(400, "unknown_parameter",
           "unknown query parameter " + quote_for_message(key) +
               (allowed.empty() ? "; this endpoint takes none" : ""),
           key);
  }
}

std::int64_t parse_positive_id(const std::string& text, const std::string& what) {
  const bool digits =
      !text.empty() && text.size() <= 18 &&
      std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (!digits || text[0] == '0')
    fail(400, "invalid_id", what + " id must be a positive integer, got " + quote_for_message(text),
         "id");
  return std::stoll(text);
}

json parse_json_body(const Request& req) {
  std::string why;
  if (!is_json_content_type(req.header("content-type"), why))
    fail(415, "unsupported_media_type", why);
  if (is_blank(req.body)) fail(400, "empty_body", "the request body is empty; send a JSON object");
  if (json_nesting_depth(req.body) > kMaxJsonDepth)
    fail(400, "too_deep",
         "the JSON nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  try {
    return json::parse(req.body);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for 1e400
    fail(400, "malformed_json", "the body is not valid JSON: " + parse_error_text(e.what()));
  }
}

void require_no_body(const Request& req) {
  if (is_blank(req.body)) return;
  const json body = parse_json_body(req);
  if (!body.is_object() || !body.empty())
    fail(422, "invalid_body", "cancel takes no body, or an empty JSON object {}");
}

int json_nesting_depth(const std::string& text) {
  int depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

}  // namespace ss::api
