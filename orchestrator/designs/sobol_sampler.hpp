#pragma once
// Saltelli sampling for first-order and total Sobol indices. A and B are the first and last D
// coordinates of an Owen-scrambled Sobol sequence in 2D dimensions; AB_i is A with column i
// taken from B. Rows are interleaved per sample j, as in SALib:
//   row j (D+2) + 0       A_j
//   row j (D+2) + 1 + i   AB_i,j   (i = 0 .. D-1)
//   row j (D+2) + D + 1   B_j
// so N (D+2) rows in all, and the first k (D+2) rows are a complete design for N = k.

#include <cstdint>

#include "orchestrator/designs/problem.hpp"

namespace ss::doe {

struct SaltelliLayout {
  std::size_t n = 0;  // base samples N
  std::size_t d = 0;  // factors D
  std::size_t rows() const { return n * (d + 2); }
  std::size_t row_a(std::size_t j) const { return j * (d + 2); }
  std::size_t row_ab(std::size_t i, std::size_t j) const { return j * (d + 2) + 1 + i; }
  std::size_t row_b(std::size_t j) const { return j * (d + 2) + d + 1; }
};

struct SaltelliDesign {
  SaltelliLayout layout;
  Points unit;    // in [0, 1)^D
  Points points;  // scaled to the factors' bounds
};

// N >= 2; a power of two keeps the net's balance (the estimators work for any N). D <= 64.
SaltelliDesign saltelli(const Problem& problem, std::size_t n, std::uint64_t seed);

}  // namespace ss::doe
