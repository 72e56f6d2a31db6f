#pragma once
// Problem spec shared by every sampler and analyser (SALib's `problem` dict), plus the small
// deterministic random generator they all use, so a seed gives the same design on every
// platform (std:: distributions are implementation-defined).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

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

// splitmix64 finaliser: a strong 64-bit mixer, used for seeding and as a hash.
inline std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// xoshiro256** (Blackman & Vigna), state filled from the seed by splitmix64.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    for (auto& w : s_) {
      seed += 0x9e3779b97f4a7c15ULL;
      w = mix64(seed);
    }
  }

  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform on [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

  // Uniform integer in [0, n), unbiased by rejection; n must be > 0.
  std::uint64_t below(std::uint64_t n) {
    const std::uint64_t limit = (0 - n) % n;  // 2^64 mod n: values under it are rejected
    for (;;) {
      const std::uint64_t x = next();
      if (x >= limit) return x % n;
    }
  }

  // Fisher-Yates shuffle, so permutations do not depend on the standard library.
  template <class T>
  void shuffle(std::vector<T>& v) {
    for (std::size_t i = v.size(); i > 1; --i) {
      const std::size_t j = static_cast<std::size_t>(below(i));
      std::swap(v[i - 1], v[j]);
    }
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t s_[4];
};

}  // namespace ss::doe
