// Morris elementary effects: mu, mu*, sigma and a bootstrap CI of mu*.
#include "orchestrator/sensitivity/analyze_morris.hpp"

#include <cmath>
#include <stdexcept>

#include "engine/util/statistics.hpp"

namespace ss::sa {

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
  Rng rng = Rng::for_design(seed);
  std::vector<double> boot(n_boot);
  for (std::size_t i = 0; i < d; ++i) {
    std::vector<double> abs_ee(r);
    for (std::size_t t = 0; t < r; ++t) abs_ee[t] = std::abs(ee[i][t]);
    res.mu.push_back(mean(ee[i]));
    res.mu_star.push_back(mean(abs_ee));
    res.sigma.push_back(sample_stdev(ee[i]));
    for (auto& b : boot) {
      double s = 0.0;
      for (std::size_t t = 0; t < r; ++t) s += abs_ee[rng.below(r)];
      b = s / static_cast<double>(r);
    }
    res.mu_star_conf.push_back(z * sample_stdev(boot));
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
