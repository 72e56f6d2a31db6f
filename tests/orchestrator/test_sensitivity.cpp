// Analysers against functions with closed-form indices.

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "engine/util/statistics.hpp"
#include "orchestrator/sensitivity/analyze_factorial.hpp"
#include "orchestrator/sensitivity/analyze_morris.hpp"
#include "orchestrator/sensitivity/analyze_regression.hpp"
#include "orchestrator/designs/full_factorial_sampler.hpp"
#include "orchestrator/designs/lhs_sampler.hpp"
#include "orchestrator/sensitivity/analyze_oat.hpp"
#include "orchestrator/sensitivity/analyze_sobol.hpp"
#include "tests/orchestrator/closed_form_functions.hpp"

using namespace ss;

namespace {

constexpr double kPi = std::numbers::pi;

doe::Problem uniform_problem(std::size_t d, double lo, double hi) {
  doe::Problem p;
  for (std::size_t i = 0; i < d; ++i)
    p.factors.push_back({"x" + std::to_string(i + 1), lo, hi, {}, {}});
  return p;
}

template <class F>
std::vector<double> evaluate(const doe::Points& pts, F f) {
  std::vector<double> y;
  for (const auto& x : pts) y.push_back(f(x));
  return y;
}

// |estimate - exact| within 1.5 x the reported 95 % half-width: the bootstrap treats the
// scrambled-Sobol base samples as i.i.d., so the CI is if anything conservative; the 1.5
// leaves room for the 1-in-20 miss when six or more indices are checked at once.
void expect_within_ci(const sa::SobolResult& r, const sa::ExactIndices& exact) {
  for (std::size_t i = 0; i < exact.S1.size(); ++i) {
    EXPECT_NEAR(r.S1[i], exact.S1[i], 1.5 * r.S1_conf[i]) << "S1[" << i << "]";
    EXPECT_NEAR(r.ST[i], exact.ST[i], 1.5 * r.ST_conf[i]) << "ST[" << i << "]";
    EXPECT_LT(r.S1_conf[i], 0.1);
    EXPECT_LT(r.ST_conf[i], 0.1);
    EXPECT_GT(r.S1_conf[i], 0.0);
    EXPECT_GT(r.ST_conf[i], 0.0);
  }
}

}  // namespace

TEST(SaTestFunctions, IshigamiClosedFormMatchesPublishedIndices) {
  const auto e = sa::ishigami_indices();
  const std::vector<double> s1{0.3139, 0.4424, 0.0}, st{0.5576, 0.4424, 0.2437};
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(e.S1[i], s1[i], 6e-5);
    EXPECT_NEAR(e.ST[i], st[i], 6e-5);
  }
  EXPECT_NEAR(sa::ishigami({kPi / 2, kPi / 2, 1.0}), 1.0 + 7.0 + 0.1, 1e-12);
}

TEST(SaTestFunctions, GFunctionClosedFormMatchesQuadrature) {
  // V_i = int_0^1 g_i(x)^2 dx - 1, by the midpoint rule (exact here up to O(h^2) at the kink).
  const std::vector<double> a{0, 1, 4.5, 9, 99, 99};
  const auto e = sa::sobol_g_indices(a);
  std::vector<double> vi;
  double prod = 1.0;
  const int m = 200000;
  for (double ai : a) {
    double s = 0.0;
    for (int k = 0; k < m; ++k) {
      const double g = (std::abs(4.0 * (k + 0.5) / m - 2.0) + ai) / (1.0 + ai);
      s += g * g;
    }
    vi.push_back(s / m - 1.0);
    prod *= 1.0 + vi.back();
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_NEAR(e.S1[i], vi[i] / (prod - 1.0), 1e-6);
    EXPECT_NEAR(e.ST[i], vi[i] * prod / (1.0 + vi[i]) / (prod - 1.0), 1e-6);
  }
}

