// `function`: analytic test functions evaluated at once (no DEM), so designs and analysers
// can be checked on answers known in closed form. Inputs are the scene keys x1, x2, ...;
// the single metric is `y`.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "engine/util/rng.hpp"
#include "engine/scene.hpp"

namespace ss {
namespace {

struct FunctionScene : Scene {
  std::string name;
  std::vector<double> x;
  std::vector<double> coeffs;  // G-function a_i or linear coefficients
  double a = 7.0, b = 0.1;     // Ishigami constants
  double noise_std = 0;
  uint64_t seed = 1;
  int64_t replicate = 0;
  double delay_s = 0;  // wall time a run takes (sleeping), so workers can be caught mid-run

  Result run(const RunOptions& opts) override {
    const double t0 = monotonic_seconds();
    // The sleep stops at SIGTERM (opts.cancel) like a DEM run stops at a step boundary.
    while (monotonic_seconds() - t0 < delay_s) {
      if (opts.cancel && opts.cancel->load()) {
        Result res;
        res.status = RunOutcome::Cancelled;
        res.reason = "cancelled during delay_s";
        res.timings["wall_time_s"] = monotonic_seconds() - t0;
        return res;
      }
      const double left = delay_s - (monotonic_seconds() - t0);
      std::this_thread::sleep_for(std::chrono::duration<double>(std::min(0.01, std::max(0.0, left))));
    }
    double y = 0;
    if (name == "ishigami") {
      y = std::sin(x[0]) + a * std::sin(x[1]) * std::sin(x[1]) + b * std::pow(x[2], 4) * std::sin(x[0]);
    } else if (name == "sobol_g") {
      y = 1;
      for (size_t i = 0; i < x.size(); ++i) y *= (std::fabs(4 * x[i] - 2) + coeffs[i]) / (1 + coeffs[i]);
    } else {
      for (size_t i = 0; i < x.size(); ++i) y += coeffs[i] * x[i];
    }
    // Optional numerical noise, reproducible from the seed (stands in for DEM replicate spread).
    if (noise_std > 0) {
      Rng rng = Rng::for_scene(seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(replicate));
      y += noise_std * rng.normal();
    }
    Result res;
    res.metrics["y"] = y;
    res.timings["wall_time_s"] = monotonic_seconds() - t0;
    res.timings["steps"] = 0;
    res.timings["particles"] = 0;
    res.timings["particle_steps_per_s"] = 0;
    return res;
  }
};

}  // namespace

std::unique_ptr<Scene> parse_function(ObjectReader& r) {
  auto s = std::make_unique<FunctionScene>();
  s->name = r.string("name", {"ishigami", "sobol_g", "linear"});
  size_t n = 3;
  if (s->name == "sobol_g") {
    s->coeffs = r.numbers("a", 1, 64, 0.0, 1e9);
    n = s->coeffs.size();
  } else if (s->name == "linear") {
    s->coeffs = r.numbers("coefficients", 1, 64, -1e12, 1e12);
    n = s->coeffs.size();
  } else {
    s->a = r.number_or("a", 7.0, -1e6, 1e6);
    s->b = r.number_or("b", 0.1, -1e6, 1e6);
  }
  for (size_t i = 0; i < n; ++i) {
    const std::string key = "x" + std::to_string(i + 1);
    s->x.push_back(r.number(key, -1e12, 1e12));
  }
  s->noise_std = r.number_or("noise_std", 0.0, 0.0, 1e12);
  s->seed = static_cast<uint64_t>(r.integer_or("seed", 1, 0, (1LL << 53)));
  s->replicate = r.integer_or("replicate", 0, 0, 1000000);
  s->delay_s = r.number_or("delay_s", 0.0, 0.0, 60.0);
  r.finish();
  return s;
}

json preset_function() {
  return {{"kind", "function"}, {"name", "ishigami"}, {"a", 7.0}, {"b", 0.1}, {"x1", 0.0},
          {"x2", 0.0},          {"x3", 0.0},          {"noise_std", 0.0}, {"seed", 1}, {"replicate", 0}};
}

}  // namespace ss
