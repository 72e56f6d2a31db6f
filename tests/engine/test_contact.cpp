// Tangential spring, periodic wrap, energy conservation and kernel specialisation, on
// hand-built systems.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "engine/dem/system.hpp"
#include "engine/util/rng.hpp"

using namespace ss;

namespace {
constexpr double kPi = std::numbers::pi;
SystemConfig base_config(double gamma = 0, double mu = 0.7, double mu_ro = 0.0, double e = 0.6) {
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {gamma, mu, mu_ro, e};
  cfg.gravity = 0;
  return cfg;
}
}  // namespace

TEST(Tangential, RigidRotationOfAPairMakesNoTangentialForce) {
  // An adhered pair at its equilibrium overlap spinning rigidly about its centre: the
  // contact frame turns with it, the spring must turn too and stay empty.
  const double R = 10e-6, gamma = 1e-3, omega = 200.0;
  System sys(base_config(gamma, 0.7, 0.0, 0.6));
  const double Es = effective_modulus(Material{}, Material{}), Reff = R / 2;
  const double d_eq = std::pow(std::sqrt(8 * kPi * Es * gamma) * std::pow(Reff, 0.75) /
                                   (4.0 / 3.0 * Es * std::sqrt(Reff)), 4.0 / 3.0);
  const double half = R - 0.5 * d_eq;
  sys.add_particle(R, {-half, 0, 0}, {0, -omega * half, 0}, {0, 0, omega});
  sys.add_particle(R, {half, 0, 0}, {0, omega * half, 0}, {0, 0, omega});
  sys.set_dt(0.1 * sys.rayleigh_dt());
  sys.initialize();
  const auto& p = sys.particles();
  const int64_t quarter_turn = static_cast<int64_t>(0.5 * kPi / omega / sys.dt());
  double max_ft = 0;
  for (int64_t s = 0; s < quarter_turn; s += 100) {
    sys.run(100);
    const Vec3 n = sys.separation(0, 1) * (1.0 / norm(sys.separation(0, 1)));
    const Vec3 f{p.fx[0], p.fy[0], p.fz[0]};
    const Vec3 ft = f - n * dot(f, n);
    max_ft = std::max(max_ft, norm(ft));
  }
  ASSERT_EQ(sys.status(), RunOutcome::Ok) << sys.reason();
  // The pair has turned by 90 degrees; the spin is unchanged and no tangential force arose
  // (compared with the pull-off force scale 3/2 pi gamma R*).
  const double f_scale = 1.5 * kPi * gamma * Reff;
  EXPECT_LT(max_ft, 1e-6 * f_scale);
  EXPECT_NEAR(p.wz[0], omega, 1e-6 * omega);
  EXPECT_NEAR(p.wz[1], omega, 1e-6 * omega);
}

TEST(Tangential, SlidingContactHoldsCoulombLimitWithoutSpringGrowth) {
  // A sphere held at a fixed overlap on the plate and dragged along it: |F_t| = mu |F_n| at
  // every step. When the drag reverses, the force must reverse after an elastic travel of
  // about 2 mu F_n / k_t, not after the whole distance slid (which a growing spring would need).
  const double R = 10e-6, mu = 0.5, v = 0.01, delta = 1e-8;
  SystemConfig cfg = base_config(0, mu, 0, 0.6);
  System sys(cfg);
  sys.add_particle(R, {0, 0, R - delta}, {v, 0, 0});
  sys.set_kinematic(0);
  BoxWall plate;
  plate.lo = {-1, -1, -1e-3};
  plate.hi = {1, 1, 0};
  sys.add_wall(plate);
  sys.set_dt(0.1 * sys.rayleigh_dt());
  sys.initialize();
  auto& p = sys.particles();
  const double Es = effective_modulus(Material{}, Material{});
  const double Gs = effective_shear_modulus(Material{}, Material{});
  const double fn = 4.0 / 3.0 * Es * std::sqrt(R) * std::pow(delta, 1.5);
  const double kt = 8 * Gs * std::sqrt(R * delta);
  sys.run(20000);  // slides 20000 * dt * v, far beyond the elastic range
  ASSERT_EQ(sys.status(), RunOutcome::Ok);
  const double slid = 20000 * sys.dt() * v;
  ASSERT_GT(slid, 50 * mu * fn / kt);
  EXPECT_NEAR(std::fabs(p.fx[0]), mu * fn, 1e-9 * mu * fn);
  EXPECT_NEAR(p.fz[0], fn, 1e-9 * fn);
  p.vx[0] = -v;  // reverse the drag
  const double elastic = 2 * mu * fn / kt;
  int64_t steps = 0;
  while (p.fx[0] < 0 && steps < 20000) sys.step(), ++steps;
  const double travel = static_cast<double>(steps) * sys.dt() * v;
  EXPECT_LT(travel, 1.5 * elastic);
  EXPECT_GT(travel, 0.05 * elastic);  // damping flips with the velocity, so it is less
}

namespace {
// Two spheres in grazing, sliding contact moving as a pair through space.
void add_pair(System& sys, Vec3 c) {
  const double R = 10e-6;
  sys.add_particle(R, c + Vec3{-R + 0.01e-6, 0, 0}, {2.001, 0.05, 0.0}, {0, 0, 300});
  sys.add_particle(R, c + Vec3{R - 0.01e-6, 0, 0}, {1.999, -0.05, 0.0}, {0, 0, -100});
}
}  // namespace

