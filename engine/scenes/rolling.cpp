// `rolling`: a sphere launched along the plate. The virtual rolling test: the slide-to-roll
// transition (t = 2 v0 / (7 mu g), v = 5/7 v0 without spin), the rolling deceleration
// 5/7 mu_ro g, and whether the sphere stays at rest once stopped (no chatter).
#include <cmath>

#include "engine/scene.hpp"
#include "engine/scenes/common_presets.hpp"

namespace ss {
namespace {

// Overlap at which Hertz - JKR balances the weight (bisection on the stable branch).
double static_overlap(const ContactConstants& cc, double R, double weight) {
  auto f = [&](double d) {
    return 4.0 / 3.0 * cc.E_eff * std::sqrt(R) * std::pow(d, 1.5) - cc.jkr * std::pow(R * d, 0.75) - weight;
  };
  double lo = 0;
  if (cc.jkr > 0) {
    const double A = 4.0 / 3.0 * cc.E_eff * std::sqrt(R), B = cc.jkr * std::pow(R, 0.75);
    lo = std::pow(B / (2 * A), 4.0 / 3.0);  // minimum of the force curve
  }
  double hi = std::max(lo * 2, 1e-15);
  while (f(hi) < 0 && hi < R) hi *= 2;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) < 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

struct RollingScene : Scene {
  CommonScene c;
  double R = 0, v0 = 0, spin = 0, max_time = 0;
  int64_t steps_after_stop = 100000;

