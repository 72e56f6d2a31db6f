#pragma once
// Main effects of a full factorial design (designs/full_factorial_sampler.hpp), per metric.
// For factor i and each of its levels l: the mean of the outputs over the design points where
// x_i = l (every combination of the other factors' levels, so the others average out); the main
// effect of the level is that mean minus the grand mean, and `effect` = max - min of the level
// means (Montgomery, Design and Analysis of Experiments, ch. 5). A pure interaction (e.g.
// y = x1 x2 on levels symmetric about 0) has zero main effects; `interaction_share` says how much
// of the output's variance the main effects leave unexplained.
// Noise rule: a level mean averages m runs, so the difference of two level means has standard
// deviation noise_std sqrt(2 / m); `within_noise` is effect <= 2 noise_std sqrt(2 / m_min).

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "orchestrator/designs/problem.hpp"

namespace ss::sa {

struct FactorialEffect {
  std::string name;
  std::vector<double> levels;       // as in the design, ascending
  std::vector<double> mean;         // mean output at each level
  std::vector<std::size_t> n;       // design points at each level
  std::vector<double> main_effect;  // mean - grand mean
  double effect = 0.0;              // max - min of mean
  double effect_noise_std = 0.0;    // noise_std sqrt(2 / min n)
  bool within_noise = false;
};

struct FactorialResult {
  double grand_mean = 0.0;
  double noise_std = 0.0;
  double interaction_share = 0.0;  // 1 - (sum of main-effect variances) / total variance
  std::vector<FactorialEffect> factors;
  nlohmann::json to_json() const;
};

// points[k] and y[k]: the design's rows and the output at each (one value per point, e.g. the
// replicate mean). Every point's coordinates must be among the factor's levels.
FactorialResult analyze_factorial(const doe::Problem& problem, const doe::Points& points,
                                  const std::vector<double>& y, double noise_std);

}  // namespace ss::sa
