#pragma once
// Latin hypercube over the factors' bounds: in every dimension each of the n equal strata holds
// exactly one point, placed uniformly at random inside its stratum.

#include <cstdint>

#include "orchestrator/designs/problem.hpp"

namespace ss::doe {

Points lhs(const Problem& problem, std::size_t n, std::uint64_t seed);

}  // namespace ss::doe