TEST(AnalyzeSobol, IshigamiIndicesWithinConfidenceIntervals) {
  const auto p = uniform_problem(3, -kPi, kPi);
  const auto d = doe::saltelli(p, 4096, 2024);
  const auto y = evaluate(d.points, [](const auto& x) { return sa::ishigami(x); });
  const auto r = sa::analyze_sobol(p, d.layout, y, 7);
  expect_within_ci(r, sa::ishigami_indices());
}

TEST(AnalyzeSobol, IshigamiAtN1024) {
  const auto p = uniform_problem(3, -kPi, kPi);
  const auto d = doe::saltelli(p, 1024, 99);
  const auto y = evaluate(d.points, [](const auto& x) { return sa::ishigami(x); });
  expect_within_ci(sa::analyze_sobol(p, d.layout, y, 3), sa::ishigami_indices());
}

TEST(AnalyzeSobol, GFunctionIndicesWithinConfidenceIntervals) {
  const std::vector<double> a{0, 1, 4.5, 9, 99, 99};
  const auto p = uniform_problem(a.size(), 0.0, 1.0);
  const auto d = doe::saltelli(p, 4096, 31);
  const auto y = evaluate(d.points, [&](const auto& x) { return sa::sobol_g(x, a); });
  expect_within_ci(sa::analyze_sobol(p, d.layout, y, 5), sa::sobol_g_indices(a));
}

TEST(AnalyzeSobol, LinearFunctionIndicesAreVarianceShares) {
  doe::Problem p;
  p.factors = {{"a", 0, 1, {}, {}}, {"b", -2, 2, {}, {}}, {"c", 10, 13, {}, {}}};
  const std::vector<double> c{3.0, -1.0, 0.5};
  const auto d = doe::saltelli(p, 2048, 17);
  const auto y = evaluate(d.points, [&](const auto& x) { return sa::linear(x, c, 100.0); });
  const auto r = sa::analyze_sobol(p, d.layout, y, 1);
  expect_within_ci(r, sa::linear_indices(c, {0, -2, 10}, {1, 2, 13}));
}

TEST(AnalyzeSobol, SeedsAndJson) {
  const auto p = uniform_problem(3, -kPi, kPi);
  const auto d = doe::saltelli(p, 256, 1);
  const auto y = evaluate(d.points, [](const auto& x) { return sa::ishigami(x); });
  const auto r1 = sa::analyze_sobol(p, d.layout, y, 1), r2 = sa::analyze_sobol(p, d.layout, y, 1);
  const auto r3 = sa::analyze_sobol(p, d.layout, y, 2);
  EXPECT_EQ(r1.S1_conf, r2.S1_conf);
  EXPECT_NE(r1.S1_conf, r3.S1_conf);
  EXPECT_EQ(r1.S1, r3.S1);  // the point estimate does not depend on the bootstrap seed
  const auto j = r1.to_json();
  for (const char* k : {"S1", "S1_conf", "ST", "ST_conf"}) ASSERT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["S1"].size(), 3u);
  EXPECT_THROW(sa::analyze_sobol(p, d.layout, std::vector<double>(y.size() - 1), 1),
               std::invalid_argument);
  EXPECT_THROW(sa::analyze_sobol(p, d.layout, std::vector<double>(y.size(), 2.0), 1),
               std::invalid_argument);
}

TEST(AnalyzeMorris, LinearFunctionHasZeroSigmaAndMuStarCoefTimesRange) {
  doe::Problem p;
  p.factors = {
      {"a", 0, 1, {}, {}}, {"b", -2, 2, {}, {}}, {"c", 10, 13, {}, {}}, {"d", 0, 0.5, {}, {}}};
  const std::vector<double> c{3.0, -1.0, 0.5, 0.0};
  const auto d = doe::morris(p, 20, 4, 42);
  const auto y = evaluate(d.points, [&](const auto& x) { return sa::linear(x, c, 1.0); });
  const auto r = sa::analyze_morris(p, d, y, 8);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double range = p.factors[i].hi - p.factors[i].lo;
    EXPECT_NEAR(r.sigma[i], 0.0, 1e-12);
    EXPECT_NEAR(r.mu[i], c[i] * range, 1e-12);
    EXPECT_NEAR(r.mu_star[i], std::abs(c[i]) * range, 1e-12);
    EXPECT_NEAR(r.mu_star_conf[i], 0.0, 1e-12);
  }
  const auto j = r.to_json();
  for (const char* k : {"mu", "mu_star", "mu_star_conf", "sigma"}) ASSERT_TRUE(j.contains(k)) << k;
}

