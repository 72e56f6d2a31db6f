#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numbers>

#include "engine/input_error.hpp"
#include "engine/util/rng.hpp"
#include "engine/size_distribution.hpp"

namespace ss {
namespace {

constexpr double um = 1e-6;
const double kSigma_10_18_32 = (std::log(32.0) - std::log(10.0)) / (2 * 1.2815515655446004);

// --- Rng ---------------------------------------------------------------------------------

TEST(Rng, MatchesReferenceXoshiro256StarStar) {
  // Reference: splitmix64(0) state {e220a8397b1dcdaf, 6e789e6aa1b965f4, 06c45d188009454f,
  // f88bb8a8724c81ec} stepped by the published xoshiro256** algorithm (computed in Python).
  Rng r = Rng::for_scene(0);
  EXPECT_EQ(r.next(), 11091344671253066420ULL);
  EXPECT_EQ(r.next(), 13793997310169335082ULL);
  EXPECT_EQ(r.next(), 1900383378846508768ULL);
}

TEST(Rng, UniformAndNormalHaveTheRightMoments) {
  Rng r = Rng::for_scene(123);
  const int n = 400000;
  double su = 0, sn = 0, sn2 = 0, lo = 1, hi = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    lo = std::min(lo, u);
    hi = std::max(hi, u);
    su += u;
    const double z = r.normal();
    sn += z;
    sn2 += z * z;
  }
  EXPECT_GE(lo, 0.0);
  EXPECT_LT(hi, 1.0);
  EXPECT_NEAR(su / n, 0.5, 4 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(sn / n, 0.0, 4 / std::sqrt(n));
  EXPECT_NEAR(sn2 / n, 1.0, 4 * std::sqrt(2.0 / n));
  for (int i = 0; i < 1000; ++i) {
    const double v = r.uniform(-3, 5);
    EXPECT_GE(v, -3);
    EXPECT_LE(v, 5);
    EXPECT_LT(r.below(7), 7u);
  }
}

// --- normal quantile -------------------------------------------------------------------------

TEST(NormalQuantile, MatchesReferenceValuesAndInvertsTheCdf) {
  // References: Python statistics.NormalDist().inv_cdf.
  EXPECT_NEAR(normal_quantile(0.9), 1.2815515655446008, 1e-14);
  EXPECT_NEAR(normal_quantile(0.1), -1.2815515655446008, 1e-14);
  EXPECT_NEAR(normal_quantile(0.975), 1.9599639845400536, 1e-14);
  EXPECT_NEAR(normal_quantile(0.3), -0.5244005127080407, 1e-14);
  EXPECT_NEAR(normal_quantile(1e-10), -6.361340902404056, 1e-12);
  EXPECT_EQ(normal_quantile(0.5), 0.0);
  for (double p : {1e-300, 1e-20, 1e-5, 0.01, 0.02425, 0.2, 0.49, 0.51, 0.9, 0.999})
    EXPECT_NEAR(normal_cdf(normal_quantile(p)) / p, 1.0, 1e-13) << p;
  EXPECT_TRUE(std::isinf(normal_quantile(0.0)));
  EXPECT_TRUE(std::isinf(normal_quantile(1.0)));
}

// --- log-normal fit and Hatch-Choate ----------------------------------------------------------

TEST(LogNormalFit, SymmetricQuantilesGiveTheClosedForm) {
  const LogNormal v = fit_volume_lognormal(10 * um, 18 * um, 32 * um);
  // Symmetric z: sigma = (ln D90 - ln D10) / (2 z90), median = (D10 D50 D90)^(1/3).
  EXPECT_NEAR(v.sigma, kSigma_10_18_32, 1e-15);
  EXPECT_NEAR(v.sigma, 0.46, 0.01);
  EXPECT_NEAR(v.median() / std::cbrt(10.0 * 18 * 32 * um * um * um), 1.0, 1e-14);
  EXPECT_NEAR(v.median(), 18 * um, 0.005 * 18 * um);
}

TEST(LogNormalFit, IsTheLeastSquaresSolution) {
  // The residuals of a least-squares line are orthogonal to 1 and to z.
  const double d[3] = {8 * um, 21 * um, 30 * um};
  const double z[3] = {kZ10, 0, kZ90};
  const LogNormal v = fit_volume_lognormal(d[0], d[1], d[2]);
  double r_sum = 0, rz_sum = 0;
  for (int i = 0; i < 3; ++i) {
    const double r = std::log(d[i]) - (v.mu + v.sigma * z[i]);
    r_sum += r;
    rz_sum += r * z[i];
  }
  EXPECT_NEAR(r_sum, 0, 1e-12);
  EXPECT_NEAR(rz_sum, 0, 1e-12);
  EXPECT_GT(std::abs(std::log(d[1]) - v.mu), 0.01);  // not an exact fit: the test can fail
}

TEST(HatchChoate, NumberMedianIsVolumeMedianTimesExpMinus3SigmaSquared) {
  const LogNormal v{std::log(18 * um), 0.46};
  const LogNormal n = number_from_volume(v);
  EXPECT_EQ(n.sigma, v.sigma);
  EXPECT_NEAR(n.median() / (18 * um * std::exp(-3 * 0.46 * 0.46)), 1.0, 1e-14);
  const LogNormal back = volume_from_number(n);
  EXPECT_NEAR(back.mu, v.mu, 1e-14);
}

TEST(SizeDistribution, NumberSampleWeightedByVolumeRecoversInputQuantiles) {
  const auto dist = SizeDistribution::from_volume_quantiles(10 * um, 18 * um, 32 * um);
  // d^3 weights make the volume D90 of a number sample noisy: its standard error is about
  // 1.4 % at 1e5 particles, 0.43 % at 1e6, so 2 % is a 4.6-sigma bound only with 1e6.
  Rng rng = Rng::for_scene(2024);
  const std::vector<double> d = dist.sample(rng, 1000000);
  EXPECT_NEAR(volume_quantile_of_sample(d, 0.1) / (10 * um), 1.0, 0.02);
  EXPECT_NEAR(volume_quantile_of_sample(d, 0.5) / (18 * um), 1.0, 0.02);
  EXPECT_NEAR(volume_quantile_of_sample(d, 0.9) / (32 * um), 1.0, 0.02);
  // And the sample by number sits where Hatch-Choate puts it, far below the volume median.
  std::vector<double> sorted = d;
  std::nth_element(sorted.begin(), sorted.begin() + 500000, sorted.end());
  const double n_median =
      std::cbrt(10.0 * 18 * 32) * um * std::exp(-3 * kSigma_10_18_32 * kSigma_10_18_32);
  EXPECT_NEAR(sorted[500000] / n_median, 1.0, 0.01);
  EXPECT_NEAR(dist.number_quantile(0.5) / n_median, 1.0, 1e-12);
}

TEST(SizeDistribution, ReportedVolumeQuantilesOfTheUntruncatedFitAreTheFit) {
  const auto dist = SizeDistribution::from_volume_quantiles(10 * um, 18 * um, 32 * um);
  const LogNormal v = fit_volume_lognormal(10 * um, 18 * um, 32 * um);
  EXPECT_NEAR(dist.volume_quantile(0.5) / v.median(), 1.0, 1e-12);
  EXPECT_NEAR(dist.volume_quantile(0.9) / std::exp(v.mu + v.sigma * kZ90), 1.0, 1e-12);
  EXPECT_NEAR(dist.volume_quantile(0.1) / std::exp(v.mu + v.sigma * kZ10), 1.0, 1e-12);
  EXPECT_NE(dist.describe().find("by volume 10 / 17.9 / 32.1 um"), std::string::npos)
      << dist.describe();
}

TEST(SizeDistribution, TruncatedSamplesStayInsideTheBoundsAndMatchTheReport) {
  const double d_min = 5 * um, d_max = 40 * um;
  const auto dist =
      SizeDistribution::from_volume_quantiles(10 * um, 18 * um, 32 * um, d_min, d_max);
  Rng rng = Rng::for_scene(5);
  const std::vector<double> d = dist.sample(rng, 100000);
  const auto [lo, hi] = std::minmax_element(d.begin(), d.end());
  EXPECT_GE(*lo, d_min);
  EXPECT_LE(*hi, d_max);
  EXPECT_LT(*lo, 5.05 * um);  // the lower bound cuts a populated part of the distribution
  EXPECT_GT(*hi, 39 * um);
  EXPECT_EQ(dist.number_quantile(0), d_min);
  EXPECT_EQ(dist.number_quantile(1), d_max);
  EXPECT_EQ(dist.min_diameter(), d_min);
  EXPECT_EQ(dist.max_diameter(), d_max);
  for (double q : {0.1, 0.5, 0.9})
    EXPECT_NEAR(volume_quantile_of_sample(d, q) / dist.volume_quantile(q), 1.0, 0.02) << q;
  // Cutting the coarse tail at 40 um lowers the powder's D90 below the fit's 32.1 um.
  EXPECT_LT(dist.volume_quantile(0.9), 31 * um);
  // Mean particle volume, the closed-form truncated moment, against the sample mean.
  double s = 0, s2 = 0;
  for (double x : d) {
    const double v = std::numbers::pi / 6 * x * x * x;
    s += v;
    s2 += v * v;
  }
  const double mean = s / d.size(), se = std::sqrt((s2 / d.size() - mean * mean) / d.size());
  EXPECT_NEAR(dist.mean_particle_volume(), mean, 3 * se);
}

TEST(SizeDistribution, TruncationFarInTheUpperTailSamplesExactly) {
  // By number the median is about 9.7 um; [40, 45] um lies beyond 3 sigma in the upper tail,
  // where a CDF near 1 would lose all precision.
  const auto dist =
      SizeDistribution::from_volume_quantiles(10 * um, 18 * um, 32 * um, 40 * um, 45 * um);
  Rng rng = Rng::for_scene(11);
  const std::vector<double> d = dist.sample(rng, 20000);
  size_t below_median = 0;
  const double median = dist.number_quantile(0.5);
  for (double x : d) {
    ASSERT_GE(x, 40 * um);
    ASSERT_LE(x, 45 * um);
    below_median += x < median;
  }
  EXPECT_GT(median, 40 * um);
  EXPECT_LT(median, 42.5 * um);  // density falls across the interval
  EXPECT_NEAR(static_cast<double>(below_median) / d.size(), 0.5, 3 * std::sqrt(0.25 / d.size()));
}

TEST(SizeDistribution, SameSeedSameSampleOtherSeedOtherSample) {
  const auto dist = SizeDistribution::from_volume_quantiles(10 * um, 18 * um, 32 * um, 0, 60 * um);
  Rng a = Rng::for_scene(99), b = Rng::for_scene(99), c = Rng::for_scene(100);
  const auto sa = dist.sample(a, 1000), sb = dist.sample(b, 1000), sc = dist.sample(c, 1000);
  EXPECT_EQ(sa, sb);
  EXPECT_NE(sa, sc);
}

// --- tables ---------------------------------------------------------------------------------

TEST(SizeDistribution, TableConvertsVolumeToNumberFractions) {
  // Given out of order; number share ~ volume share / d^3:
  // 0.2/10^3 : 0.5/20^3 : 0.3/40^3 = 2e-4 : 6.25e-5 : 4.6875e-6.
  const auto dist = SizeDistribution::from_volume_table(
      {{40 * um, 0.3}, {10 * um, 0.2}, {20 * um, 0.5}, {80 * um, 0.0}});
  const double total = 2e-4 + 6.25e-5 + 4.6875e-6;
  const std::map<double, double> expected = {{10 * um, 2e-4 / total},
                                             {20 * um, 6.25e-5 / total},
                                             {40 * um, 4.6875e-6 / total},
                                             {80 * um, 0}};
  ASSERT_EQ(dist.number_classes().size(), 4u);
  for (const auto& c : dist.number_classes())
    EXPECT_NEAR(c.fraction, expected.at(c.diameter), 1e-14);
  EXPECT_EQ(dist.volume_quantile(0.1), 10 * um);  // cumulative volume 0.2, 0.7, 1.0
  EXPECT_EQ(dist.volume_quantile(0.5), 20 * um);
  EXPECT_EQ(dist.volume_quantile(0.9), 40 * um);
  EXPECT_EQ(dist.number_quantile(0.5), 10 * um);  // 75 % of particles are the fines
  EXPECT_EQ(dist.max_diameter(), 40 * um);        // the empty 80 um class is never drawn

  Rng rng = Rng::for_scene(3);
  const size_t n = 200000;
  std::map<double, size_t> counts;
  for (size_t i = 0; i < n; ++i) ++counts[dist.sample(rng)];
  EXPECT_EQ(counts.count(80 * um), 0u);
  for (const auto& [d, p] : expected) {
    const double se = std::sqrt(p * (1 - p) / n);
    EXPECT_NEAR(static_cast<double>(counts[d]) / n, p, 3 * se + 1e-12) << d;
  }
}

// --- sample quantiles -----------------------------------------------------------------------

TEST(VolumeQuantileOfSample, WeightsByDiameterCubed) {
  // Volumes 1 and 8: the small sphere holds 1/9 of the volume.
  const std::vector<double> d = {2.0, 1.0};
  EXPECT_EQ(volume_quantile_of_sample(d, 0.1), 1.0);
  EXPECT_EQ(volume_quantile_of_sample(d, 0.12), 2.0);
  EXPECT_EQ(volume_quantile_of_sample(d, 1.0), 2.0);
  EXPECT_THROW(volume_quantile_of_sample({}, 0.5), InputError);
  EXPECT_THROW(volume_quantile_of_sample({1.0, -1.0}, 0.5), InputError);
  EXPECT_THROW(volume_quantile_of_sample({1.0}, 1.5), InputError);
}

// --- bad input ------------------------------------------------------------------------------

void expect_refused(const std::function<void()>& f, const std::string& field,
                    const std::string& part) {
  try {
    f();
    ADD_FAILURE() << "accepted; expected a refusal of " << field;
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
  }
}

TEST(SizeDistribution, RefusesBadInputNamingTheField) {
  using SD = SizeDistribution;
  constexpr double inf = std::numeric_limits<double>::infinity();
  expect_refused([] { fit_volume_lognormal(20e-6, 18e-6, 32e-6); }, "D50", "greater than D10");
  expect_refused([] { fit_volume_lognormal(10e-6, 18e-6, 18e-6); }, "D90", "greater than D50");
  expect_refused([] { fit_volume_lognormal(-1e-6, 18e-6, 32e-6); }, "D10", "positive");
  expect_refused([] { fit_volume_lognormal(10e-6, NAN, 32e-6); }, "D50", "positive");
  expect_refused([] { fit_volume_lognormal(10e-6, 18e-6, inf); }, "D90", "positive");
  expect_refused([] { SD::from_volume_quantiles(10e-6, 5e-6, 32e-6, 0, inf, "powder"); },
                 "powder.D50", "greater than D10");
  expect_refused([] { SD::from_volume_quantiles(10e-6, 18e-6, 32e-6, 50e-6, 40e-6); }, "d_max",
                 "greater than d_min");
  expect_refused([] { SD::from_volume_quantiles(10e-6, 18e-6, 32e-6, -1e-6, 40e-6); }, "d_min",
                 ">= 0");
  expect_refused([] { SD::from_volume_quantiles(10e-6, 18e-6, 32e-6, 0, NAN); }, "d_max",
                 "greater than d_min");
  expect_refused([] { SD::from_volume_quantiles(10e-6, 18e-6, 32e-6, 1e-2, 2e-2); }, "d_min",
                 "keeps almost none");
  expect_refused([] { SD::from_volume_lognormal({std::log(18e-6), 0.0}); }, "sigma", "positive");
  expect_refused([] { SD::from_volume_table({}); }, "classes", "at least one");
  expect_refused(
      [] {
        SD::from_volume_table({{10e-6, 0.5}, {20e-6, -0.1}});
      },
      "classes[1].fraction", ">= 0");
  expect_refused(
      [] {
        SD::from_volume_table({{10e-6, 0.0}, {20e-6, 0.0}});
      },
      "classes", "sum to a positive");
  expect_refused(
      [] {
        SD::from_volume_table({{0.0, 1.0}}, "powder");
      },
      "powder.classes[0].diameter", "positive");
  expect_refused(
      [] {
        SD::from_volume_table({{10e-6, 0.5}, {20e-6, 0.2}, {10e-6, 0.3}});
      },
      "classes[2].diameter", "repeats the diameter of classes[0]");
  const auto ok = SD::from_volume_quantiles(10e-6, 18e-6, 32e-6);
  expect_refused([&] { ok.volume_quantile(1.5); }, "q", "[0, 1]");
}

}  // namespace
}  // namespace ss
