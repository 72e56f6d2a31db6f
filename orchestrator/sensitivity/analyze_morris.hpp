#pragma once
// Morris elementary effects. EE = (y(x + e_i delta) - y(x)) / delta with delta in unit-cube
// coordinates, i.e. the output change per whole range of the factor (SALib's convention), so a
// linear f = sum c_i x_i gives EE_i = c_i (hi_i - lo_i) on every trajectory.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "orchestrator/designs/morris_sampler.hpp"
#include "orchestrator/designs/problem.hpp"

namespace ss::sa {

struct MorrisResult {
  std::vector<std::string> names;
  std::vector<double> mu;            // mean of EE
  std::vector<double> mu_star;       // mean of |EE|
  std::vector<double> mu_star_conf;  // half-width of the bootstrap CI of mu_star
  std::vector<double> sigma;         // standard deviation of EE (divisor r - 1)
  nlohmann::json to_json() const;
};

// y[k] is the output of design.points[k]. Needs r >= 2 trajectories. The CI is z * std of
// mu_star over n_boot resamples of the trajectories, z the normal quantile for conf_level.
MorrisResult analyze_morris(const doe::Problem& problem, const doe::MorrisDesign& design,
                            const std::vector<double>& y, std::uint64_t seed,
                            std::size_t n_boot = 1000, double conf_level = 0.95);

}  // namespace ss::sa
