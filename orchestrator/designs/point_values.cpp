// Statistics of one metric's values per design point: stdev, pooled spread, point means.
#include "orchestrator/designs/point_values.hpp"

#include <cmath>
#include "engine/util/statistics.hpp"

namespace ss::campaign {

Pooled pooled(const std::vector<std::vector<double>>& groups) {
  Pooled p;
  double ss = 0;
  std::size_t dof = 0;
  for (const auto& g : groups) {
    if (g.size() < 2) continue;
    const double s = sample_stdev(g);
    ss += static_cast<double>(g.size() - 1) * s * s;
    dof += g.size() - 1;
    p.runs += g.size();
    ++p.groups;
  }
  if (dof) p.std = std::sqrt(ss / static_cast<double>(dof));
  return p;
}

std::vector<double> point_means(const PointValues& values) {
  std::vector<double> y;
  for (const auto& v : values) {
    if (v.empty()) return {};
    double m = 0;
    for (double x : v) m += x;
    y.push_back(m / static_cast<double>(v.size()));
  }
  return y;
}

}  // namespace ss::campaign
