// Scene JSON (what `spreadsense sim` and the workers read): ss::parse_scene. Parsing only;
// a parsed scene's estimate() is cheap and is exercised too.
#include "engine/scene.hpp"
#include "tests/fuzz/fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return ss::fuzz::run_json(data, size, [](const ss::json& j) {
    const auto scene = ss::parse_scene(j);
    if (!scene) __builtin_trap();
    (void)scene->estimate();
  });
}
