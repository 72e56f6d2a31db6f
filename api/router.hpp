#pragma once
// Dispatch from the route table (api/routes.hpp): finds the route a request's path and method
// name, runs its checks, calls its handler and serialises the reply. Paths outside /api/ are
// files of the dashboard (api/static_files.hpp).
#include "api/api.hpp"
#include "api/routes.hpp"

namespace ss::api {

// 404 for a path no route has, 405 (with Allow) for a method it lacks, 204 for OPTIONS; the
// route's refusals are thrown as HttpError.
Response dispatch(Services& s, const Request& req);

}  // namespace ss::api
