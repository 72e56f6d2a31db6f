// Morris trajectories on the p-level grid, scaled to the factors' bounds.
#include "orchestrator/designs/morris_sampler.hpp"

#include <numeric>
#include <stdexcept>
#include <string>

namespace ss::doe {

MorrisDesign morris(const Problem& problem, std::size_t r, std::size_t p, std::uint64_t seed) {
  problem.validate_bounds();
  if (r < 1) throw std::invalid_argument("morris: trajectories r must be >= 1, got 0");
  if (p < 2 || p % 2 != 0)
    throw std::invalid_argument("morris: levels p must be even and >= 2, got " + std::to_string(p));
  const std::size_t d = problem.dim();
  const std::size_t half = p / 2;  // delta in grid steps
  MorrisDesign out;
  out.trajectories = r;
  out.levels = p;
  out.delta = static_cast<double>(p) / (2.0 * static_cast<double>(p - 1));
  Rng rng = Rng::for_design(seed);
  const auto to_unit = [p](std::size_t level) {
    return static_cast<double>(level) / static_cast<double>(p - 1);
  };
  for (std::size_t t = 0; t < r; ++t) {
    // Uniform base level; from level l only one of l +- p/2 is on the grid (p even).
    std::vector<std::size_t> lvl(d);
    for (auto& l : lvl) l = static_cast<std::size_t>(rng.below(p));
    std::vector<std::size_t> order(d);
    std::iota(order.begin(), order.end(), std::size_t{0});
    rng.shuffle(order);
    std::vector<double> u(d);
    for (std::size_t i = 0; i < d; ++i) u[i] = to_unit(lvl[i]);
    out.unit.push_back(u);
    out.moved.emplace_back();
    out.up.emplace_back();
    for (std::size_t i : order) {
      const bool up = lvl[i] < half;
      lvl[i] = up ? lvl[i] + half : lvl[i] - half;
      u[i] = to_unit(lvl[i]);
      out.unit.push_back(u);
      out.moved.back().push_back(i);
      out.up.back().push_back(up);
    }
  }
  for (const auto& u : out.unit) out.points.push_back(problem.from_unit(u));
  return out;
}

}  // namespace ss::doe
