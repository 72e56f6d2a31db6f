#pragma once
// Small estimators the analysers and reports share. Sums run in index order, so every caller
// gets the same bits as before they shared them.
#include <vector>

namespace ss {

// Arithmetic mean; NaN for no values.
double mean(const std::vector<double>& v);

// Sample standard deviation (divisor n - 1); 0 for fewer than two values.
double sample_stdev(const std::vector<double>& v);

// Normal quantile for a two-sided interval: z with P(|Z| <= z) = conf_level, conf_level in
// (0, 1); std::invalid_argument otherwise.
double two_sided_z(double conf_level);

}  // namespace ss
