// Latin hypercube points: one per stratum in every dimension.
#include "orchestrator/designs/lhs_sampler.hpp"

#include <algorithm>
#include <numeric>
#include <stdexcept>

namespace ss::doe {

Points lhs(const Problem& problem, std::size_t n, std::uint64_t seed) {
  problem.validate_bounds();
  if (n < 1) throw std::invalid_argument("lhs: n must be >= 1, got 0");
  const std::size_t d = problem.dim();
  Rng rng = Rng::for_design(seed);
  Points pts(n, std::vector<double>(d));
  std::vector<std::size_t> perm(n);
  for (std::size_t j = 0; j < d; ++j) {
    std::iota(perm.begin(), perm.end(), std::size_t{0});
    rng.shuffle(perm);
    const auto& f = problem.factors[j];
    for (std::size_t i = 0; i < n; ++i) {
      const double u = (static_cast<double>(perm[i]) + rng.uniform()) / static_cast<double>(n);
      // Rounding in lo + u (hi - lo) could land on hi or leave the stratum by an ulp; clamp to
      // the bounds, the stratum test allows for that ulp.
      pts[i][j] = std::clamp(f.lo + u * (f.hi - f.lo), f.lo, f.hi);
    }
  }
  return pts;
}

}  // namespace ss::doe
