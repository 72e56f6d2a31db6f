// `pull_off`: two adhered spheres separated quasi-statically (displacement control); the
// largest tensile force is the JKR pull-off force 3/2 pi gamma R* of physics.md.
#include <cmath>

#include "engine/scene.hpp"
#include "engine/scenes/common_presets.hpp"

namespace ss {
namespace {

struct PullOffScene : Scene {
  CommonScene c;
  double r0 = 0, r1 = 0, v_pull = 0, max_time = 0;

  Result run(const RunOptions& opts) override {
    System sys(make_config(c, opts.threads));
    const ContactConstants cc = ContactConstants::make(c.material, c.material, c.contact[0]);
    const double r_eff = r0 * r1 / (r0 + r1);
    // Equilibrium overlap: Hertz repulsion equals JKR attraction, A d^1.5 = B (R* d)^0.75.
    const double A = 4.0 / 3.0 * cc.E_eff * std::sqrt(r_eff);
    const double B = cc.jkr * std::pow(r_eff, 0.75);
    const double delta_eq = B > 0 ? std::pow(B / A, 4.0 / 3.0) : 0.0;
    sys.add_particle(r0, {0, 0, 0}, {}, {}, 1);
    sys.add_particle(r1, {r0 + r1 - delta_eq, 0, 0}, {v_pull, 0, 0}, {}, 2);
    sys.set_kinematic(0);
    sys.set_kinematic(1);
    sys.set_dt(resolve_dt(c, sys));
    sys.initialize();
    auto& p = sys.particles();
    const double t_end = max_time > 0 ? max_time : 2.0 * (delta_eq + 1e-12) / v_pull + 100 * sys.dt();
    ProgressReporter prog(opts, 2);
    const double t0 = monotonic_seconds();
    double max_tensile = 0, delta_at_max = 0;
    int64_t steps = 0;
    std::vector<double> sd, sf;
    const int64_t stride = std::max<int64_t>(1, static_cast<int64_t>(t_end / sys.dt() / 400));
    while (sys.time() < t_end && sys.status() == RunOutcome::Ok) {
      sys.step();
      ++steps;
      const double delta = r0 + r1 - (p.x[1] - p.x[0]);
      const double fn = -p.fx[0];  // repulsive > 0
      if (delta > 0 && -fn > max_tensile) max_tensile = -fn, delta_at_max = delta;
      if (steps % stride == 0) sd.push_back(delta), sf.push_back(fn);
      prog.update("pull", sys.time(), sys.time() / t_end, steps);
      if (delta < -1e-3 * r_eff) break;
      if (prog.cancelled()) {
        sys.set_status(RunOutcome::Cancelled, "cancelled");
        break;
      }
    }
    Result res;
    res.metrics["pull_off_force_N"] = max_tensile;
    res.metrics["pull_off_force_theory_N"] = jkr_pull_off_force(c.contact[0].surface_energy, r_eff);
    res.metrics["overlap_at_pull_off_m"] = delta_at_max;
    res.metrics["equilibrium_overlap_m"] = delta_eq;
    res.metrics["surface_energy_simulated_J_m2"] = c.contact[0].surface_energy;
    res.series["pull"] = {{"overlap_m", sd}, {"normal_force_N", sf}};
    finish_result(res, sys, monotonic_seconds() - t0, steps);
    return res;
  }
};

}  // namespace

std::unique_ptr<Scene> parse_pull_off(ObjectReader& r) {
  auto s = std::make_unique<PullOffScene>();
  s->c = parse_common(r, 0.0);
  auto radii = r.numbers("radii_um", 2, 2, 1e-3, 1e5);
  s->r0 = radii[0] * 1e-6, s->r1 = radii[1] * 1e-6;
  s->v_pull = r.number_excl("pull_velocity_m_s", 0, true, 10.0, false);
  s->max_time = r.number_or("max_time_s", 0.0, 0.0, 100.0);
  r.finish();
  if (!(s->c.contact[0].surface_energy > 0))
    throw InputError("contact.po/po.surface_energy", "must be > 0 for a pull-off test");
  return s;
}

json preset_pull_off() {
  json j = reference_common("pull_off", 0.0);
  j["radii_um"] = {10.0, 10.0};
  j["pull_velocity_m_s"] = 1e-6;
  j["max_time_s"] = 0.0;
  return j;
}

}  // namespace ss
