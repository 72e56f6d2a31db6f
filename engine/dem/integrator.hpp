#pragma once
// Velocity-Verlet integration: the opening half kick and drift of a step (with the wrap into
// the periodic box), and the step's closing part, fused into the force region: the rolling
// friction limit and the closing half kick.
#include <cstddef>
#include <vector>

#include "engine/dem/domain.hpp"
#include "engine/dem/neighbour_list.hpp"
#include "engine/dem/particle_store.hpp"

namespace ss {

// What the drift found: the largest speed squared (+inf if any is not finite) and the
// largest squared displacement since the list was built.
struct DriftExtrema {
  double vmax2 = 0;
  double disp2 = 0;
};

class Integrator {
 public:
  // v += dt/2 F/m, w += dt/2 T/I, x += dt v, wrapped into the periodic box; on nt threads.
  DriftExtrema kick_and_drift(ParticleStore& p, const Domain& domain, const PeriodicBox& box,
                              const NeighbourList& list, double dt, int nt);

  // Per particle, work-shared by the threads of the force region: with kRolling the
  // rolling-friction limit on the torque, then (with `kick`) v += dt/2 F/m, w += dt/2 T/I.
  template <bool kRolling>
  static void close_step(ParticleStore& p, double dt, bool kick);

 private:
  std::vector<double> vmax2_, disp2_;  // per thread
};

}  // namespace ss
