// The batched pair kernel (engine/dem/contact_batch.*, pair_forces.*): the vectorised batch
// gives the bits of the scalar contact law, the contact candidates miss no contact, and the
// thread split (direct rows and buffered rows) loses no contribution.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

#include "engine/dem/contact_batch.hpp"
#include "engine/dem/contact_law.hpp"
#include "engine/generation.hpp"
#include "engine/dem/system.hpp"
#include "engine/util/rng.hpp"

using namespace ss;

namespace {

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// Random contacts covering sticking and sliding, fresh (zero) and old springs, approach and
// separation, and a spring not in the tangent plane.
PairBatch random_batch(size_t n, uint64_t seed) {
  PairBatch b;
  b.resize(n);
  b.n = n;
  Rng rng = Rng::for_scene(seed);
  for (size_t q = 0; q < n; ++q) {
    b.ri[q] = rng.uniform(5e-6, 15e-6);
    b.rj[q] = rng.uniform(5e-6, 15e-6);
    const double d = (b.ri[q] + b.rj[q]) * (1.0 - rng.uniform(1e-5, 5e-3));
    Vec3 u{rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    u = u * (1.0 / norm(u));
    b.dx[q] = d * u.x, b.dy[q] = d * u.y, b.dz[q] = d * u.z;
    b.mi[q] = 7900 * 4.18879 * std::pow(b.ri[q], 3);
    b.mj[q] = 7900 * 4.18879 * std::pow(b.rj[q], 3);
    b.vx[q] = rng.uniform(-0.5, 0.5), b.vy[q] = rng.uniform(-0.5, 0.5), b.vz[q] = rng.uniform(-0.5, 0.5);
    b.wix[q] = rng.uniform(-1e4, 1e4), b.wiy[q] = rng.uniform(-1e4, 1e4), b.wiz[q] = rng.uniform(-1e4, 1e4);
    b.wjx[q] = rng.uniform(-1e4, 1e4), b.wjy[q] = rng.uniform(-1e4, 1e4), b.wjz[q] = rng.uniform(-1e4, 1e4);
    const bool fresh = q % 4 == 0;
    const double h = q % 4 == 1 ? 1e-6 : 1e-9;  // large springs slide, small ones stick
    b.hx[q] = fresh ? 0.0 : rng.uniform(-h, h);
    b.hy[q] = fresh ? 0.0 : rng.uniform(-h, h);
    b.hz[q] = fresh ? 0.0 : rng.uniform(-h, h);
  }
  return b;
}

template <bool kAdhesion>
void expect_batch_equals_scalar(const ContactConstants& cc) {
  const double dt = 1e-8;
  PairBatch b = random_batch(1000, kAdhesion ? 7 : 3);
  const PairBatch in = b;
  PairBatch base = b;
  const double max_ov = evaluate_pair_batch(cc, kAdhesion, dt, b);
  const double max_ov_base = evaluate_pair_batch_baseline(cc, kAdhesion, dt, base);
  EXPECT_TRUE(same_bits(max_ov, max_ov_base));
  for (size_t q = 0; q < in.n; ++q)
    ASSERT_TRUE(same_bits(b.fx[q], base.fx[q]) && same_bits(b.fy[q], base.fy[q]) &&
                same_bits(b.fz[q], base.fz[q]) && same_bits(b.hx[q], base.hx[q]) &&
                same_bits(b.qz[q], base.qz[q]))
        << "the " << pair_batch_isa() << " batch and the baseline batch differ at contact " << q;
  double max_ref = 0;
  size_t sliding = 0;
  for (size_t q = 0; q < in.n; ++q) {
    // The scalar formula of the plain loop (this file is compiled without the kernel's
    // vectorisation flags, in the baseline instruction set).
    const Vec3 dv{in.dx[q], in.dy[q], in.dz[q]};
    const double rs = in.ri[q] + in.rj[q];
    const double d = std::sqrt(dot(dv, dv));
    const Vec3 nrm = dv * (1.0 / d);
    const double delta = rs - d;
    const double rci = in.ri[q] - 0.5 * delta, rcj = in.rj[q] - 0.5 * delta;
    const Vec3 wi{in.wix[q], in.wiy[q], in.wiz[q]}, wj{in.wjx[q], in.wjy[q], in.wjz[q]};
    const Vec3 vrel = Vec3{in.vx[q], in.vy[q], in.vz[q]} + cross(wi * rci + wj * rcj, nrm);
    Vec3 h{in.hx[q], in.hy[q], in.hz[q]};
    const ContactResult r = contact_force<kAdhesion>(cc, nrm, delta, in.ri[q] * in.rj[q] / rs,
                                                     in.mi[q] * in.mj[q] / (in.mi[q] + in.mj[q]), vrel, h, dt);
    const Vec3 tq = cross(nrm, r.tangential);
    ASSERT_TRUE(same_bits(b.fx[q], r.force.x) && same_bits(b.fy[q], r.force.y) && same_bits(b.fz[q], r.force.z))
        << "force of contact " << q << " differs: " << b.fx[q] << " vs " << r.force.x;
    ASSERT_TRUE(same_bits(b.qx[q], tq.x) && same_bits(b.qy[q], tq.y) && same_bits(b.qz[q], tq.z)) << q;
    ASSERT_TRUE(same_bits(b.hx[q], h.x) && same_bits(b.hy[q], h.y) && same_bits(b.hz[q], h.z)) << q;
    ASSERT_TRUE(same_bits(b.rci[q], rci) && same_bits(b.rcj[q], rcj)) << q;
    ASSERT_TRUE(same_bits(b.fn[q], r.fn_abs)) << q;
    max_ref = std::max(max_ref, delta / (2.0 * std::min(in.ri[q], in.rj[q])));
    const double ft = norm(r.tangential);
    if (std::fabs(ft - cc.mu_sl * r.fn_abs) <= 1e-12 * ft) ++sliding;
  }
  EXPECT_TRUE(same_bits(max_ov, max_ref));
  // Both branches of the Coulomb limit were exercised.
  EXPECT_GT(sliding, 50u);
  EXPECT_LT(sliding, 950u);
}

ContactConstants constants(double gamma) {
  Material m;
  m.E = 2e8, m.nu = 0.3, m.rho = 7900;
  ContactParams p;
  p.surface_energy = gamma, p.sliding_friction = 0.5, p.rolling_friction = 0.05, p.restitution = 0.6;
  return ContactConstants::make(m, m, p);
}

}  // namespace

TEST(BatchKernel, VectorisedBatchGivesTheBitsOfTheScalarContactLaw) {
  // Whatever instruction set the batch runs in here (see pair_batch_isa()), every output of
  // every contact equals the scalar formula bit for bit: no fused multiply-add, IEEE
  // operations lane by lane.
  SCOPED_TRACE(std::string("batch kernel ISA: ") + pair_batch_isa());
  expect_batch_equals_scalar<false>(constants(0.0));
  expect_batch_equals_scalar<true>(constants(0.5e-3));
}

namespace {

// A falling, colliding, settling cloud: contacts open and close all the time and the
// candidates are filtered many times between list rebuilds.
std::unique_ptr<System> cloud(int threads, double candidate_margin, size_t n, int steps, double height,
                              double speed) {
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {0.3e-3, 0.5, 0.05, 0.5};
  cfg.threads = threads;
  cfg.candidate_margin = candidate_margin;
  cfg.gravity = 2000.0;
  cfg.domain.periodic = {true, true, false};
  const double L = n > 1000 ? 300e-6 : 150e-6;
  cfg.domain.hi = {L, L, 0};
  auto sys = std::make_unique<System>(cfg);
  Rng rng = Rng::for_scene(11);
  std::vector<double> radii(n);
  for (auto& r : radii) r = rng.uniform(5e-6, 10e-6);
  PlacementRegion reg;
  reg.hi = {L, L, height};
  reg.periodic = {true, true, false};
  const auto pos = place_without_overlap(radii, reg, rng);
  for (size_t i = 0; i < radii.size(); ++i)
    sys->add_particle(radii[i], pos[i], {rng.uniform(-speed, speed), rng.uniform(-speed, speed), rng.uniform(-speed, 0.0)});
  BoxWall plate;
  plate.lo = {-1, -1, -1e-3};
  plate.hi = {1, 1, 0};
  sys->add_wall(plate);
  sys->set_dt(0.1 * sys->rayleigh_dt());
  sys->initialize();
  sys->run(steps);
  return sys;
}

bool bitwise_equal(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

}  // namespace

TEST(BatchKernel, CandidatesMissNoContact) {
  // With the candidate margin at the whole skin every list entry is scanned; with the
  // default quarter skin only the candidates are. If a filter ever dropped a pair that then
  // touched, that contact's force would be missing and the states would part.
  auto full = cloud(1, 1.0, 400, 6000, 150e-6, 1.0);
  auto cand = cloud(1, 0.25, 400, 6000, 150e-6, 1.0);
  ASSERT_EQ(full->status(), RunOutcome::Ok) << full->reason();
  ASSERT_EQ(cand->status(), RunOutcome::Ok) << cand->reason();
  EXPECT_GT(cand->contact_counts().pair_contacts, 100u);
  EXPECT_GT(cand->candidate_filters(), 2 * cand->rebuilds()) << "the filter between rebuilds was not exercised";
  EXPECT_LT(cand->candidate_pairs(), cand->neighbour_entries());
  const auto &p = full->particles(), &q = cand->particles();
  EXPECT_TRUE(bitwise_equal(p.x, q.x));
  EXPECT_TRUE(bitwise_equal(p.z, q.z));
  EXPECT_TRUE(bitwise_equal(p.vy, q.vy));
  EXPECT_TRUE(bitwise_equal(p.wx, q.wx));
}

TEST(BatchKernel, CandidateMarginOutsideRangeIsRefused) {
  SystemConfig cfg;
  cfg.candidate_margin = 1.5;
  System sys(cfg);
  sys.add_particle(5e-6, {0, 0, 10e-6});
  sys.set_dt(1e-9);
  try {
    sys.initialize();
    FAIL() << "a margin of 1.5 skins was accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("candidate_margin"), std::string::npos) << e.what();
  }
}

TEST(BatchKernel, TwoThreadsLoseNoContribution) {
  // Above the parallel threshold, two threads split the rows (direct rows and buffered
  // rows). They sum in another order than one thread, so the states differ by rounding
  // only; a lost or doubled contribution would move particles by far more (a contact force
  // of ~1e-6 N on ~1e-11 kg over 300 steps of ~1e-9 s is ~1e-8 m).
  const int steps = 1500;
  auto one = cloud(1, 0.25, 2500, steps, 150e-6, 1.0);
  auto two = cloud(2, 0.25, 2500, steps, 150e-6, 1.0);
  auto two_again = cloud(2, 0.25, 2500, steps, 150e-6, 1.0);
  ASSERT_EQ(one->status(), RunOutcome::Ok) << one->reason();
  ASSERT_EQ(two->status(), RunOutcome::Ok) << two->reason();
  EXPECT_GT(two->contact_counts().pair_contacts, 150u);
  const auto &p = one->particles(), &q = two->particles();
  double dx = 0, dv = 0, vmax = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    dx = std::max({dx, std::fabs(p.x[i] - q.x[i]), std::fabs(p.y[i] - q.y[i]), std::fabs(p.z[i] - q.z[i])});
    dv = std::max({dv, std::fabs(p.vx[i] - q.vx[i]), std::fabs(p.vz[i] - q.vz[i])});
    vmax = std::max(vmax, std::fabs(p.vz[i]));
  }
  std::printf("1 vs 2 threads after %d steps, %zu contacts: max |dx| %.3g m, max |dv| %.3g m/s\n", steps,
              two->contact_counts().pair_contacts, dx, dv);
  EXPECT_LT(dx, 1e-14) << "positions of 1 and 2 threads differ by " << dx << " m";
  EXPECT_LT(dv, 1e-9 * vmax) << "velocities differ by " << dv << " m/s";
  // And two threads are deterministic.
  EXPECT_TRUE(bitwise_equal(two->particles().x, two_again->particles().x));
  EXPECT_TRUE(bitwise_equal(two->particles().vz, two_again->particles().vz));
}
