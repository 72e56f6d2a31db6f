// Hard cases stay numerically stable (finite state and the overlap criterion met, or a clean
// `unstable` with a reason, never NaN); determinism; specialised kernels equal the general one.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "engine/generation.hpp"
#include "engine/scene.hpp"

using namespace ss;

namespace {

json small_packing() {
  json s = preset_scene("packing");
  // A few layers in a small periodic box; strong gravity so it settles within 3 ms.
  s["particles"] = 60;
  s["box_um"] = {70.0, 70.0, 60.0};
  s["gravity_m_s2"] = 100.0;
  s["settle_time_s"] = 0.003;
  return s;
}

void set_all(json& s, const char* key, double v) {
  for (const char* t : {"po/po", "po/pl", "po/bl"}) s["contact"][t][key] = v;
}

void expect_stable(const json& scene, const std::string& label) {
  RunOptions o;
  Result r = parse_scene(scene)->run(o);
  ASSERT_EQ(r.status, RunOutcome::Ok) << label << ": " << r.reason;
  ASSERT_TRUE(r.metrics.contains("max_overlap_ratio")) << label;
  const double ov = r.metrics["max_overlap_ratio"].get<double>();
  EXPECT_TRUE(std::isfinite(ov)) << label;
  EXPECT_LT(ov, 0.01) << label << ": overlap criterion delta/2R < 0.01";
  for (const char* k : {"packing_fraction", "mean_coordination", "kinetic_energy_J"}) {
    ASSERT_TRUE(r.metrics[k].is_number()) << label << " " << k;
    EXPECT_TRUE(std::isfinite(r.metrics[k].get<double>())) << label << " " << k;
  }
  EXPECT_GT(r.metrics["mean_coordination"].get<double>(), 1.0) << label << ": the powder is in contact";
}

}  // namespace

TEST(HardCases, RestitutionZeroAndOne) {
  for (double e : {0.0, 1.0}) {
    json s = small_packing();
    set_all(s, "restitution", e);
    expect_stable(s, "e = " + std::to_string(e));
  }
}

TEST(HardCases, AgglomeratingSurfaceEnergy) {
  for (double g : {1e-3, 5e-3}) {
    json s = small_packing();
    set_all(s, "surface_energy", g);
    expect_stable(s, "gamma = " + std::to_string(g));
  }
}

TEST(HardCases, HighRollingFriction) {
  for (double mu : {0.2, 0.5}) {
    json s = small_packing();
    set_all(s, "rolling_friction", mu);
    expect_stable(s, "mu_ro = " + std::to_string(mu));
  }
}

TEST(HardCases, SlidingFrictionExtremes) {
  for (double mu : {0.0, 1.2}) {
    json s = small_packing();
    set_all(s, "sliding_friction", mu);
    expect_stable(s, "mu_sl = " + std::to_string(mu));
  }
}

TEST(HardCases, SizeRatioTenToOne) {
  json s = small_packing();
  s["diameter_um"] = {{"min", 3.0}, {"max", 30.0}};
  s["particles"] = 100;
  expect_stable(s, "size ratio 10:1");
}

TEST(HardCases, TimeStepAtPointThreeRayleigh) {
  json s = small_packing();
  s["dt_fraction"] = 0.3;
  expect_stable(s, "dt_fraction 0.3");
}

