#pragma once
// The bearer token of a server started with --token: which requests need it and how it is
// checked (in constant time, so its value cannot be guessed from response times).
#include <optional>
#include <string>

#include "api/http_message.hpp"

namespace ss::api {

// Every method but GET, HEAD and OPTIONS needs the token when the server has one.
bool needs_token(const std::string& method);

// The 401 answer (with WWW-Authenticate) if `req` needs the token and lacks it; nothing when
// the request may go on. An empty `token` means the server has none.
std::optional<Response> token_refusal(const std::string& token, const Request& req);

// Comparison whose time depends neither on where the texts differ nor on their lengths.
bool constant_time_equal(const std::string& a, const std::string& b);

}  // namespace ss::api
