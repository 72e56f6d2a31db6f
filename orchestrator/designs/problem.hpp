#pragma once
// Problem spec shared by every sampler and analyser (SALib's `problem` dict). Samplers and
// analysers draw from ss::Rng::for_design (engine/util/rng.hpp), so a seed gives the same design
// on every platform.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "engine/util/rng.hpp"

namespace ss::doe {

// One row per run, one column per factor, in the order of Problem::factors.
using Points = std::vector<std::vector<double>>;

struct Factor {
  std::string name;
  double lo = 0.0;  // bounds [lo, hi]: used by lhs, sobol, morris
  double hi = 0.0;
  std::vector<double> levels;       // discrete levels: used by oat and full_factorial
  std::optional<double> reference;  // reference value: used by oat
};

struct Problem {
  std::vector<Factor> factors;

  std::size_t dim() const { return factors.size(); }

  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& f : factors) out.push_back(f.name);
    return out;
  }

  // Non-empty, unique names; throws std::invalid_argument naming the field.
  void validate_names() const {
    if (factors.empty()) throw std::invalid_argument("problem.factors: needs at least 1 factor");
    std::set<std::string> seen;
    for (std::size_t i = 0; i < factors.size(); ++i) {
      const auto& n = factors[i].name;
      if (n.empty())
        throw std::invalid_argument("factors[" + std::to_string(i) + "].name: must not be empty");
      if (!seen.insert(n).second)
        throw std::invalid_argument("factors[" + std::to_string(i) + "].name: '" + n +
                                    "' is used twice");
    }
  }

  // Every factor has finite bounds with lo < hi.
  void validate_bounds() const {
    validate_names();
    for (const auto& f : factors) {
      if (!std::isfinite(f.lo) || !std::isfinite(f.hi) || !(f.lo < f.hi))
        throw std::invalid_argument("factor '" + f.name +
                                    "': bounds [lo, hi] must be finite with lo < hi, got [" +
                                    std::to_string(f.lo) + ", " + std::to_string(f.hi) + "]");
    }
  }

  // Every factor has at least one finite level and no level twice (a repeated level would be the
  // same run computed twice).
  void validate_levels() const {
    validate_names();
    for (const auto& f : factors) {
      if (f.levels.empty())
        throw std::invalid_argument("factor '" + f.name + "': levels must hold at least 1 value");
      std::set<double> seen;
      for (double v : f.levels) {
        if (!std::isfinite(v))
          throw std::invalid_argument("factor '" + f.name + "': levels must be finite numbers");
        if (!seen.insert(v).second)
          throw std::invalid_argument("factor '" + f.name + "': level " + std::to_string(v) +
                                      " is given twice");
      }
    }
  }

  // Maps a point of the unit cube to the factors' bounds.
  std::vector<double> from_unit(const std::vector<double>& u) const {
    std::vector<double> x(u.size());
    for (std::size_t i = 0; i < u.size(); ++i)
      x[i] = factors[i].lo + u[i] * (factors[i].hi - factors[i].lo);
    return x;
  }
};

}  // namespace ss::doe