TEST(Periodic, ContactAcrossTheBoundaryKeepsItsHistory) {
  // The same adhesive sliding pair, once far from any boundary and once crossing a periodic
  // boundary (with rebuilds during the contact): the relative motion must be identical.
  SystemConfig cfg = base_config(1e-3, 0.7, 0.05, 0.1);  // sticky: the pair stays in contact
  cfg.skin = 1e-6;  // small skin: several rebuilds while in contact
  SystemConfig per = cfg;
  per.domain.periodic = {true, false, false};
  per.domain.lo = {0, 0, 0};
  per.domain.hi = {100e-6, 0, 0};
  System a(cfg), b(per);
  add_pair(a, {1e-3, 0, 0});
  add_pair(b, {100e-6 - 1e-6, 0, 0});  // straddles x = L and drifts across it
  for (System* s : {&a, &b}) {
    s->set_dt(0.1 * s->rayleigh_dt());
    s->initialize();
  }
  int64_t rebuilds_in_contact = 0, steps_in_contact = 0;
  for (int k = 0; k < 400; ++k) {
    a.step();
    const int64_t before = b.rebuilds();
    b.step();
    if (norm(b.separation(0, 1)) < 20e-6) {
      ++steps_in_contact;
      rebuilds_in_contact += b.rebuilds() - before;
    }
  }
  ASSERT_EQ(b.status(), RunOutcome::Ok) << b.reason();
  EXPECT_GE(rebuilds_in_contact, 2);
  EXPECT_GE(steps_in_contact, 200);
  const Vec3 da = a.separation(0, 1), db = b.separation(0, 1);
  EXPECT_NEAR(da.x, db.x, 1e-15);
  EXPECT_NEAR(da.y, db.y, 1e-15);
  const auto &pa = a.particles(), &pb = b.particles();
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_NEAR(pa.vy[i], pb.vy[i], 1e-9 * 0.05);
    EXPECT_NEAR(pa.wz[i], pb.wz[i], 1e-9 * 300);
  }
  // Particle 1 has wrapped to the start of the periodic box.
  EXPECT_LT(pb.x[1], 50e-6);
  EXPECT_NEAR(pa.fy[0], pb.fy[0], 1e-9 * std::fabs(pa.fy[0]) + 1e-30);
}

TEST(Energy, FrictionlessElasticSystemConservesEnergy) {
  // 300 spheres in a closed box under gravity, e = 1, mu = 0, no adhesion: report the
  // relative drift of kinetic + gravitational + Hertz elastic energy over 1e5 steps.
  SystemConfig cfg = base_config(0, 0, 0, 1.0);
  cfg.gravity = 9.81;
  System sys(cfg);
  Rng rng = Rng::for_scene(7);
  const double L = 150e-6;
  int placed = 0;
  for (int ix = 0; ix < 7 && placed < 300; ++ix)
    for (int iy = 0; iy < 7 && placed < 300; ++iy)
      for (int iz = 0; iz < 7 && placed < 300; ++iz, ++placed) {
        const double r = rng.uniform(6e-6, 9e-6);
        sys.add_particle(r, {10e-6 + ix * 20e-6, 10e-6 + iy * 20e-6, 10e-6 + iz * 20e-6},
                         {rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)});
      }
  const double big = 1e-3;
  auto wall = [&](Vec3 lo, Vec3 hi) {
    BoxWall w;
    w.lo = lo, w.hi = hi;
    sys.add_wall(w);
  };
  wall({-big, -big, -big}, {big, big, 0});
  wall({-big, -big, -big}, {0, big, big});
  wall({L, -big, -big}, {big, big, big});
  wall({-big, -big, -big}, {big, 0, big});
  wall({-big, L, -big}, {big, big, big});
  sys.set_dt(0.1 * sys.rayleigh_dt());
  sys.initialize();
  const double e0 = sys.kinetic_energy() + sys.potential_energy();
  const double ke0 = sys.kinetic_energy();
  size_t contacts_seen = 0;
  for (int k = 0; k < 1000; ++k) {
    sys.run(100);
    contacts_seen += sys.contact_counts().pair_contacts + sys.contact_counts().wall_contacts;
  }
  ASSERT_EQ(sys.status(), RunOutcome::Ok) << sys.reason();
  const double e1 = sys.kinetic_energy() + sys.potential_energy();
  const double drift = std::fabs(e1 - e0) / ke0;
  std::printf("energy drift over 1e5 steps: %.3e of the initial kinetic energy (%zu contacts sampled)\n",
              drift, contacts_seen);
  EXPECT_LT(drift, 1e-4);
  EXPECT_GT(contacts_seen, 1000u);  // the test does exercise contacts
}

TEST(Walls, ForceOnAWallBalancesTheWeightOfARestingSphere) {
  // A sphere resting on the plate at its Hertz static overlap pushes on it with its weight.
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {0.0, 0.7, 0.0, 0.6};
  System sys(cfg);
  const double R = 10e-6;
  sys.add_particle(R, {0, 0, R});
  BoxWall plate;
  plate.lo = {-1, -1, -1e-3};
  plate.hi = {1, 1, 0};
  sys.add_wall(plate);
  const double m = sys.particles().m[0], Es = effective_modulus(Material{}, Material{});
  const double delta = std::pow(m * 9.81 / (4.0 / 3.0 * Es * std::sqrt(R)), 2.0 / 3.0);
  sys.particles().z[0] = R - delta;
  sys.set_dt(0.1 * sys.rayleigh_dt());
  sys.initialize();
  sys.run(100);
  EXPECT_NEAR(sys.wall_force(0).z, -m * 9.81, 1e-6 * m * 9.81);
  EXPECT_NEAR(sys.wall_force(0).x, 0.0, 1e-12 * m * 9.81);
}
