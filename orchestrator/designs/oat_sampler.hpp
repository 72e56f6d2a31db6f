#pragma once
// One factor at a time around a reference point: the reference run first, then each factor's
// levels in turn with every other factor at its reference value.

#include <vector>

#include "orchestrator/designs/problem.hpp"

namespace ss::doe {

struct OatDesign {
  static constexpr int kReference = -1;
  Points points;
  // Per row: index of the factor moved away from the reference, or kReference for row 0.
  std::vector<int> varied;
};

// Needs every factor's `levels` and `reference`. A level equal to the reference is not repeated:
// it is the reference run. Rows = 1 + sum over factors of (levels different from the reference).
OatDesign oat(const Problem& problem);

}  // namespace ss::doe
