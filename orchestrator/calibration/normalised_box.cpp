// Normalised box <-> physical values, the start point and the unit Latin hypercube of the fit.
#include "orchestrator/calibration/normalised_box.hpp"

#include <algorithm>
#include <string>

#include "orchestrator/designs/lhs_sampler.hpp"

namespace ss::calibration {

std::vector<double> physical(const CalibrationSpec& spec, const std::vector<double>& u) {
  std::vector<double> p(u.size());
  for (std::size_t i = 0; i < u.size(); ++i)
    p[i] = spec.free[i].lo + std::clamp(u[i], 0.0, 1.0) * (spec.free[i].hi - spec.free[i].lo);
  return p;
}

std::vector<double> start_point(const CalibrationSpec& spec) {
  std::vector<double> u;
  for (const auto& f : spec.free) u.push_back(f.start ? (*f.start - f.lo) / (f.hi - f.lo) : 0.5);
  return u;
}

std::vector<std::vector<double>> unit_lhs(std::size_t dim, std::size_t n, std::uint64_t seed) {
  doe::Problem p;
  for (std::size_t i = 0; i < dim; ++i)
    p.factors.push_back({"u" + std::to_string(i), 0, 1, {}, {}});
  return doe::lhs(p, n, seed);
}

}  // namespace ss::calibration
