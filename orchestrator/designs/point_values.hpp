#pragma once
// One metric's values at a campaign's design points, as the designs' analyses take them, and
// the small statistics they share: point means, pooled replicate spread.
#include <cstddef>
#include <vector>

#include "engine/input_error.hpp"

namespace ss::campaign {

using PointValues = std::vector<std::vector<double>>;  // per design point, its finite values



// Pooled standard deviation of groups of repeated values: sqrt(sum (n_g - 1) s_g^2 /
// sum (n_g - 1)) over the groups with at least 2 values; runs = 0 if there are none.
struct Pooled {
  double std = 0;
  std::size_t runs = 0, groups = 0;
};
Pooled pooled(const std::vector<std::vector<double>>& groups);

// One value per point, the mean of its replicates; empty if a point has none.
std::vector<double> point_means(const PointValues& values);

}  // namespace ss::campaign
