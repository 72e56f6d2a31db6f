#pragma once
// The wall pass of a force evaluation: contact forces between particles and one box wall,
// over that wall's candidates, with the contact law compiled for the wall's effects.
#include <cstddef>

#include "engine/dem/box_wall.hpp"
#include "engine/dem/contact_law.hpp"
#include "engine/dem/particle_store.hpp"
#include "engine/dem/wall_candidates.hpp"

namespace ss {

// One thread's share of one wall's pass.
struct WallTally {
  Vec3 on_wall;            // force the particles exert on the wall
  double max_overlap = 0;  // largest delta / 2R
  size_t contacts = 0;
};

// Adds the wall's contact forces, torques and (with rolling) rolling capacities to the
// particles and updates the candidates' history. Called by every thread of the force
// region: the loop over candidates is work-shared (an orphaned `omp for`).
using WallKernel = WallTally (*)(const BoxWall& wall, const ContactConstants& cc,
                                 WallList& candidates, ParticleStore& p, double dt);

// The kernel with the adhesion and rolling terms compiled in or out.
WallKernel wall_kernel(bool adhesion, bool rolling);

}  // namespace ss
