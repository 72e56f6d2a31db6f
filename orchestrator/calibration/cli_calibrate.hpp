#pragma once
// `spreadsense calibrate FILE --db PATH [--workers N] [--json]` and
// `spreadsense calibrate show --db PATH [ID] [--json]` (orchestrator/CALIBRATION.md).
#include <string>
#include <vector>

namespace ss {

int cmd_calibrate(const std::vector<std::string>& args);

}  // namespace ss
