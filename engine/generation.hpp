#pragma once
// Random placement of spheres without overlap (random sequential addition), from a seed.
#include <array>
#include <vector>

#include "engine/util/rng.hpp"
#include "engine/vec3.hpp"

namespace ss {

struct PlacementRegion {
  Vec3 lo, hi;                              // centres are placed so spheres fit inside
  std::array<bool, 3> periodic{false, false, false};  // overlap checked across these axes
  bool grow_z = true;  // when a sphere finds no room, raise the top of the region
};

// Places spheres of the given radii (in the given order; largest first packs best) and
// returns their centres. Throws std::runtime_error if a sphere finds no room and the
// region may not grow.
std::vector<Vec3> place_without_overlap(const std::vector<double>& radii, PlacementRegion region,
                                        Rng& rng, int attempts_per_sphere = 2000);

// Volume of a sphere (centre z, radius r) between the planes z = a and z = b (a < b).
double sphere_slab_volume(double z, double r, double a, double b);

}  // namespace ss

namespace ss {
class System;
// Replicates "from the same initial state": the same positions, with every velocity nudged by
// a seeded random vector of the given amplitude (m/s). replicate 0 leaves the state as is.
void perturb_velocities(System& sys, uint64_t seed, int64_t replicate, double amplitude);
}  // namespace ss
