#pragma once
// Size segregation (metrics.md "Segregation"): the D43 profile of the bed along x, and the
// heap_small_large sample (height and vertical velocity of the smallest / largest particles
// in the heap) taken while the blade travels.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "engine/analysis/bed_metrics.hpp"

namespace ss::analysis {

// D43 = 2 * sum(R^4) / sum(R^3) [m] over the given radii; NaN for an empty set.
double d43_of_radii(std::span<const double> radii);

struct D43Box {
  double x_lo = 0.0;  // [m]
  double x_hi = 0.0;  // [m]
  size_t particles = 0;
  double d43 = 0.0;      // [m]; NaN when the box holds no particle centre
  double d43_rel = 0.0;  // d43 / D43 of the whole generated powder; NaN when empty
  double x_mid() const { return 0.5 * (x_lo + x_hi); }
};

struct D43Profile {
  double x_start = 0.0;     // start of the building plate [m]
  double x_end = 0.0;       // end of the building plate [m]
  double d43_powder = 0.0;  // [m]
  std::vector<D43Box> boxes;
  // Keys: D43_profile (per box x_mm, bed_fraction, d43_um, d43_rel, particles),
  // D43_profile_vs_fraction {bed_fraction:[...], d43_rel:[...]}, D43_powder_um.
  nlohmann::json to_json() const;
};

// Boxes of `box_length` (reference 500 um) from x_start to x_end; a particle belongs to the
// box holding its centre (x_end itself goes to the last box; the last box may be shorter).
D43Profile compute_d43_profile(const ParticleView& bed, double x_start, double x_end,
                               double box_length, double d43_powder);

// One heap_small_large sample: means over subset particles with r < r_small_below (small)
// and r > r_large_above (large). Heights are z of the centre minus z_ref.
struct SmallLargeSample {
  double blade_x = 0.0;  // [m]
  size_t small_count = 0;
  size_t large_count = 0;
  double small_height = 0.0;  // [m]; NaN when the class is empty
  double small_vz = 0.0;      // [m/s]
  double large_height = 0.0;
  double large_vz = 0.0;
  nlohmann::json to_json() const;
};

// `subset` indexes into `particles` (e.g. HeapResult::heap_indices); needs vz.
SmallLargeSample sample_small_large(const ParticleView& particles, std::span<const size_t> subset,
                                    double r_small_below, double r_large_above, double blade_x,
                                    double z_ref = 0.0);

// Key: heap_small_large, a list of samples against blade position.
nlohmann::json small_large_series_json(std::span<const SmallLargeSample> samples);

}  // namespace ss::analysis
