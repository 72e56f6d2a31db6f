// `spreading`: generation in the supply box, release and rest on the feeding plate, the blade's
// sweep across the step and the building plate, settle, analysis (spreading-scene.md,
// metrics.md). run() reads as that sequence; each phase and sampler lives in its own file here.
#include "engine/scenes/spreading/spreading_scene.hpp"

#include <cmath>

#include "engine/analysis/segregation.hpp"
#include "engine/dem/contact_law.hpp"
#include "engine/scenes/packing_state.hpp"
#include "engine/util/clock.hpp"
#include "engine/scenes/spreading/final_analysis.hpp"
#include "engine/scenes/spreading/phases.hpp"
#include "engine/scenes/spreading/samplers.hpp"
#include "engine/scenes/spreading/setup.hpp"

namespace ss {
namespace {

// Single-core throughput of this scene on the development machine, in bound particle-steps
// (estimate()'s upper bound) per second of one core: spreading-smoke 1.77e7 and
// spreading-quick 1.58e7 (medians of 6 and 3 runs) with the batched kernel (a forecast for
// estimates).
constexpr double kMeasuredParticleStepsPerS = 1.6e7;

// Wall time of each phase since the previous one (timings.phases_s).
class PhaseClock {
 public:
  PhaseClock() : start_(monotonic_seconds()), last_(start_) {}
  void lap(const char* phase) {
    const double now = monotonic_seconds();
    laps_[phase] = now - last_;
    last_ = now;
  }
  double elapsed() const { return monotonic_seconds() - start_; }
  const json& laps() const { return laps_; }

 private:
  double start_, last_;
  json laps_ = json::object();
};

}  // namespace

SpreadingScene::SpreadingScene(CommonScene common, SpreadingParams params,
                               SizeDistribution powder_um)
    : c_(std::move(common)), p_(std::move(params)), powder_(std::move(powder_um)) {}

double SpreadingScene::estimated_dt() const {
  if (c_.dt_s) return *c_.dt_s;
  return c_.dt_fraction * rayleigh_time(0.5 * p_.d_min, c_.material);
}

json SpreadingScene::estimate() const {
  const double dt = estimated_dt();
  const int64_t rest = std::llround(p_.rest_time / dt);
  const double travel =
      p_.supply_length + 0.5 * p_.d_min + p_.spreading_length + p_.blade_thickness;
  const int64_t spread = static_cast<int64_t>(std::ceil(travel / (p_.blade_speed * dt)));
  const int64_t settle = std::llround(p_.settle_time / dt);
  const int64_t total = rest + spread + settle;
  // Upper bound: particles removed along the way no longer cost anything.
  const double ps = static_cast<double>(p_.particles) * static_cast<double>(total);
  return {{"particles", p_.particles},
          {"dt_s", dt},
          {"steps",
           {{"release_rest", rest}, {"spreading", spread}, {"settle", settle}, {"total", total}}},
          {"simulated_time_s", static_cast<double>(total) * dt},
          {"particle_steps", ps},
          {"wall_time_s", ps / kMeasuredParticleStepsPerS},
          {"wall_time_basis",
           "particle_steps / " + format_number(kMeasuredParticleStepsPerS) +
               " particle-steps/s (one core, measured on spreading-smoke/-quick runs)"}};
}

double SpreadingScene::estimated_particle_steps() const {
  return estimate()["particle_steps"].get<double>();
}

json SpreadingScene::analyze_state(const std::vector<double>& x, const std::vector<double>& y,
                                   const std::vector<double>& z,
                                   const std::vector<double>& r) const {
  const double d43_powder = analysis::d43_of_radii(draw_supply_radii(p_, powder_, c_.seed));
  std::vector<double> bx, by, bz, br;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!over_building_plate(p_, x[i], z[i])) continue;
    // Periodic in y: bring every centre into [0, W).
    bx.push_back(x[i]), by.push_back(y[i] - p_.width * std::floor(y[i] / p_.width));
    bz.push_back(z[i]), br.push_back(r[i]);
  }
  const analysis::ParticleView v{bx.data(), by.data(), bz.data(), br.data(), bx.size()};
  json m = bed_quality_json(v, p_);
  m.update(d43_profile_json(v, p_, d43_powder));
  m["particles_in_state"] = x.size();
  m["particles_deposited"] = bx.size();
  return m;
}

Result SpreadingScene::run(const RunOptions& opts) {
  PhaseClock clock;
  const SupplyPowder supply = generate_supply(p_, powder_, c_.seed);
  SpreadingRun run(c_, p_, opts, supply, estimate()["steps"]["total"].get<int64_t>());
  run.resume_from_checkpoint();
  clock.lap("generation");

  const RestOutcome rest = run.release_and_rest();
  clock.lap("release_rest");

  const BladeTravel travel = run.start_blade();
  const double blade_end_x = run.sweep();
  clock.lap("spreading");

  run.settle();
  clock.lap("settle");

  Result res;
  run.begin_analysis();
  analyse_final_state(res.metrics, run, p_, {supply, rest, travel, blade_end_x});
  run.samplers().write(res, run.sys().status() == RunOutcome::Ok);
  clock.lap("analysis");

  if (!opts.out_dir.empty()) save_packing_state(opts.out_dir + "/final_state.data", run.sys());
  run.snapshots().write(res);
  const double wall = clock.elapsed();
  finish_result(res, run.sys(), wall, run.steps_done());
  // Particle count at generation (removals happen along the way) and the exact work done.
  res.timings["particles"] = supply.radii.size();
  res.timings["particles_final"] = run.sys().particles().size();
  res.timings["particle_steps"] = run.particle_steps();
  res.timings["particle_steps_per_s"] = wall > 0 ? run.particle_steps() / wall : 0.0;
  res.timings["phases_s"] = clock.laps();
  if (run.checkpoints().enabled()) res.timings["checkpoints"] = run.checkpoints().summary();
  return res;
}

std::unique_ptr<Scene> parse_spreading(ObjectReader& r) {
  CommonScene c = parse_common(r, 9.81);
  SpreadingParams P = read_spreading_keys(r);
  ObjectReader pw = r.object("powder");
  SizeDistribution powder = read_powder(pw, P.porosity);
  r.finish();
  derive_and_check(P, powder);
  return std::make_unique<SpreadingScene>(std::move(c), std::move(P), std::move(powder));
}

}  // namespace ss
