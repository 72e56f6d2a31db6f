// Campaign files and POST /api/campaigns bodies: ss::campaign::parse_campaign_spec.
#include "orchestrator/campaign/campaign_spec.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return ss::fuzz::run_json(data, size, [](const ss::json& j) {
    const auto spec = ss::campaign::parse_campaign_spec(j);
    if (spec.spec_hash.size() != 64) __builtin_trap();
  });
}
