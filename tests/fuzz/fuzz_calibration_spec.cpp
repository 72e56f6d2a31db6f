// Calibration files: ss::calibration::parse_calibration_spec.
#include "orchestrator/calibration/calibration_spec.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return ss::fuzz::run_json(data, size, [](const ss::json& j) {
    const auto spec = ss::calibration::parse_calibration_spec(j);
    if (spec.free.empty() || spec.targets.empty()) __builtin_trap();
  });
}
