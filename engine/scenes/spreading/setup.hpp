#pragma once
// Set-up of the spreading scene: the powder generated in the supply box, the system with its
// two plates and the blade, and the bed region of metrics.md. run() and analyze_state() draw
// the powder and the bed region from here, so they cannot drift apart.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/analysis/bed_metrics.hpp"
#include "engine/scene.hpp"
#include "engine/scenes/spreading/params.hpp"
#include "engine/vec3.hpp"

namespace ss {

// The powder as generated in the supply box (SI).
struct SupplyPowder {
  std::vector<double> radii;  // largest first
  std::vector<Vec3> centres;  // in the order of `radii`
  double box_floor_z = 0;     // bottom of the generation box
  double top_z = 0;           // highest particle point (the box grows when it must)
  double solid_volume = 0;
  double D10 = 0, D50 = 0, D90 = 0;  // volume quantiles of the sample (diameters)
  double d43 = 0;                    // D43 of the whole powder, the reference of d43_rel
  double r_min() const { return radii.back(); }
  double r_max() const { return radii.front(); }
};

// The radii the scene's seed draws (largest first: placement packs best that way, and every
// sum over them then runs in one order). Same seed, same radii.
std::vector<double> draw_supply_radii(const SpreadingParams& P, const SizeDistribution& powder_um,
                                      uint64_t seed);
// The radii drawn from the seed, placed without overlap in the supply box raised above the
// feeding plate (the box grows upward when random sequential addition cannot reach the
// porosity).
SupplyPowder generate_supply(const SpreadingParams& P, const SizeDistribution& powder_um,
                             uint64_t seed);

// The system: the supply's particles, the feeding plate (reaching behind the supply so the
// blade starts over it), the building plate a step lower and the blade, idle until spreading
// begins; dt resolved and the first forces computed. Returns the blade's wall index.
size_t set_up_spreading_system(System& sys, const CommonScene& c, const SpreadingParams& P,
                               const SupplyPowder& supply);
SystemConfig spreading_config(const CommonScene& c, const SpreadingParams& P, int threads);

// metrics.md bed region: the analysis zone of the building plate, its periodic margins and boxes.
analysis::BedRegion bed_region(const SpreadingParams& P);
// A centre over the building plate, not below its top (a bed particle unless the blade is
// still to pass it).
inline bool over_building_plate(const SpreadingParams& P, double x, double z) {
  return x >= 0.0 && x <= P.spreading_length && z >= 0.0;
}

}  // namespace ss
