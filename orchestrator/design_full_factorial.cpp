// Full factorial design: every combination of the factors' levels once.
#include "orchestrator/design_full_factorial.hpp"

#include <stdexcept>

namespace ss::doe {

Points full_factorial(const Problem& problem, std::size_t max_runs) {
  problem.validate_levels();
  std::size_t count = 1;
  for (const auto& f : problem.factors) {
    if (count > max_runs / f.levels.size())
      throw std::invalid_argument(
          "full_factorial: the product of level counts exceeds max_runs = " +
          std::to_string(max_runs));
    count *= f.levels.size();
  }
  const std::size_t d = problem.dim();
  Points pts;
  pts.reserve(count);
  std::vector<std::size_t> idx(d, 0);  // mixed-radix counter over level indices
  for (std::size_t run = 0; run < count; ++run) {
    std::vector<double> x(d);
    for (std::size_t i = 0; i < d; ++i) x[i] = problem.factors[i].levels[idx[i]];
    pts.push_back(std::move(x));
    for (std::size_t i = d; i-- > 0;) {
      if (++idx[i] < problem.factors[i].levels.size()) break;
      idx[i] = 0;
    }
  }
  return pts;
}

}  // namespace ss::doe
