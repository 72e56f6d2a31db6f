#pragma once
// One-factor-at-a-time effects from an OAT design (designs/oat_sampler.hpp), one metric at a time.
// Per factor: the metric against level (the reference run counts as the reference level), the
// mean and spread of the replicates at each level, and effect = max - min of the level means.
// Noise rule: `within_noise` is true when effect <= 2 * noise_std, noise_std being the standard
// deviation of single runs at a fixed point (from replicates of the reference): an effect that
// does not exceed twice the run-to-run scatter cannot be told apart from noise.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "orchestrator/designs/oat_sampler.hpp"
#include "orchestrator/designs/problem.hpp"

namespace ss::sa {

struct OatFactorEffect {
  std::string name;
  std::vector<double> levels;  // ascending, the reference value included
  std::vector<double> mean;    // mean of the replicates at each level
  std::vector<double> stdev;   // their standard deviation (divisor n - 1; 0 for one replicate)
  std::vector<std::size_t> n;  // replicates at each level
  double effect = 0.0;         // max - min of mean
  bool within_noise = false;   // effect <= 2 noise_std
};

struct OatResult {
  double noise_std = 0.0;
  std::vector<OatFactorEffect> factors;
  nlohmann::json to_json() const;
};

// y[k]: the replicate values of the metric at design.points[k] (at least one each).
OatResult analyze_oat(const doe::Problem& problem, const doe::OatDesign& design,
                      const std::vector<std::vector<double>>& y, double noise_std);

// Same, with noise_std taken as the standard deviation of the reference run's replicates
// (y[0], which then needs at least 2 values).
OatResult analyze_oat(const doe::Problem& problem, const doe::OatDesign& design,
                      const std::vector<std::vector<double>>& y);

}  // namespace ss::sa
