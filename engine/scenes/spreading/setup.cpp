// The one generation path of the spreading scene (powder drawn and placed in the supply box),
// the plates and the blade around it, and the bed region its analysis uses.
#include "engine/scenes/spreading/setup.hpp"

#include <algorithm>
#include <functional>
#include <numbers>

#include "engine/analysis/segregation.hpp"
#include "engine/generation.hpp"
#include "engine/util/rng.hpp"

namespace ss {
namespace {

constexpr double kPlateThickness = 1e-3;  // thicker than any overlap; costs nothing
constexpr double kWallSpanY = 1.0;        // walls span the periodic width with room to spare

std::vector<double> draw_radii(const SpreadingParams& P, const SizeDistribution& powder_um,
                               Rng& rng) {
  std::vector<double> radii = powder_um.sample(rng, static_cast<size_t>(P.particles));
  for (double& r : radii) r *= 0.5e-6;
  std::sort(radii.begin(), radii.end(), std::greater<>());
  return radii;
}

// Height, solid volume and size statistics of the placed powder.
void describe_supply(SupplyPowder& s) {
  s.top_z = s.box_floor_z;
  for (size_t i = 0; i < s.radii.size(); ++i) {
    s.top_z = std::max(s.top_z, s.centres[i].z + s.radii[i]);
    s.solid_volume += 4.0 / 3.0 * std::numbers::pi * s.radii[i] * s.radii[i] * s.radii[i];
  }
  std::vector<double> diam(s.radii.size());
  for (size_t i = 0; i < s.radii.size(); ++i) diam[i] = 2.0 * s.radii[i];
  s.D10 = volume_quantile_of_sample(diam, 0.1);
  s.D50 = volume_quantile_of_sample(diam, 0.5);
  s.D90 = volume_quantile_of_sample(diam, 0.9);
  s.d43 = analysis::d43_of_radii(s.radii);
}

BoxWall plate(const char* name, double x_lo, double x_hi, double z_top) {
  BoxWall w;
  w.name = name;
  w.type = ContactType::PoPl;
  w.lo = {x_lo, -kWallSpanY, -kPlateThickness};
  w.hi = {x_hi, kWallSpanY, z_top};
  return w;
}

}  // namespace

std::vector<double> draw_supply_radii(const SpreadingParams& P, const SizeDistribution& powder_um,
                                      uint64_t seed) {
  Rng rng = Rng::for_scene(seed);
  return draw_radii(P, powder_um, rng);
}

SupplyPowder generate_supply(const SpreadingParams& P, const SizeDistribution& powder_um,
                             uint64_t seed) {
  Rng rng = Rng::for_scene(seed);  // one stream: the radii, then the placement
  SupplyPowder s;
  s.radii = draw_radii(P, powder_um, rng);
  const double H = P.spreading_height;
  PlacementRegion region;
  region.lo = {-P.supply_length, 0.0, H + P.generation_gap};
  region.hi = {0.0, P.width, H + P.generation_gap + P.supply_height};
  region.periodic = {false, true, false};
  region.grow_z = true;
  s.centres = place_without_overlap(s.radii, region, rng);
  s.box_floor_z = region.lo.z;
  describe_supply(s);
  return s;
}

SystemConfig spreading_config(const CommonScene& c, const SpreadingParams& P, int threads) {
  SystemConfig cfg = make_config(c, threads);
  cfg.domain.periodic = {false, true, false};
  cfg.domain.lo = {0, 0, 0};
  cfg.domain.hi = {0, P.width, 0};
  return cfg;
}

size_t set_up_spreading_system(System& sys, const CommonScene& c, const SpreadingParams& P,
                               const SupplyPowder& supply) {
  const double H = P.spreading_height;
  for (size_t i = 0; i < supply.radii.size(); ++i)
    sys.add_particle(supply.radii[i], supply.centres[i], {}, {}, static_cast<int64_t>(i + 1));
  const BoxWall feed =
      plate("feeding_plate", -(P.supply_length + P.blade_thickness + 1e-3), 0.0, H);
  sys.add_wall(feed);
  sys.add_wall(plate("building_plate", 0.0, P.spreading_length, 0.0));
  // The blade is placed and switched on when spreading begins: an idle wall costs nothing.
  BoxWall blade;
  blade.name = "blade";
  blade.type = ContactType::PoBl;
  blade.lo = {feed.lo.x, -kWallSpanY, H};
  blade.hi = {feed.lo.x + P.blade_thickness, kWallSpanY,
              H + std::max(5e-3, 20.0 * (supply.top_z - H))};
  blade.active = false;
  const size_t blade_wall = sys.add_wall(blade);
  // Replicates from the same initial state: same positions, a tiny seeded velocity nudge.
  perturb_velocities(sys, c.seed, c.replicate, 1e-4);
  sys.set_dt(resolve_dt(c, sys));
  sys.initialize();
  return blade_wall;
}

analysis::BedRegion bed_region(const SpreadingParams& P) {
  analysis::BedRegion reg;
  reg.x0 = P.blind_length;
  reg.x1 = P.blind_length + P.analysis_length;
  reg.width = P.width;
  reg.margin = kBedMargin;
  reg.box = kBedBox;
  return reg;
}

}  // namespace ss
