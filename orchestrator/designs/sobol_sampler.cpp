// Saltelli points (A, AB_i, B interleaved) from a scrambled Sobol sequence.
#include "orchestrator/designs/sobol_sampler.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

#include "orchestrator/designs/sobol_sequence.hpp"

namespace ss::doe {

SaltelliDesign saltelli(const Problem& problem, std::size_t n, std::uint64_t seed) {
  problem.validate_bounds();
  const std::size_t d = problem.dim();
  if (2 * d > SobolSequence::kMaxDim)
    throw std::invalid_argument("saltelli: at most " + std::to_string(SobolSequence::kMaxDim / 2) +
                                " factors, got " + std::to_string(d));
  if (n < 2) throw std::invalid_argument("saltelli: n must be >= 2, got " + std::to_string(n));
  SaltelliDesign out;
  out.layout = {n, d};
  const SobolSequence seq(2 * d, seed);
  out.unit.resize(out.layout.rows());
  for (std::size_t j = 0; j < n; ++j) {
    const auto p = seq.point(j);
    const std::vector<double> a(p.begin(), p.begin() + static_cast<std::ptrdiff_t>(d));
    const std::vector<double> b(p.begin() + static_cast<std::ptrdiff_t>(d), p.end());
    out.unit[out.layout.row_a(j)] = a;
    out.unit[out.layout.row_b(j)] = b;
    for (std::size_t i = 0; i < d; ++i) {
      auto ab = a;
      ab[i] = b[i];
      out.unit[out.layout.row_ab(i, j)] = std::move(ab);
    }
  }
  out.points.reserve(out.unit.size());
  for (const auto& u : out.unit) {
    auto x = problem.from_unit(u);
    for (std::size_t i = 0; i < d; ++i)
      x[i] = std::min(x[i], problem.factors[i].hi);  // rounding must not leave the bounds
    out.points.push_back(std::move(x));
  }
  return out;
}

}  // namespace ss::doe
