#pragma once
// Particle size distributions: what a powder datasheet gives (volume-based D10/D50/D90 or
// a table of volume fractions) turned into the number-based distribution particles are
// drawn from. Unit-agnostic (the engine passes metres); errors name the field.
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "engine/util/rng.hpp"

namespace ss {

inline constexpr double kZ10 = -1.2815515655446004;  // standard normal 10 % quantile
inline constexpr double kZ90 = 1.2815515655446004;

// ln d ~ Normal(mu, sigma^2); median = exp(mu).
struct LogNormal {
  double mu = 0;
  double sigma = 0;
  double median() const;
};

// Least squares of ln D_q = mu + sigma z_q through the three volume quantiles. Requires
// 0 < d10 < d50 < d90 (fields "D10", "D50", "D90", prefixed by `field_prefix`).
LogNormal fit_volume_lognormal(double d10, double d50, double d90,
                               const std::string& field_prefix = "");

// Hatch-Choate: weighting a log-normal number distribution by d^3 shifts mu by 3 sigma^2.
LogNormal number_from_volume(const LogNormal& volume);
LogNormal volume_from_number(const LogNormal& number);

// One discrete size class of a table: every particle of the class has this diameter.
struct SizeClass {
  double diameter = 0;
  double fraction = 0;  // volume (mass) fraction on input; need not sum to 1
};

// A number-based distribution that can be sampled: either a log-normal truncated to
// [d_min, d_max], or discrete classes.
class SizeDistribution {
 public:
  enum class Kind { kLogNormal, kTable };

  // From volume-based quantiles; d_min = 0 and d_max = inf mean no truncation. Truncation
  // applies to the particles, so the sampled powder's volume quantiles move slightly
  // (report them with volume_quantile()). Fields "D10", "D50", "D90", "d_min", "d_max".
  static SizeDistribution from_volume_quantiles(
      double d10, double d50, double d90, double d_min = 0.0,
      double d_max = std::numeric_limits<double>::infinity(), const std::string& field_prefix = "");

  // From a log-normal in volume directly (fields "sigma", "d_min", "d_max").
  static SizeDistribution from_volume_lognormal(
      const LogNormal& volume, double d_min = 0.0,
      double d_max = std::numeric_limits<double>::infinity(), const std::string& field_prefix = "");

  // From classes (diameter, volume fraction), any order; diameters positive and distinct,
  // fractions >= 0 with a positive sum (fields "classes[i].diameter", "classes[i].fraction").
  static SizeDistribution from_volume_table(const std::vector<SizeClass>& classes,
                                            const std::string& field_prefix = "");

  Kind kind() const { return kind_; }

  double sample(Rng& rng) const;
  std::vector<double> sample(Rng& rng, size_t n) const;

  // Quantiles q in [0, 1] of the (truncated) distribution, counted by number or by volume.
  double number_quantile(double q) const;
  double volume_quantile(double q) const;

  // Mean particle volume pi/6 E[d^3], by number: turns a solid volume into a particle count.
  double mean_particle_volume() const;
  // Support: smallest and largest diameter that can be drawn (d_max may be infinite).
  double min_diameter() const;
  double max_diameter() const;

  // Log-normal only: the untruncated number-based and volume-based parameters.
  const LogNormal& number_lognormal() const { return number_; }
  LogNormal volume_lognormal() const { return volume_from_number(number_); }

  // Table only: classes sorted by diameter with their number fractions (summing to 1), and
  // the normalised volume fractions in the same order.
  const std::vector<SizeClass>& number_classes() const { return number_classes_; }
  const std::vector<SizeClass>& volume_classes() const { return volume_classes_; }

  // One line for logs, diameters printed in um (the engine works in metres).
  std::string describe() const;

 private:
  SizeDistribution() = default;
  double lognormal_quantile(const LogNormal& ln, double q) const;

  Kind kind_ = Kind::kLogNormal;
  LogNormal number_;
  double d_min_ = 0, d_max_ = 0;
  double alpha_ = 0, beta_ = 0;  // truncation bounds in standard-normal units (number-based)
  std::vector<SizeClass> number_classes_, volume_classes_;
  std::vector<double> number_cdf_, volume_cdf_;
};

// The diameter below which a fraction q of the sample's volume lies (volume-weighted
// quantile, d^3 weights, smallest d whose cumulative share reaches q). Field "diameters".
double volume_quantile_of_sample(const std::vector<double>& diameters, double q);

// Standard normal CDF and its inverse, exposed for tests and for other samplers.
double normal_cdf(double x);
double normal_quantile(double p);  // p in (0, 1); -inf / +inf at 0 / 1

}  // namespace ss
