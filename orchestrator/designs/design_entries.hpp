#pragma once
// The design entries registry.cpp lists, one per <name>_design.cpp (internal to designs/).
#include <cstdint>

#include "orchestrator/designs/registry.hpp"

namespace ss::campaign {

DesignEntry oat_design();
DesignEntry full_factorial_design();
DesignEntry lhs_design();
DesignEntry sobol_design();
DesignEntry morris_design();

// Seeds are JSON integers a double holds exactly.
inline constexpr long long kMaxSeed = 1LL << 53;
inline DesignField seed_field() {
  return {.name = "seed",
          .label = "seed",
          .min = 0,
          .max = kMaxSeed,
          .fallback = 0,
          .suggested = 7,
          .store = [](DesignSpec& s, long long v) { s.seed = static_cast<std::uint64_t>(v); }};
}

// `n`, the sample count of a sampling design (lhs: points, sobol: base samples), required.
inline DesignField sample_count_field(const char* label, long long min) {
  return {.name = "n",
          .label = label,
          .min = min,
          .max = 10000000,
          .fallback = std::nullopt,
          .suggested = 64,
          .store = [](DesignSpec& s, long long v) { s.n = static_cast<std::size_t>(v); }};
}

// The point means of a sampling design's metric, or empty with a note that `section` skips it.
std::vector<double> means_or_note(const PointValues& values, const std::string& metric,
                                  const std::string& section, std::vector<std::string>& notes);

}  // namespace ss::campaign
