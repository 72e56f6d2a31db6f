// Mean, sample standard deviation and the two-sided normal quantile.
#include "engine/util/statistics.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ss {

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double sample_stdev(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = mean(v);
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

double two_sided_z(double conf_level) {
  if (!(conf_level > 0.0 && conf_level < 1.0))
    throw std::invalid_argument("conf_level must be in (0, 1), got " + std::to_string(conf_level));
  // Bisection on P(|Z| > z) = erfc(z / sqrt 2): monotone, and exact to double precision.
  double lo = 0.0, hi = 40.0;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (std::erfc(mid / std::sqrt(2.0)) > 1.0 - conf_level)
      lo = mid;
    else
      hi = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace ss
