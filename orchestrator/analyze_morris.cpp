#include "orchestrator/analyze_morris.hpp"

#include <cmath>
#include <stdexcept>

namespace ss::sa {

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

namespace {

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double stdev(const std::vector<double>& v) {  // divisor n - 1
  const double m = mean(v);
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

}  // namespace

MorrisResult analyze_morris(const doe::Problem& problem, const doe::MorrisDesign& design,
                            const std::vector<double>& y, std::uint64_t seed, std::size_t n_boot,
                            double conf_level) {
  const std::size_t d = problem.dim();
  const std::size_t r = design.trajectories;
  if (design.unit.size() != r * (d + 1) || design.moved.size() != r)
    throw std::invalid_argument("morris: design does not match the problem's " + std::to_string(d) +
                                " factors");
  if (r < 2) throw std::invalid_argument("morris: needs r >= 2 trajectories for sigma, got 1");
  if (y.size() != design.unit.size())
    throw std::invalid_argument("morris: y has " + std::to_string(y.size()) +
                                " values, design has " + std::to_string(design.unit.size()) +
                                " rows");
  for (std::size_t k = 0; k < y.size(); ++k)
    if (!std::isfinite(y[k]))
      throw std::invalid_argument("morris: y[" + std::to_string(k) + "] is not finite");
  if (n_boot < 2) throw std::invalid_argument("morris: n_boot must be >= 2");
  const double z = two_sided_z(conf_level);

  // ee[i][t]: elementary effect of factor i on trajectory t.
  std::vector<std::vector<double>> ee(d, std::vector<double>(r));
  for (std::size_t t = 0; t < r; ++t) {
    const std::size_t base = t * (d + 1);
    for (std::size_t k = 0; k < d; ++k) {
      const double step = design.up[t][k] ? design.delta : -design.delta;
      ee[design.moved[t][k]][t] = (y[base + k + 1] - y[base + k]) / step;
    }
  }

  MorrisResult res;
  res.names = problem.names();
  doe::Rng rng(seed);
  std::vector<double> boot(n_boot);
  for (std::size_t i = 0; i < d; ++i) {
    std::vector<double> abs_ee(r);
    for (std::size_t t = 0; t < r; ++t) abs_ee[t] = std::abs(ee[i][t]);
    res.mu.push_back(mean(ee[i]));
    res.mu_star.push_back(mean(abs_ee));
    res.sigma.push_back(stdev(ee[i]));
    for (auto& b : boot) {
      double s = 0.0;
      for (std::size_t t = 0; t < r; ++t) s += abs_ee[rng.below(r)];
      b = s / static_cast<double>(r);
    }
    res.mu_star_conf.push_back(z * stdev(boot));
  }
  return res;
}

nlohmann::json MorrisResult::to_json() const {
  return {{"names", names},
          {"mu", mu},
          {"mu_star", mu_star},
          {"mu_star_conf", mu_star_conf},
          {"sigma", sigma}};
}

}  // namespace ss::sa
