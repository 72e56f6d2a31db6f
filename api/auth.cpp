// Bearer-token checks of api/auth.hpp.
#include "api/auth.hpp"

#include "engine/util/sha256.hpp"

namespace ss::api {

bool needs_token(const std::string& method) {
  return method != "GET" && method != "HEAD" && method != "OPTIONS";
}

std::optional<Response> token_refusal(const std::string& token, const Request& req) {
  if (token.empty() || !needs_token(req.method)) return std::nullopt;
  const std::string auth = req.header("authorization");
  const std::string prefix = "Bearer ";
  Response refusal;
  if (auth.empty() || auth.compare(0, prefix.size(), prefix) != 0) {
    refusal = error_response(401, "unauthorized",
                             auth.empty() ? "this server needs Authorization: Bearer <token> on "
                                            "every POST"
                                          : "the Authorization header must be 'Bearer <token>'");
  } else if (!constant_time_equal(auth.substr(prefix.size()), token)) {
    refusal = error_response(401, "unauthorized", "wrong token");
  } else {
    return std::nullopt;
  }
  refusal.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"spreadsense\"");
  return refusal;
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  // Compare SHA-256 digests: equal length, and the time does not depend on the first mismatch
  // or reveal the token's length.
  const std::string da = sha256_hex(a), db_ = sha256_hex(b);
  unsigned diff = 0;
  for (std::size_t i = 0; i < da.size(); ++i)
    diff |= static_cast<unsigned char>(da[i]) ^ static_cast<unsigned char>(db_[i]);
  return diff == 0;
}

}  // namespace ss::api