TEST(HardCases, ImpactTooFastIsCaughtAndReported) {
  json s = preset_scene("collision");
  s["normal_velocity_m_s"] = 60.0;  // Hertz overlap ratio about 0.4, far above the criterion
  RunOptions o;
  Result r = parse_scene(s)->run(o);
  EXPECT_EQ(r.status, RunOutcome::Unstable);
  EXPECT_NE(r.reason.find("overlap ratio"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("abort threshold"), std::string::npos) << r.reason;
  // Partial metrics are not reported as valid, and nothing is NaN.
  EXPECT_TRUE(r.metrics.empty());
  EXPECT_EQ(r.to_json().dump().find("NaN"), std::string::npos);
}

TEST(HardCases, ParticleLargerThanGapJammedUnderMovingBlade) {
  // A 30 um sphere on the plate, the blade's bottom edge 20 um above the plate coming at it
  // at 50 mm/s: the edge presses it into the plate and drags it along.
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {0.0, 0.7, 0.05, 0.6};
  System sys(cfg);
  const double R = 15e-6, gap = 20e-6;
  sys.add_particle(R, {0, 0, R});
  BoxWall plate;
  plate.lo = {-1e-3, -1e-3, -1e-4};
  plate.hi = {1e-3, 1e-3, 0};
  sys.add_wall(plate);
  BoxWall blade;
  blade.name = "blade";
  blade.type = ContactType::PoBl;
  blade.lo = {-R - 100e-6 - 1e-6, -1e-3, gap};
  blade.hi = {-R - 1e-6 + 10e-6, 1e-3, gap + 1e-3};  // front face 9 um ahead of the sphere's back
  blade.lo.x += 0, blade.hi.x -= 10e-6;
  blade.velocity = {0.05, 0, 0};
  sys.add_wall(blade);
  sys.set_dt(0.1 * sys.rayleigh_dt());
  sys.initialize();
  const int64_t steps = static_cast<int64_t>(2e-3 / sys.dt());  // blade travels 100 um
  sys.run(steps);
  const auto& p = sys.particles();
  const bool finite = std::isfinite(p.x[0]) && std::isfinite(p.z[0]) && std::isfinite(p.vx[0]);
  EXPECT_TRUE(finite);
  if (sys.status() == RunOutcome::Ok) {
    EXPECT_LT(sys.max_overlap_ratio_seen(), 0.01);
    EXPECT_GT(p.x[0], 50e-6);  // it was pushed along, not passed through
    EXPECT_LT(p.z[0], R + 1e-6);
  } else {
    EXPECT_FALSE(sys.reason().empty());
  }
}

namespace {

// Two particles overlapping each other by `pair_ratio` x 2R and a third overlapping the plate
// by `wall_ratio` x 2R, all at rest without gravity, R = 10 um.
std::unique_ptr<System> pressed(double pair_ratio, double wall_ratio, double abort) {
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {0.0, 0.5, 0.0, 0.5};
  cfg.gravity = 0;
  cfg.overlap_abort = abort;
  auto sys = std::make_unique<System>(cfg);
  const double R = 10e-6;
  sys->add_particle(R, {0, 0, R - 2 * R * wall_ratio});
  sys->add_particle(R, {100e-6, 0, 50e-6});
  sys->add_particle(R, {100e-6 + 2 * R - 2 * R * pair_ratio, 0, 50e-6});
  BoxWall plate;
  plate.name = "plate";
  plate.lo = {-1e-3, -1e-3, -1e-4};
  plate.hi = {1e-3, 1e-3, 0};
  sys->add_wall(plate);
  sys->set_dt(0.1 * sys->rayleigh_dt());
  sys->initialize();
  return sys;
}

}  // namespace

TEST(HardCases, OverlapIsReportedPerContactKindAndTheAbortNamesTheContact) {
  {
    // The wall contact is the larger one and above the threshold.
    auto sys = pressed(0.01, 0.03, 0.02);
    const auto kinds = sys->max_overlap_by_contact();
    ASSERT_EQ(kinds.size(), 2u);
    EXPECT_EQ(kinds[0].first, "pairs");
    EXPECT_NEAR(kinds[0].second, 0.01, 1e-9);
    EXPECT_EQ(kinds[1].first, "plate");
    EXPECT_NEAR(kinds[1].second, 0.03, 1e-9);
    EXPECT_NEAR(sys->max_overlap_ratio_seen(), 0.03, 1e-9);
    EXPECT_EQ(sys->max_overlap_time(), 0.0);  // at rest, pushed apart: largest at the start
    sys->run(1);
    ASSERT_EQ(sys->status(), RunOutcome::Unstable);
    const std::string& why = sys->reason();
    EXPECT_NE(why.find("abort threshold 0.02"), std::string::npos) << why;
    EXPECT_NE(why.find("particle 0 (R 10 um) and wall plate"), std::string::npos) << why;
  }
  {
    // The pair is the larger one.
    auto sys = pressed(0.04, 0.01, 0.02);
    EXPECT_NEAR(sys->max_overlap_by_contact()[0].second, 0.04, 1e-9);
    EXPECT_NEAR(sys->max_overlap_by_contact()[1].second, 0.01, 1e-9);
    sys->run(1);
    ASSERT_EQ(sys->status(), RunOutcome::Unstable);
    EXPECT_NE(sys->reason().find("particles 1 and 2 (R 10 and 10 um)"), std::string::npos) << sys->reason();
  }
}

namespace {

std::unique_ptr<System> bed(int threads, bool general, double gamma, double mu_ro) {
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {gamma, 0.7, mu_ro, 0.6};
  cfg.threads = threads;
  cfg.force_general_kernel = general;
  cfg.domain.periodic = {true, true, false};
  cfg.domain.hi = {150e-6, 150e-6, 0};
  auto sys = std::make_unique<System>(cfg);
  Rng rng = Rng::for_scene(42);
  std::vector<double> radii(300);
  for (auto& r : radii) r = rng.uniform(5e-6, 12e-6);
  PlacementRegion reg;
  reg.hi = {150e-6, 150e-6, 120e-6};
  reg.periodic = {true, true, false};
  const auto pos = place_without_overlap(radii, reg, rng);
  for (size_t i = 0; i < radii.size(); ++i) sys->add_particle(radii[i], pos[i], {0, 0, -0.5});
  BoxWall plate;
  plate.lo = {-1, -1, -1e-3};
  plate.hi = {1, 1, 0};
  sys->add_wall(plate);
  sys->set_dt(0.1 * sys->rayleigh_dt());
  sys->initialize();
  sys->run(8000);
  return sys;
}

bool bitwise_equal(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

void expect_same_state(const System& a, const System& b) {
  const auto &p = a.particles(), &q = b.particles();
  EXPECT_TRUE(bitwise_equal(p.x, q.x));
  EXPECT_TRUE(bitwise_equal(p.z, q.z));
  EXPECT_TRUE(bitwise_equal(p.vx, q.vx));
  EXPECT_TRUE(bitwise_equal(p.vz, q.vz));
  EXPECT_TRUE(bitwise_equal(p.wy, q.wy));
}

}  // namespace

TEST(Determinism, SameThreadCountGivesBitwiseIdenticalResults) {
  for (int threads : {1, 2}) {
    auto a = bed(threads, false, 0.5e-3, 0.05);
    auto b = bed(threads, false, 0.5e-3, 0.05);
    ASSERT_EQ(a->status(), RunOutcome::Ok) << a->reason();
    EXPECT_GT(a->contact_counts().pair_contacts, 100u);
    expect_same_state(*a, *b);
  }
}

TEST(Kernels, SpecialisedKernelEqualsGeneralKernelWithEffectsAtZero) {
  // No adhesion and no rolling friction: the specialised kernel must reproduce the general
  // kernel (every effect compiled in, parameters zero) exactly.
  auto spec = bed(1, false, 0.0, 0.0);
  auto gen = bed(1, true, 0.0, 0.0);
  EXPECT_STREQ(spec->kernel_name(), "hertz-mindlin");
  EXPECT_STREQ(gen->kernel_name(), "general");
  EXPECT_GT(spec->contact_counts().pair_contacts, 50u);
  expect_same_state(*spec, *gen);
  // Adhesion on, rolling off: the adhesion kernel equals the general one too.
  auto adh = bed(1, false, 0.5e-3, 0.0);
  auto gen2 = bed(1, true, 0.5e-3, 0.0);
  EXPECT_STREQ(adh->kernel_name(), "adhesion");
  expect_same_state(*adh, *gen2);
}
