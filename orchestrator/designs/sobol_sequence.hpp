#pragma once
// Sobol low-discrepancy sequence (Joe & Kuo 2008 direction numbers, new-joe-kuo-6.21201, up to
// 128 dimensions), in Gray-code order like scipy.stats.qmc.Sobol, optionally Owen-scrambled.

#include <array>
#include <cstdint>
#include <span>

#include "orchestrator/designs/problem.hpp"

namespace ss::doe {

// One row of the Joe-Kuo table: primitive polynomial of degree s whose inner coefficients are
// the bits of a, and initial direction numbers m_1..m_s (odd, m_k < 2^k).
struct JoeKuoRow {
  unsigned s;
  unsigned a;
  std::array<std::uint32_t, 10> m;
};

// Rows for dimensions 2..128 (dimension 1 is van der Corput and needs none).
std::span<const JoeKuoRow> joe_kuo_table();

class SobolSequence {
 public:
  static constexpr std::size_t kMaxDim = 128;

  // Unscrambled: point(0) is the origin, then (0.5, 0.5), (0.75, 0.25), (0.25, 0.75), ...
  explicit SobolSequence(std::size_t dim);
  // Owen-scrambled (nested uniform scramble, the tree drawn lazily from a hash of the seed):
  // each point is uniform on [0,1)^dim and every (t, m, s)-net property of the sequence is kept.
  SobolSequence(std::size_t dim, std::uint64_t seed);

  std::size_t dim() const { return dim_; }
  bool scrambled() const { return scrambled_; }

  // Point number `index` (< 2^32), coordinates in [0, 1).
  std::vector<double> point(std::uint64_t index) const;
  // Points first .. first + n - 1. Prefixes of 2^k points are (t, k, dim)-nets.
  Points take(std::size_t n, std::uint64_t first = 0) const;

 private:
  std::size_t dim_;
  bool scrambled_;
  std::vector<std::uint64_t> keys_;               // per-dimension scramble key
  std::vector<std::array<std::uint32_t, 32>> v_;  // direction numbers, v_[j][k] for bit k
};

}  // namespace ss::doe