TEST(AnalyzeMorris, InteractionGivesSigmaOnlyToInteractingFactors) {
  // f = x1 + 4 x2 x3 + x4 on [0,1]^4: EE_2 = 4 x3 and EE_3 = 4 x2 vary with the other factor's
  // level, EE_1 = EE_4 = 1 everywhere.
  const auto p = uniform_problem(4, 0.0, 1.0);
  const auto d = doe::morris(p, 30, 4, 3);
  const auto y = evaluate(d.points, [](const auto& x) { return x[0] + 4.0 * x[1] * x[2] + x[3]; });
  const auto r = sa::analyze_morris(p, d, y, 4);
  EXPECT_NEAR(r.sigma[0], 0.0, 1e-12);
  EXPECT_NEAR(r.sigma[3], 0.0, 1e-12);
  EXPECT_GT(r.sigma[1], 0.5);
  EXPECT_GT(r.sigma[2], 0.5);
  EXPECT_GT(r.mu_star_conf[1], 0.0);
  // EE_2 = 4 x3 where x3 is on its grid, uniform over the levels: mean 4 * 0.5 = 2.
  EXPECT_NEAR(r.mu_star[1], 2.0, 3.0 * r.mu_star_conf[1]);
}

TEST(AnalyzeMorris, ConfidenceIntervalDependsOnSeedOnly) {
  const auto p = uniform_problem(3, 0.0, 1.0);
  const auto d = doe::morris(p, 10, 6, 1);
  const auto y = evaluate(d.points, [](const auto& x) { return std::sin(6 * x[0]) * x[1] + x[2]; });
  const auto a = sa::analyze_morris(p, d, y, 1), b = sa::analyze_morris(p, d, y, 1);
  const auto c = sa::analyze_morris(p, d, y, 2);
  EXPECT_EQ(a.mu_star_conf, b.mu_star_conf);
  EXPECT_NE(a.mu_star_conf, c.mu_star_conf);
  EXPECT_NEAR(two_sided_z(0.95), 1.959963984540054, 1e-12);
}

