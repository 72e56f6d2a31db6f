#pragma once
// The one deterministic random generator: xoshiro256** (Blackman & Vigna 2018) with our own
// uniform, integer, normal and shuffle transforms, because std:: distributions differ between
// library implementations and a seed must give the same powder and the same design everywhere.
//
// Two seedings exist, and every stream ever produced depends on which one it used, so the
// seeding is chosen by name and there is no plain constructor:
//   Rng::for_scene(seed)   the engine's (powder generation, packing, function noise):
//                          state word k = splitmix64 output k of `seed`.
//   Rng::for_design(seed)  the orchestrator's (designs, bootstraps, surrogate and calibration
//                          starts): state word k = mix64(seed + (k + 1) * golden), i.e. the
//                          splitmix64 sequence of `seed + golden`, one step further along.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace ss {

// The splitmix64 increment (2^64 / golden ratio).
inline constexpr std::uint64_t kSplitmixGolden = 0x9e3779b97f4a7c15ULL;

// The splitmix64 output function applied to z + golden: a strong 64-bit mixer, used for
// seeding and as a hash.
inline std::uint64_t mix64(std::uint64_t z) {
  z += kSplitmixGolden;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

class Rng {
 public:
  // The engine's seeding: the splitmix64 sequence of `seed` (0 included) fills the state.
  static Rng for_scene(std::uint64_t seed) {
    Rng r;
    std::uint64_t x = seed;
    for (auto& s : r.s_) {
      s = mix64(x);
      x += kSplitmixGolden;
    }
    return r;
  }

  // The orchestrator's seeding: word k = mix64(seed + (k + 1) * golden).
  static Rng for_design(std::uint64_t seed) {
    Rng r;
    for (auto& s : r.s_) {
      seed += kSplitmixGolden;
      s = mix64(seed);
    }
    return r;
  }

  // xoshiro256**.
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

  // Uniform in [0, 1): the top 53 bits, so every value is an exact multiple of 2^-53.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

  // Uniform in [a, b) (b itself only through rounding of a + (b - a) * u).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }

  // Uniform integer in [0, n), unbiased (rejects the short top range); n must be > 0.
  std::uint64_t below(std::uint64_t n) {
    const std::uint64_t threshold = (0 - n) % n;  // 2^64 mod n
    for (;;) {
      const std::uint64_t r = next();
      if (r >= threshold) return r % n;
    }
  }

  // Standard normal, Marsaglia's polar method: only sqrt (exact in IEEE) and log from libm.
  // The second value of each pair is kept for the next call.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2.0 * uniform() - 1.0;
      v = 2.0 * uniform() - 1.0;
      s = u * u + v * v;
    } while (s >= 1.0 || s == 0.0);
    const double f = std::sqrt(-2.0 * std::log(s) / s);
    spare_ = v * f;
    has_spare_ = true;
    return u * f;
  }

  double normal(double mean, double stddev) { return mean + stddev * normal(); }

  // Fisher-Yates shuffle, so permutations do not depend on the standard library.
  template <class T>
  void shuffle(std::vector<T>& v) {
    for (std::size_t i = v.size(); i > 1; --i) {
      const std::size_t j = static_cast<std::size_t>(below(i));
      std::swap(v[i - 1], v[j]);
    }
  }

 private:
  Rng() = default;
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

  std::uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace ss
