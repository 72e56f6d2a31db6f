#pragma once
// Regression-based sensitivity for sampled designs (lhs; any design with random points):
// standardised regression coefficients SRC_i = b_i s_i / s_y of the least-squares fit
// y = b_0 + sum b_i x_i, its R^2 (for a linear model SRC_i^2 are the variance shares and sum to
// R^2), and Spearman's rank correlation of each factor with the output, which also catches a
// monotonic non-linear effect (Saltelli et al., Global Sensitivity Analysis: The Primer, 2008,
// sec. 1.2; Helton & Davis 2003 for its use with Latin hypercubes). A small R^2 says the linear
// picture does not hold and the SRCs should not be used to rank factors.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "orchestrator/designs/problem.hpp"

namespace ss::sa {

struct RegressionResult {
  std::vector<std::string> names;
  std::vector<double> src;       // standardised regression coefficients
  std::vector<double> spearman;  // rank correlation with the output
  double r2 = 0.0;
  std::size_t n = 0;
  nlohmann::json to_json() const;
};

// Needs more points than factors + 1 and a non-constant output and factors.
RegressionResult analyze_regression(const doe::Problem& problem, const doe::Points& points,
                                    const std::vector<double>& y);

}  // namespace ss::sa
