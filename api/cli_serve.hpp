#pragma once
// `spreadsense serve`: the REST API, the dashboard and the embedded scheduler (api/README.md).
#include <string>
#include <vector>

namespace ss {

int cmd_serve(const std::vector<std::string>& args);

}  // namespace ss
