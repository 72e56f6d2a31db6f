#pragma once
// Full factorial over each factor's discrete levels.

#include "orchestrator/designs/problem.hpp"

namespace ss::doe {

// Every combination of levels, product of the level counts rows; the last factor varies fastest.
// Throws if the count exceeds max_runs (a guard against a typo exploding a campaign).
Points full_factorial(const Problem& problem, std::size_t max_runs = 1000000);

}  // namespace ss::doe
