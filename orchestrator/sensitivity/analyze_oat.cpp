// One-at-a-time effects per factor against the replicate noise.
#include "orchestrator/sensitivity/analyze_oat.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "engine/util/statistics.hpp"

namespace ss::sa {

OatResult analyze_oat(const doe::Problem& problem, const doe::OatDesign& design,
                      const std::vector<std::vector<double>>& y, double noise_std) {
  const std::size_t d = problem.dim();
  if (design.points.empty() || design.varied.size() != design.points.size() ||
      design.varied[0] != doe::OatDesign::kReference)
    throw std::invalid_argument("oat: design must start with its reference row");
  if (y.size() != design.points.size())
    throw std::invalid_argument("oat: y has " + std::to_string(y.size()) +
                                " rows, the design has " + std::to_string(design.points.size()));
  for (std::size_t k = 0; k < y.size(); ++k) {
    if (y[k].empty())
      throw std::invalid_argument("oat: y[" + std::to_string(k) + "] needs at least 1 value");
    for (double v : y[k])
      if (!std::isfinite(v))
        throw std::invalid_argument("oat: y[" + std::to_string(k) + "] holds a non-finite value");
  }
  if (!std::isfinite(noise_std) || noise_std < 0.0)
    throw std::invalid_argument("oat: noise_std must be finite and >= 0, got " +
                                std::to_string(noise_std));

  OatResult res;
  res.noise_std = noise_std;
  for (std::size_t i = 0; i < d; ++i) {
    std::vector<std::size_t> rows{0};
    for (std::size_t k = 1; k < design.varied.size(); ++k)
      if (design.varied[k] == static_cast<int>(i)) rows.push_back(k);
    std::sort(rows.begin(), rows.end(), [&](std::size_t a, std::size_t b) {
      return design.points[a][i] < design.points[b][i];
    });
    OatFactorEffect e;
    e.name = problem.factors[i].name;
    for (std::size_t k : rows) {
      e.levels.push_back(design.points[k][i]);
      e.mean.push_back(mean(y[k]));
      e.stdev.push_back(sample_stdev(y[k]));
      e.n.push_back(y[k].size());
    }
    const auto [lo, hi] = std::minmax_element(e.mean.begin(), e.mean.end());
    e.effect = *hi - *lo;
    e.within_noise = e.effect <= 2.0 * noise_std;
    res.factors.push_back(std::move(e));
  }
  return res;
}

OatResult analyze_oat(const doe::Problem& problem, const doe::OatDesign& design,
                      const std::vector<std::vector<double>>& y) {
  if (y.empty() || y[0].size() < 2)
    throw std::invalid_argument(
        "oat: noise_std from the reference needs at least 2 replicates in y[0]");
  for (double v : y[0])
    if (!std::isfinite(v)) throw std::invalid_argument("oat: y[0] holds a non-finite value");
  return analyze_oat(problem, design, y, sample_stdev(y[0]));
}

nlohmann::json OatResult::to_json() const {
  nlohmann::json fs = nlohmann::json::array();
  for (const auto& f : factors)
    fs.push_back({{"name", f.name},
                  {"levels", f.levels},
                  {"mean", f.mean},
                  {"std", f.stdev},
                  {"n", f.n},
                  {"effect", f.effect},
                  {"within_noise", f.within_noise}});
  return {{"noise_std", noise_std}, {"noise_threshold", 2.0 * noise_std}, {"factors", fs}};
}

}  // namespace ss::sa
