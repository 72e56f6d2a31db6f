// Validation of the contact physics against the closed forms of physics.md, run through the
// product's own scenes (collision, pull_off, rolling).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "engine/scene.hpp"

using namespace ss;

namespace {

Result run(const json& scene, int threads = 1) {
  RunOptions o;
  o.threads = threads;
  return parse_scene(scene)->run(o);
}

json all_contacts(json s, const std::string& key, double v) {
  for (const char* t : {"po/po", "po/pl", "po/bl"}) s["contact"][t][key] = v;
  return s;
}

constexpr double kE = 2e8, kNu = 0.3, kRho = 7900;
double mass(double r) { return kRho * 4.0 / 3.0 * std::numbers::pi * r * r * r; }
double e_star() { return 1.0 / (2 * (1 - kNu * kNu) / kE); }
double hertz_duration(double m, double r, double v) {
  return 2.868 * std::pow(m * m / (r * e_star() * e_star() * v), 0.2);
}
double hertz_overlap(double m, double r, double v) {
  return std::pow(15.0 * m * v * v / (16.0 * e_star() * std::sqrt(r)), 0.4);
}

json elastic_collision(const std::string& target, std::vector<double> radii_um, double v) {
  json s = preset_scene("collision");
  s = all_contacts(s, "restitution", 1.0);
  s = all_contacts(s, "sliding_friction", 0.0);
  s = all_contacts(s, "rolling_friction", 0.0);
  s = all_contacts(s, "surface_energy", 0.0);
  s["target"] = target;
  s["radii_um"] = radii_um;
  s["normal_velocity_m_s"] = v;
  return s;
}

}  // namespace

struct HertzCase {
  const char* target;
  std::vector<double> radii_um;
};

class ElasticCollision : public ::testing::TestWithParam<HertzCase> {};

TEST_P(ElasticCollision, DurationAndOverlapMatchHertz) {
  const auto& c = GetParam();
  const double v = 0.2;
  Result r = run(elastic_collision(c.target, c.radii_um, v));
  ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
  double m_eff, r_eff;
  const double r0 = c.radii_um[0] * 1e-6;
  if (c.radii_um.size() == 1) {
    m_eff = mass(r0), r_eff = r0;
  } else {
    const double r1 = c.radii_um[1] * 1e-6;
    m_eff = mass(r0) * mass(r1) / (mass(r0) + mass(r1));
    r_eff = r0 * r1 / (r0 + r1);
  }
  const double tc = hertz_duration(m_eff, r_eff, v), dmax = hertz_overlap(m_eff, r_eff, v);
  EXPECT_NEAR(r.metrics["contact_duration_s"].get<double>(), tc, 0.02 * tc);
  EXPECT_NEAR(r.metrics["max_overlap_m"].get<double>(), dmax, 0.02 * dmax);
  // No damping: the bodies separate at the approach speed.
  EXPECT_NEAR(r.metrics["restitution_measured"].get<double>(), 1.0, 0.01);
}

INSTANTIATE_TEST_SUITE_P(Hertz, ElasticCollision,
                         ::testing::Values(HertzCase{"particle", {10, 10}},
                                           HertzCase{"particle", {10, 30}},
                                           HertzCase{"plate", {10}}, HertzCase{"plate", {30}}));

class Restitution : public ::testing::TestWithParam<double> {};

TEST_P(Restitution, MeasuredMatchesInput) {
  const double e = GetParam();
  for (const char* target : {"particle", "plate"}) {
    json s = elastic_collision(target, target == std::string("plate") ? std::vector<double>{10}
                                                                       : std::vector<double>{10, 10},
                               0.2);
    s = all_contacts(s, "restitution", e);
    Result r = run(s);
    ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
    // Tolerance: the damping of physics.md (beta from the linear-spring relation applied to
    // the Hertz stiffness) gives a restitution within 0.005 of the input over [0.1, 0.9]; the
    // largest deviation, -0.004, is at e = 0.1 (README table).
    EXPECT_NEAR(r.metrics["restitution_measured"].get<double>(), e, 0.005) << target;
  }
}

INSTANTIATE_TEST_SUITE_P(Values, Restitution, ::testing::Values(0.1, 0.3, 0.6, 0.9));

TEST(Restitution, ZeroRestitutionIsFiniteAndSticks) {
  json s = elastic_collision("plate", {10}, 0.2);
  s = all_contacts(s, "restitution", 0.0);
  Result r = run(s);
  ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
  const double e = r.metrics["restitution_measured"].get<double>();
  EXPECT_TRUE(std::isfinite(e));
  EXPECT_LT(e, 0.05);
}

