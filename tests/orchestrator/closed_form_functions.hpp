#pragma once
// Functions with closed-form Sobol indices, to check the samplers and analysers.

#include <vector>

namespace ss::sa {

struct ExactIndices {
  std::vector<double> S1, ST;
};

// f = sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi).
double ishigami(const std::vector<double>& x, double a = 7.0, double b = 0.1);
// From the variance decomposition V1 = (1 + b pi^4/5)^2 / 2, V2 = a^2/8,
// V13 = b^2 pi^8 (1/18 - 1/50), V = V1 + V2 + V13.
ExactIndices ishigami_indices(double a = 7.0, double b = 0.1);

// Sobol G-function prod_i (|4 x_i - 2| + a_i) / (1 + a_i), x_i ~ U[0, 1].
double sobol_g(const std::vector<double>& x, const std::vector<double>& a);
// V_i = 1 / (3 (1 + a_i)^2), V = prod(1 + V_i) - 1, S_i = V_i / V,
// ST_i = V_i prod_{j != i} (1 + V_j) / V.
ExactIndices sobol_g_indices(const std::vector<double>& a);

// f = c0 + sum c_i x_i.
double linear(const std::vector<double>& x, const std::vector<double>& c, double c0 = 0.0);
// For x_i ~ U[lo_i, hi_i]: V_i = c_i^2 (hi_i - lo_i)^2 / 12, S1_i = ST_i = V_i / sum V_j.
ExactIndices linear_indices(const std::vector<double>& c, const std::vector<double>& lo,
                            const std::vector<double>& hi);

}  // namespace ss::sa
