#pragma once
// First-order and total Sobol indices from a Saltelli design (designs/sobol_sampler.hpp):
//   S1_i = mean(f_B (f_ABi - f_A)) / V          (Saltelli et al. 2010)
//   ST_i = mean((f_A - f_ABi)^2) / (2 V)        (Jansen 1999)
// V the variance of f over A and B together; y is centred first, which leaves both estimators
// unbiased and lowers their variance.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "orchestrator/designs/sobol_sampler.hpp"
#include "orchestrator/designs/problem.hpp"

namespace ss::sa {

struct SobolResult {
  std::vector<std::string> names;
  std::vector<double> S1, S1_conf;  // conf: half-width of the bootstrap CI
  std::vector<double> ST, ST_conf;
  nlohmann::json to_json() const;
};

// y[k] is the output of design row k. The CIs are z * std over n_boot resamples of the N base
// samples (each resample recomputes V), z the normal quantile for conf_level.
SobolResult analyze_sobol(const doe::Problem& problem, const doe::SaltelliLayout& layout,
                          const std::vector<double>& y, std::uint64_t seed,
                          std::size_t n_boot = 1000, double conf_level = 0.95);

}  // namespace ss::sa