TEST(Adhesion, PullOffForceIsJkr) {
  for (double gamma : {0.5e-3, 1e-3}) {
    for (auto radii : {std::vector<double>{10, 10}, std::vector<double>{5, 20}}) {
      json s = preset_scene("pull_off");
      s["contact"]["po/po"]["surface_energy"] = gamma;
      s["radii_um"] = radii;
      Result r = run(s);
      ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
      const double R = radii[0] * radii[1] / (radii[0] + radii[1]) * 1e-6;
      const double expected = 1.5 * std::numbers::pi * gamma * R;
      EXPECT_NEAR(r.metrics["pull_off_force_N"].get<double>(), expected, 0.01 * expected);
    }
  }
}

TEST(Adhesion, AdheredPairAtRestStaysAtEquilibriumOverlap) {
  // Free spheres started 20 % deeper than the JKR equilibrium relax to it and stay.
  const double R = 10e-6, gamma = 0.5e-3;
  SystemConfig cfg;
  cfg.contact[0] = {gamma, 0.7, 0.05, 0.6};
  cfg.gravity = 0;
  System sys(cfg);
  const double Es = e_star(), Reff = R / 2;
  const double A = 4.0 / 3.0 * Es * std::sqrt(Reff);
  const double B = std::sqrt(8 * std::numbers::pi * Es * gamma) * std::pow(Reff, 0.75);
  const double delta_eq = std::pow(B / A, 4.0 / 3.0);
  sys.add_particle(R, {0, 0, 0});
  sys.add_particle(R, {2 * R - 1.2 * delta_eq, 0, 0});
  sys.set_dt(0.1 * sys.rayleigh_dt());
  sys.initialize();
  sys.run(200000);
  ASSERT_EQ(sys.status(), RunOutcome::Ok) << sys.reason();
  const auto& p = sys.particles();
  const double delta = 2 * R - (p.x[1] - p.x[0]);
  EXPECT_NEAR(delta, delta_eq, 0.01 * delta_eq);
  EXPECT_LT(std::fabs(p.vx[0]) + std::fabs(p.vx[1]), 1e-9);
  sys.run(100000);  // and it stays there
  EXPECT_NEAR(2 * R - (p.x[1] - p.x[0]), delta_eq, 0.01 * delta_eq);
}

TEST(Rolling, SlideToRollTransition) {
  for (double mu : {0.3, 0.7}) {
    json s = preset_scene("rolling");
    s = all_contacts(s, "rolling_friction", 0.0);
    s = all_contacts(s, "sliding_friction", mu);
    s["velocity_m_s"] = 0.01;
    s["spin_rad_s"] = 0.0;
    s["max_time_s"] = 0.003;
    s["steps_after_stop"] = 0;
    Result r = run(s);
    ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
    const double v0 = 0.01, g = 9.81;
    const double t = 2 * v0 / (7 * mu * g);
    ASSERT_TRUE(r.metrics.contains("roll_start_time_s"));
    EXPECT_NEAR(r.metrics["roll_start_time_s"].get<double>(), t, 0.02 * t) << "mu " << mu;
    EXPECT_NEAR(r.metrics["roll_start_velocity_m_s"].get<double>(), 5.0 / 7.0 * v0, 0.02 * 5.0 / 7.0 * v0);
  }
}

TEST(Rolling, DecelerationAndRestWithoutChatter) {
  for (double mu_ro : {0.05, 0.2}) {
    json s = preset_scene("rolling");
    s = all_contacts(s, "rolling_friction", mu_ro);
    const double v0 = 0.005, R = 10e-6;
    s["radius_um"] = R * 1e6;
    s["velocity_m_s"] = v0;
    s["spin_rad_s"] = v0 / R;  // launched in pure rolling
    s["steps_after_stop"] = 100000;
    Result r = run(s);
    ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
    const double a = 5.0 / 7.0 * mu_ro * 9.81;
    EXPECT_NEAR(r.metrics["rolling_deceleration_m_s2"].get<double>(), a, 0.02 * a);
    ASSERT_TRUE(r.metrics.contains("stop_time_s"));
    EXPECT_NEAR(r.metrics["stop_time_s"].get<double>(), v0 / a, 0.02 * v0 / a);
    EXPECT_NEAR(r.metrics["stop_distance_m"].get<double>(), v0 * v0 / (2 * a), 0.03 * v0 * v0 / (2 * a));
    EXPECT_EQ(r.metrics["omega_sign_flips_after_stop"].get<int>(), 0);
    EXPECT_EQ(r.metrics["steps_after_stop"].get<int>(), 100000);
    EXPECT_LT(std::fabs(r.metrics["final_velocity_m_s"].get<double>()), 1e-6 * v0);
  }
}