TEST(AnalyzeOat, FlagsEffectBelowNoise) {
  doe::Problem p;
  p.factors = {{"strong", 0, 0, {1, 3}, 2.0}, {"weak", 0, 0, {10, 30}, 20.0}};
  const auto d = doe::oat(p);  // rows: ref, strong=1, strong=3, weak=10, weak=30
  // Reference replicates 9, 10, 11: mean 10, sample std 1, so the threshold is 2.
  const std::vector<std::vector<double>> y{{9, 10, 11}, {4}, {16, 18}, {10.5}, {9.0, 10.0}};
  const auto r = sa::analyze_oat(p, d, y);
  EXPECT_DOUBLE_EQ(r.noise_std, 1.0);
  ASSERT_EQ(r.factors.size(), 2u);
  const auto& s = r.factors[0];
  EXPECT_EQ(s.levels, (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(s.mean, (std::vector<double>{4, 10, 17}));
  EXPECT_DOUBLE_EQ(s.effect, 13.0);
  EXPECT_FALSE(s.within_noise);
  const auto& w = r.factors[1];
  EXPECT_EQ(w.levels, (std::vector<double>{10, 20, 30}));
  EXPECT_EQ(w.mean, (std::vector<double>{10.5, 10, 9.5}));
  EXPECT_NEAR(w.stdev[2], std::sqrt(0.5), 1e-12);
  EXPECT_DOUBLE_EQ(w.effect, 1.0);
  EXPECT_TRUE(w.within_noise);
  // With a noise std of 0.4 (threshold 0.8) the same weak effect of 1 is no longer noise.
  EXPECT_FALSE(sa::analyze_oat(p, d, y, 0.4).factors[1].within_noise);
  EXPECT_TRUE(r.to_json()["factors"][1]["within_noise"].get<bool>());
  EXPECT_THROW(sa::analyze_oat(p, d, y, -1.0), std::invalid_argument);
}

namespace {

doe::Problem level_problem(const std::vector<std::vector<double>>& levels) {
  doe::Problem p;
  for (std::size_t i = 0; i < levels.size(); ++i)
    p.factors.push_back({"x" + std::to_string(i + 1), 0, 0, levels[i], {}});
  return p;
}

}  // namespace

TEST(AnalyzeFactorial, AdditiveFunctionMainEffectsAreCoefficientTimesLevelOffset) {
  // y = 3 x1 - 2 x2 + 0.5 x3: the level mean of x1 at l is 3 l + (the others' mean), so the
  // main effect is 3 (l - mean level) and the effect range is |a_i| (max - min level).
  const auto p = level_problem({{0, 1, 2}, {-1, 1}, {0, 10}});
  const auto pts = doe::full_factorial(p);
  ASSERT_EQ(pts.size(), 12u);
  const auto y = evaluate(pts, [](const std::vector<double>& x) {
    return 3 * x[0] - 2 * x[1] + 0.5 * x[2];
  });
  const auto r = sa::analyze_factorial(p, pts, y, 0.0);
  ASSERT_EQ(r.factors.size(), 3u);
  EXPECT_NEAR(r.factors[0].effect, 6.0, 1e-12);
  EXPECT_NEAR(r.factors[1].effect, 4.0, 1e-12);
  EXPECT_NEAR(r.factors[2].effect, 5.0, 1e-12);
  EXPECT_NEAR(r.factors[0].main_effect[0], -3.0, 1e-12);
  EXPECT_NEAR(r.factors[0].main_effect[2], 3.0, 1e-12);
  EXPECT_NEAR(r.factors[1].main_effect[0], 2.0, 1e-12);  // y falls with x2
  EXPECT_EQ(r.factors[0].n, (std::vector<std::size_t>{4, 4, 4}));
  EXPECT_NEAR(r.grand_mean, 3 * 1 - 2 * 0 + 0.5 * 5, 1e-12);
  EXPECT_NEAR(r.interaction_share, 0.0, 1e-12);
  // noise 3: x1's level means average 4 runs, so its effect noise is 3 sqrt(2/4) = 2.12 and
  // the threshold 4.24; x2 and x3 average 6 runs: 3 sqrt(2/6) = 1.73, threshold 3.46.
  const auto noisy = sa::analyze_factorial(p, pts, y, 3.0);
  EXPECT_NEAR(noisy.factors[0].effect_noise_std, 3.0 * std::sqrt(0.5), 1e-12);
  EXPECT_FALSE(noisy.factors[0].within_noise);  // 6 > 4.24
  EXPECT_FALSE(noisy.factors[1].within_noise);  // 4 > 3.46
  EXPECT_FALSE(noisy.factors[2].within_noise);  // 5 > 3.46
  const auto noisier = sa::analyze_factorial(p, pts, y, 4.0);
  EXPECT_FALSE(noisier.factors[0].within_noise);  // 6 > 4 * 2 * 0.707 = 5.66
  EXPECT_TRUE(noisier.factors[1].within_noise);   // 4 < 4 * 2 * 0.577 = 4.62
  EXPECT_FALSE(noisier.factors[2].within_noise);  // 5 > 4.62
}

TEST(AnalyzeFactorial, PureInteractionHasNoMainEffect) {
  // y = x1 x2 on levels symmetric about 0: each level of x1 averages +x1 and -x1.
  const auto p = level_problem({{-1, 1}, {-1, 1}, {0, 1, 2}});
  const auto pts = doe::full_factorial(p);
  const auto y = evaluate(pts, [](const std::vector<double>& x) { return x[0] * x[1]; });
  const auto r = sa::analyze_factorial(p, pts, y, 0.0);
  for (const auto& f : r.factors) EXPECT_NEAR(f.effect, 0.0, 1e-12) << f.name;
  EXPECT_NEAR(r.interaction_share, 1.0, 1e-12);
  // A point off the levels is refused.
  auto bad = pts;
  bad[0][2] = 0.5;
  EXPECT_THROW(sa::analyze_factorial(p, bad, y, 0.0), std::invalid_argument);
}

TEST(AnalyzeRegression, LinearFunctionSrcAreStdRatiosAndR2IsOne) {
  // y = 2 x1 + x2 + 0 x3, x1 ~ U[0,1], x2 ~ U[0,2], x3 ~ U[0,1]: s(2 x1) = s(x2) = 2/sqrt(12),
  // so SRC1 = SRC2 = 1/sqrt(2) in the population, SRC3 = 0, R^2 = 1.
  doe::Problem p;
  p.factors = {{"x1", 0, 1, {}, {}}, {"x2", 0, 2, {}, {}}, {"x3", 0, 1, {}, {}}};
  const auto pts = doe::lhs(p, 500, 3);
  const auto y = evaluate(pts, [](const std::vector<double>& x) { return 2 * x[0] + x[1]; });
  const auto r = sa::analyze_regression(p, pts, y);
  EXPECT_NEAR(r.r2, 1.0, 1e-12);
  // Latin hypercube strata make each marginal nearly exact; the 0.03 covers the sample
  // correlation between columns at n = 500 (about 1/sqrt(500)).
  EXPECT_NEAR(r.src[0], 1 / std::sqrt(2.0), 0.03);
  EXPECT_NEAR(r.src[1], 1 / std::sqrt(2.0), 0.03);
  EXPECT_NEAR(r.src[2], 0.0, 1e-9);  // the fit is exact, so the unused factor gets exactly 0
  // For an exact linear model the squared SRCs plus their cross terms give R^2; with nearly
  // uncorrelated columns the squares alone are close to it.
  EXPECT_NEAR(r.src[0] * r.src[0] + r.src[1] * r.src[1], 1.0, 0.05);
  EXPECT_EQ(r.n, 500u);
}

TEST(AnalyzeRegression, RankCorrelationSeesMonotonicNonlinearEffect) {
  // y = exp(8 x1): monotonic in x1, so Spearman's rho is exactly 1 while the linear fit is
  // imperfect (R^2 < 1); x2 is inert.
  doe::Problem p;
  p.factors = {{"x1", 0, 1, {}, {}}, {"x2", 0, 1, {}, {}}};
  const auto pts = doe::lhs(p, 200, 5);
  const auto y = evaluate(pts, [](const std::vector<double>& x) { return std::exp(8 * x[0]); });
  const auto r = sa::analyze_regression(p, pts, y);
  EXPECT_NEAR(r.spearman[0], 1.0, 1e-12);
  EXPECT_LT(std::abs(r.spearman[1]), 0.2);
  // Population R^2 of x against exp(8 x), x ~ U[0, 1]: 0.563 (by quadrature).
  EXPECT_NEAR(r.r2, 0.563, 0.05);
  // Too few points, or a constant output, are refused.
  EXPECT_THROW(sa::analyze_regression(p, {pts[0], pts[1], pts[2]}, {1, 2, 3}),
               std::invalid_argument);
  EXPECT_THROW(sa::analyze_regression(p, pts, std::vector<double>(pts.size(), 1.0)),
               std::invalid_argument);
}
