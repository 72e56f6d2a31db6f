#pragma once
// `spreadsense campaign run|status|report|cancel` (orchestrator/README.md).
#include <string>
#include <vector>

namespace ss {

int cmd_campaign(const std::vector<std::string>& args);

}  // namespace ss
