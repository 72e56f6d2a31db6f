#pragma once
// The OpenAPI 3 description of the service (GET /api/openapi.json), its paths written from the
// route table (api/routes.hpp). The API tests check that it lists exactly the routes served.
#include <string>

#include "engine/input_error.hpp"

namespace ss::api {

json openapi_document(const std::string& version);

}  // namespace ss::api
