// `collision`: two spheres, or a sphere and the plate, meeting at a given normal speed.
// The virtual drop test: measured restitution, contact duration, largest overlap and the
// largest tensile force, to compare with the Hertz closed forms of physics.md.
#include <cmath>

#include "engine/scene.hpp"

namespace ss {
namespace {

struct CollisionScene : Scene {
  CommonScene c;
  bool plate = false;
  std::vector<double> radii;  // m
  double vn = 0, vt = 0;
  std::vector<Vec3> spins;
  double max_time = 0;  // 0: automatic
  bool record_series = true;

  Result run(const RunOptions& opts) override {
    System sys(make_config(c, opts.threads));
    const double r0 = radii[0];
    const double r1 = plate ? 0.0 : radii[1];
    Vec3 w0 = spins.size() > 0 ? spins[0] : Vec3{}, w1 = spins.size() > 1 ? spins[1] : Vec3{};
    // Start a few steps apart so the approach is resolved; the gap is set after dt is known.
    sys.add_particle(r0, {0, 0, 0}, {}, w0, 1);
    if (!plate) sys.add_particle(r1, {r0 + r1, 0, 0}, {}, w1, 2);
    if (plate) {
      BoxWall w;
      w.name = "plate";
      w.lo = {-1.0, -1.0, -1e-3};
      w.hi = {1.0, 1.0, 0.0};
      w.type = ContactType::PoPl;
      sys.add_wall(w);
    }
    const double dt = resolve_dt(c, sys);
    sys.set_dt(dt);
    auto& p = sys.particles();
    const double gap = 3.0 * vn * dt;
    if (plate) {
      p.z[0] = r0 + gap;
      p.vx[0] = vt;
      p.vz[0] = -vn;
    } else {
      const double m0 = p.m[0], m1 = p.m[1], M = m0 + m1;
      p.x[1] = r0 + r1 + gap;
      p.vx[0] = vn * m1 / M, p.vx[1] = -vn * m0 / M;
      p.vy[0] = vt * m1 / M, p.vy[1] = -vt * m0 / M;
    }
    sys.initialize();
    const double m_eff = plate ? p.m[0] : p.m[0] * p.m[1] / (p.m[0] + p.m[1]);
    const double r_eff = plate ? r0 : r0 * r1 / (r0 + r1);
    const double E_eff = effective_modulus(c.material, c.material);
    // Hertz duration, to size the run: 2.868 (m*^2 / (R* E*^2 v))^(1/5).
    const double tc = 2.868 * std::pow(m_eff * m_eff / (r_eff * E_eff * E_eff * vn), 0.2);
    const double t_end = max_time > 0 ? max_time : 20.0 * tc + 10.0 * dt;

    auto overlap_and_force = [&](double& delta, double& fn, double& vrel_n) {
      if (plate) {
        delta = r0 - p.z[0];
        fn = p.fz[0] + p.m[0] * c.gravity;  // contact force along +z (repulsive > 0)
        vrel_n = p.vz[0];                    // > 0 separating
      } else {
        const double d = p.x[1] - p.x[0];
        delta = r0 + r1 - d;
        fn = -p.fx[0];
        vrel_n = p.vx[1] - p.vx[0];
      }
    };
    ProgressReporter prog(opts, p.size());
    const double t0 = monotonic_seconds();
    double delta = 0, fn = 0, vrn = 0, prev_delta = 0;
    overlap_and_force(prev_delta, fn, vrn);
    double t_start = -1, t_stop = -1, max_delta = 0, max_tensile = 0;
    bool in_contact = false;
    std::vector<double> st, sd, sf;
    const int64_t stride = std::max<int64_t>(1, static_cast<int64_t>(tc / dt / 200.0));
    int64_t steps = 0;
    while (sys.time() < t_end && sys.status() == RunOutcome::Ok) {
      sys.step();
      ++steps;
      overlap_and_force(delta, fn, vrn);
      const double t = sys.time();
      if (!in_contact && delta > 0 && t_start < 0) {
        in_contact = true;
        t_start = t - dt * delta / (delta - prev_delta);  // linear interpolation of the crossing
      } else if (in_contact && delta <= 0) {
        in_contact = false;
        t_stop = t - dt * delta / (delta - prev_delta);
      }
      if (delta > 0) {
        max_delta = std::max(max_delta, delta);
        max_tensile = std::max(max_tensile, -fn);
      }
      if (record_series && t_start >= 0 && (steps % stride == 0) && st.size() < 5000) {
        st.push_back(t), sd.push_back(delta), sf.push_back(fn);
      }
      prev_delta = delta;
      prog.update("collision", t, t / t_end, steps);
      if (t_stop > 0 && t > t_stop + 5 * dt) break;  // separated: the outcome is known
      if (prog.cancelled()) {
        sys.set_status(RunOutcome::Cancelled, "cancelled");
        break;
      }
    }
    Result res;
    res.metrics["contact_duration_s"] = t_stop > 0 ? t_stop - t_start : sys.time() - std::max(t_start, 0.0);
    res.metrics["separated"] = t_stop > 0;
    res.metrics["restitution_measured"] = t_stop > 0 ? std::max(0.0, vrn) / vn : 0.0;
    res.metrics["max_overlap_m"] = max_delta;
    res.metrics["max_tensile_force_N"] = max_tensile;
    res.metrics["hertz_contact_duration_s"] = tc;
    res.metrics["hertz_max_overlap_m"] =
        std::pow(15.0 * m_eff * vn * vn / (16.0 * E_eff * std::sqrt(r_eff)), 0.4);
    if (record_series) res.series["contact"] = {{"t_s", st}, {"overlap_m", sd}, {"normal_force_N", sf}};
    finish_result(res, sys, monotonic_seconds() - t0, steps);
    return res;
  }
};

}  // namespace

std::unique_ptr<Scene> parse_collision(ObjectReader& r) {
  auto s = std::make_unique<CollisionScene>();
  s->c = parse_common(r, 0.0);
  s->plate = r.string_or("target", "particle", {"particle", "plate"}) == "plate";
  s->radii = r.numbers("radii_um", s->plate ? 1 : 2, s->plate ? 1 : 2, 1e-3, 1e5);
  for (auto& v : s->radii) v *= 1e-6;
  s->vn = r.number_excl("normal_velocity_m_s", 0, true, 1e3, false);
  s->vt = r.number_or("tangential_velocity_m_s", 0.0, -1e3, 1e3);
  if (r.has("spins_rad_s")) {
    const json& sp = r.raw("spins_rad_s");
    if (!sp.is_array() || sp.size() != s->radii.size())
      throw InputError(r.path_of("spins_rad_s"), "must be an array of " + std::to_string(s->radii.size()) +
                                                     " [wx, wy, wz] vectors");
    for (size_t i = 0; i < sp.size(); ++i) {
      const std::string path = r.path_of("spins_rad_s") + "[" + std::to_string(i) + "]";
      if (!sp[i].is_array() || sp[i].size() != 3) throw InputError(path, "must be [wx, wy, wz]");
      s->spins.push_back({check_number(sp[i][0], path + "[0]", -1e9, 1e9),
                          check_number(sp[i][1], path + "[1]", -1e9, 1e9),
                          check_number(sp[i][2], path + "[2]", -1e9, 1e9)});
    }
  }
  s->max_time = r.number_or("max_time_s", 0.0, 0.0, 10.0);
  s->record_series = r.boolean_or("record_series", true);
  r.finish();
  return s;
}

json preset_collision() {
  json j = {{"kind", "collision"},
            {"material", {{"E_Pa", 2e8}, {"nu", 0.3}, {"rho_kg_m3", 7900}}},
            {"contact",
             {{"po/po", {{"surface_energy", 0.0}, {"sliding_friction", 0.7}, {"rolling_friction", 0.05}, {"restitution", 0.6}}},
              {"po/pl", {{"surface_energy", 0.0}, {"sliding_friction", 0.7}, {"rolling_friction", 0.05}, {"restitution", 0.6}}},
              {"po/bl", {{"surface_energy", 0.0}, {"sliding_friction", 0.7}, {"rolling_friction", 0.05}, {"restitution", 0.6}}}}},
            {"dt_fraction", 0.1},
            {"seed", 1},
            {"replicate", 0},
            {"surface_energy_reference_E_Pa", 2e8},
            {"overlap_abort", 0.05},
            {"max_speed_m_s", 100.0},
            {"gravity_m_s2", 0.0},
            {"kernel", "auto"},
            {"target", "particle"},
            {"radii_um", {10.0, 10.0}},
            {"normal_velocity_m_s", 0.1},
            {"tangential_velocity_m_s", 0.0},
            {"max_time_s", 0.0},
            {"record_series", true}};
  return j;
}

}  // namespace ss
