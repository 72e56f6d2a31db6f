// Sobol indices S1 and ST from a Saltelli design, with bootstrap CIs.
#include "orchestrator/sensitivity/analyze_sobol.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/util/statistics.hpp"

namespace ss::sa {

namespace {

struct Indices {
  std::vector<double> s1, st;
};

// Estimators over the base samples listed in `idx` (all of them, or a bootstrap resample).
Indices estimate(const doe::SaltelliLayout& L, const std::vector<double>& y,
                 const std::vector<std::size_t>& idx) {
  const double n = static_cast<double>(idx.size());
  double sum = 0.0, sum2 = 0.0;
  for (std::size_t j : idx) {
    const double a = y[L.row_a(j)], b = y[L.row_b(j)];
    sum += a + b;
    sum2 += a * a + b * b;
  }
  const double m = sum / (2.0 * n);
  const double var = sum2 / (2.0 * n) - m * m;
  Indices out{std::vector<double>(L.d), std::vector<double>(L.d)};
  for (std::size_t i = 0; i < L.d; ++i) {
    double s1 = 0.0, st = 0.0;
    for (std::size_t j : idx) {
      const double a = y[L.row_a(j)], b = y[L.row_b(j)], ab = y[L.row_ab(i, j)];
      s1 += b * (ab - a);
      st += (a - ab) * (a - ab);
    }
    out.s1[i] = s1 / n / var;
    out.st[i] = 0.5 * st / n / var;
  }
  return out;
}

}  // namespace

SobolResult analyze_sobol(const doe::Problem& problem, const doe::SaltelliLayout& layout,
                          const std::vector<double>& y_in, std::uint64_t seed, std::size_t n_boot,
                          double conf_level) {
  if (layout.d != problem.dim())
    throw std::invalid_argument("sobol: layout has " + std::to_string(layout.d) +
                                " factors, problem has " + std::to_string(problem.dim()));
  if (layout.n < 2) throw std::invalid_argument("sobol: needs n >= 2 base samples");
  if (y_in.size() != layout.rows())
    throw std::invalid_argument(
        "sobol: y has " + std::to_string(y_in.size()) +
        " values, the design has N (D+2) = " + std::to_string(layout.rows()));
  double mean = 0.0;
  for (std::size_t k = 0; k < y_in.size(); ++k) {
    if (!std::isfinite(y_in[k]))
      throw std::invalid_argument("sobol: y[" + std::to_string(k) + "] is not finite");
    mean += y_in[k];
  }
  mean /= static_cast<double>(y_in.size());
  if (n_boot < 2) throw std::invalid_argument("sobol: n_boot must be >= 2");
  const double z = two_sided_z(conf_level);

  std::vector<double> y(y_in.size());
  double spread = 0.0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    y[k] = y_in[k] - mean;
    spread = std::max(spread, std::abs(y[k]));
  }
  if (spread == 0.0)
    throw std::invalid_argument("sobol: y is constant, the indices are undefined (V = 0)");

  std::vector<std::size_t> all(layout.n);
  for (std::size_t j = 0; j < layout.n; ++j) all[j] = j;
  const Indices point = estimate(layout, y, all);

  std::vector<std::vector<double>> boot_s1(layout.d, std::vector<double>(n_boot));
  auto boot_st = boot_s1;
  Rng rng = Rng::for_design(seed);
  std::vector<std::size_t> idx(layout.n);
  for (std::size_t b = 0; b < n_boot; ++b) {
    for (auto& j : idx) j = static_cast<std::size_t>(rng.below(layout.n));
    const Indices e = estimate(layout, y, idx);
    for (std::size_t i = 0; i < layout.d; ++i) {
      boot_s1[i][b] = e.s1[i];
      boot_st[i][b] = e.st[i];
    }
  }

  SobolResult res;
  res.names = problem.names();
  res.S1 = point.s1;
  res.ST = point.st;
  for (std::size_t i = 0; i < layout.d; ++i) {
    res.S1_conf.push_back(z * sample_stdev(boot_s1[i]));
    res.ST_conf.push_back(z * sample_stdev(boot_st[i]));
  }
  return res;
}

nlohmann::json SobolResult::to_json() const {
  return {{"names", names}, {"S1", S1}, {"S1_conf", S1_conf}, {"ST", ST}, {"ST_conf", ST_conf}};
}

}  // namespace ss::sa
