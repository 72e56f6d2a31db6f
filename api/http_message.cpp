// Request, Response and the JSON error of api/http_message.hpp.
#include "api/http_message.hpp"

namespace ss::api {

std::string Request::header(const std::string& lower_name) const {
  const auto it = headers.find(lower_name);
  return it == headers.end() ? std::string() : it->second;
}

std::string json_text(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

Response error_response(int status, const std::string& code, const std::string& message,
                        const std::string& field) {
  json err = {{"code", code}, {"message", message}};
  err["field"] = field.empty() ? json(nullptr) : json(field);
  Response r;
  r.status = status;
  r.body = json_text({{"error", err}});
  return r;
}

}  // namespace ss::api
