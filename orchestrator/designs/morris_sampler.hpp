#pragma once
// Morris elementary-effects trajectories on a p-level grid {0, 1/(p-1), ..., 1} of the unit cube,
// step delta = p / (2 (p - 1)). Each trajectory has D+1 points; point k differs from point k-1 in
// exactly one factor, by +delta or -delta, and every factor moves once, in a random order.
// p must be even so that delta is a whole number (p/2) of grid steps and every point is on the
// grid; each grid level is then equally likely.

#include <cstdint>
#include <vector>

#include "orchestrator/designs/problem.hpp"

namespace ss::doe {

struct MorrisDesign {
  std::size_t trajectories = 0;  // r
  std::size_t levels = 0;        // p
  double delta = 0.0;            // in unit-cube coordinates
  Points unit;                   // r (D+1) rows, trajectory t at rows t (D+1) .. t (D+1) + D
  Points points;                 // unit scaled to the factors' bounds
  // moved[t][k]: factor changed between points k and k+1 of trajectory t; up[t][k]: by +delta?
  std::vector<std::vector<std::size_t>> moved;
  std::vector<std::vector<bool>> up;
};

MorrisDesign morris(const Problem& problem, std::size_t r, std::size_t p, std::uint64_t seed);

}  // namespace ss::doe
