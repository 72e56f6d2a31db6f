#pragma once
// The OpenAPI 3 description of the service (GET /api/openapi.json). The API tests check that it
// lists exactly the routes Api::routes() serves.
#include <string>

#include "engine/input_error.hpp"

namespace ss::api {

json openapi_document(const std::string& version);

}  // namespace ss::api
