// Main effects of a full factorial design.
#include "orchestrator/sensitivity/analyze_factorial.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace ss::sa {

FactorialResult analyze_factorial(const doe::Problem& problem, const doe::Points& points,
                                  const std::vector<double>& y, double noise_std) {
  if (points.size() != y.size() || points.empty())
    throw std::invalid_argument("factorial: need one output per design point, got " +
                                std::to_string(y.size()) + " for " +
                                std::to_string(points.size()) + " points");
  if (!std::isfinite(noise_std) || noise_std < 0)
    throw std::invalid_argument("factorial: noise_std must be finite and >= 0");
  const std::size_t d = problem.dim();
  FactorialResult res;
  res.noise_std = noise_std;
  double grand = 0;
  for (double v : y) grand += v;
  grand /= static_cast<double>(y.size());
  res.grand_mean = grand;
  double total_var = 0;
  for (double v : y) total_var += (v - grand) * (v - grand);
  total_var /= static_cast<double>(y.size());
  double main_var = 0;
  for (std::size_t i = 0; i < d; ++i) {
    FactorialEffect e;
    e.name = problem.factors[i].name;
    e.levels = problem.factors[i].levels;
    std::sort(e.levels.begin(), e.levels.end());
    e.levels.erase(std::unique(e.levels.begin(), e.levels.end()), e.levels.end());
    const std::size_t L = e.levels.size();
    std::vector<double> sum(L, 0.0);
    e.n.assign(L, 0);
    for (std::size_t k = 0; k < points.size(); ++k) {
      if (points[k].size() != d)
        throw std::invalid_argument("factorial: point " + std::to_string(k) + " has " +
                                    std::to_string(points[k].size()) + " coordinates, not " +
                                    std::to_string(d));
      const auto it = std::find(e.levels.begin(), e.levels.end(), points[k][i]);
      if (it == e.levels.end())
        throw std::invalid_argument("factorial: point " + std::to_string(k) + ": " + e.name +
                                    " is not one of its levels");
      const auto l = static_cast<std::size_t>(it - e.levels.begin());
      sum[l] += y[k];
      ++e.n[l];
    }
    std::size_t n_min = points.size();
    double lo = INFINITY, hi = -INFINITY, var_i = 0;
    for (std::size_t l = 0; l < L; ++l) {
      if (e.n[l] == 0)
        throw std::invalid_argument("factorial: " + e.name + " level " + std::to_string(l) +
                                    " has no point (not a full factorial)");
      const double m = sum[l] / static_cast<double>(e.n[l]);
      e.mean.push_back(m);
      e.main_effect.push_back(m - grand);
      lo = std::min(lo, m), hi = std::max(hi, m);
      n_min = std::min(n_min, e.n[l]);
      var_i += static_cast<double>(e.n[l]) * (m - grand) * (m - grand);
    }
    main_var += var_i / static_cast<double>(points.size());
    e.effect = hi - lo;
    e.effect_noise_std = noise_std * std::sqrt(2.0 / static_cast<double>(n_min));
    e.within_noise = e.effect <= 2.0 * e.effect_noise_std;
    res.factors.push_back(std::move(e));
  }
  res.interaction_share = total_var > 0 ? std::max(0.0, 1.0 - main_var / total_var) : 0.0;
  return res;
}

nlohmann::json FactorialResult::to_json() const {
  nlohmann::json fs = nlohmann::json::object();
  for (const auto& f : factors)
    fs[f.name] = {{"levels", f.levels},           {"mean", f.mean},
                  {"n", f.n},                     {"main_effect", f.main_effect},
                  {"effect", f.effect},           {"effect_noise_std", f.effect_noise_std},
                  {"within_noise", f.within_noise}};
  return {{"grand_mean", grand_mean},
          {"noise_std", noise_std},
          {"interaction_share", interaction_share},
          {"factors", fs}};
}

}  // namespace ss::sa