  Result run(const RunOptions& opts) override {
    System sys(make_config(c, opts.threads));
    const ContactParams& pl = c.contact[static_cast<int>(ContactType::PoPl)];
    const ContactConstants cc = ContactConstants::make(c.material, c.material, pl);
    sys.add_particle(R, {0, 0, R}, {v0, 0, 0}, {0, spin, 0}, 1);
    auto& p = sys.particles();
    const double delta0 = static_overlap(cc, R, p.m[0] * c.gravity);
    p.z[0] = R - delta0;
    BoxWall plate;
    plate.name = "plate";
    plate.lo = {-10.0, -1.0, -1e-3};
    plate.hi = {10.0, 1.0, 0.0};
    plate.type = ContactType::PoPl;
    sys.add_wall(plate);
    sys.set_dt(resolve_dt(c, sys));
    sys.initialize();
    const double dt = sys.dt(), g = c.gravity;
    const double slip0 = v0 - spin * (R - delta0);
    const double t_slide = pl.sliding_friction > 0 ? 2.0 * std::fabs(slip0) / (7.0 * pl.sliding_friction * g) : 0;
    const double t_roll = pl.rolling_friction > 0 ? std::fabs(v0) / (5.0 / 7.0 * pl.rolling_friction * g) : 0.01;
    const double t_end = max_time > 0 ? max_time : 1.5 * (t_slide + t_roll) + 1000 * dt;

    ProgressReporter prog(opts, 1);
    const double t0 = monotonic_seconds();
    double prev_slip = slip0, prev_v = v0, t_roll_start = slip0 == 0 ? 0.0 : -1, v_roll_start = slip0 == 0 ? v0 : 0;
    double t_stop = -1, x_stop = 0;
    std::vector<double> ts, vs, ws;  // sampled for the series and the deceleration fit
    const int64_t stride = std::max<int64_t>(1, static_cast<int64_t>((t_end / dt) / 2000));
    int64_t steps = 0, after = 0, flips = 0;
    double last_sign = 0;
    while (sys.status() == RunOutcome::Ok) {
      if (t_stop < 0 && sys.time() >= t_end) break;
      if (t_stop >= 0 && after >= steps_after_stop) break;
      sys.step();
      ++steps;
      const double t = sys.time();
      const double delta = R - p.z[0];
      const double slip = p.vx[0] - p.wy[0] * (R - delta);
      if (t_roll_start < 0 && (slip == 0 || (slip > 0) != (prev_slip > 0))) {
        const double f = prev_slip / (prev_slip - slip);  // interpolate the zero of the slip
        t_roll_start = t - dt + f * dt;
        v_roll_start = prev_v + f * (p.vx[0] - prev_v);
      }
      if (t_stop < 0 && t_roll_start >= 0 && (p.wy[0] == 0.0 || p.vx[0] <= 0.0)) {
        t_stop = t;
        x_stop = p.x[0];
      }
      if (t_stop >= 0) {
        ++after;
        if (p.wy[0] != 0.0) {
          const double s = p.wy[0] > 0 ? 1.0 : -1.0;
          if (last_sign != 0 && s != last_sign) ++flips;
          last_sign = s;
        }
      }
      if (steps % stride == 0 && ts.size() < 4000) ts.push_back(t), vs.push_back(p.vx[0]), ws.push_back(p.wy[0]);
      prev_slip = slip;
      prev_v = p.vx[0];
      const double total = t_end / dt + static_cast<double>(steps_after_stop);
      prog.update(t_stop < 0 ? "rolling" : "at rest", t, static_cast<double>(steps) / total, steps);
      if (prog.cancelled()) {
        sys.set_status(RunOutcome::Cancelled, "cancelled");
        break;
      }
    }
    Result res;
    if (t_roll_start >= 0) {
      res.metrics["roll_start_time_s"] = t_roll_start;
      res.metrics["roll_start_velocity_m_s"] = v_roll_start;
    }
    if (t_stop >= 0) {
      res.metrics["stop_time_s"] = t_stop;
      res.metrics["stop_distance_m"] = x_stop;
      res.metrics["omega_sign_flips_after_stop"] = flips;
      res.metrics["steps_after_stop"] = after;
    }
    // Deceleration: least-squares slope of v(t) over the middle 80 % of the rolling phase.
    if (t_roll_start >= 0) {
      const double a = t_roll_start, b = t_stop >= 0 ? t_stop : sys.time();
      double sx = 0, sy = 0, sxx = 0, sxy = 0, n = 0;
      for (size_t k = 0; k < ts.size(); ++k) {
        if (ts[k] < a + 0.1 * (b - a) || ts[k] > b - 0.1 * (b - a)) continue;
        sx += ts[k], sy += vs[k], sxx += ts[k] * ts[k], sxy += ts[k] * vs[k], n += 1;
      }
      if (n >= 3) res.metrics["rolling_deceleration_m_s2"] = -(n * sxy - sx * sy) / (n * sxx - sx * sx);
    }
    res.metrics["final_velocity_m_s"] = p.vx[0];
    res.metrics["final_omega_rad_s"] = p.wy[0];
    res.series["motion"] = {{"t_s", ts}, {"vx_m_s", vs}, {"wy_rad_s", ws}};
    finish_result(res, sys, monotonic_seconds() - t0, steps);
    return res;
  }
};

}  // namespace

std::unique_ptr<Scene> parse_rolling(ObjectReader& r) {
  auto s = std::make_unique<RollingScene>();
  s->c = parse_common(r, 9.81);
  s->R = r.number("radius_um", 1e-3, 1e5) * 1e-6;
  s->v0 = r.number("velocity_m_s", -100, 100);
  s->spin = r.number_or("spin_rad_s", 0.0, -1e9, 1e9);
  s->max_time = r.number_or("max_time_s", 0.0, 0.0, 100.0);
  s->steps_after_stop = r.integer_or("steps_after_stop", 100000, 0, 100000000);
  r.finish();
  if (!(s->c.gravity > 0)) throw InputError("gravity_m_s2", "must be > 0 for a rolling test");
  return s;
}

json preset_rolling() {
  json j = reference_common("rolling", 9.81);
  j["radius_um"] = 10.0;
  j["velocity_m_s"] = 0.01;
  j["spin_rad_s"] = 0.0;
  j["max_time_s"] = 0.0;
  j["steps_after_stop"] = 100000;
  return j;
}

}  // namespace ss
