// Particle-wall contact forces (wall_forces.hpp): the closest point of the box to each
// candidate sphere and the contact law of contact_law.hpp.
#include "engine/dem/wall_forces.hpp"

#include <algorithm>

namespace ss {

namespace {

template <bool kAdhesion, bool kRolling>
WallTally add_wall_forces(const BoxWall& wall, const ContactConstants& constants, WallList& wl,
                          ParticleStore& p, double dt) {
  // Locals: stores to the particles could alias the constants and the wall.
  const ContactConstants cc = constants;
  const Vec3 vw = wall.velocity, lo = wall.lo, hi = wall.hi;
  const size_t m = wl.index.size();
  WallTally tally;
#pragma omp for schedule(static)
  for (size_t k = 0; k < m; ++k) {
    const size_t i = static_cast<size_t>(wl.index[k]);
    const double ri = p.r[i];
    Vec3 nrm;
    const double dist = box_contact(lo, hi, {p.x[i], p.y[i], p.z[i]}, nrm);
    if (dist >= ri) {
      wl.hx[k] = 0.0, wl.hy[k] = 0.0, wl.hz[k] = 0.0;
      continue;
    }
    const double delta = ri - dist;
    const double rci = dist;  // centre to contact point on the wall surface
    const Vec3 vi{p.vx[i], p.vy[i], p.vz[i]}, wi{p.wx[i], p.wy[i], p.wz[i]};
    const Vec3 vrel = vi + cross(wi * rci, nrm) - vw;
    Vec3 h{wl.hx[k], wl.hy[k], wl.hz[k]};
    const ContactResult res = contact_force<kAdhesion>(cc, nrm, delta, ri, p.m[i], vrel, h, dt);
    wl.hx[k] = h.x, wl.hy[k] = h.y, wl.hz[k] = h.z;
    const Vec3 tq = cross(nrm, res.tangential) * rci;
    p.fx[i] += res.force.x, p.fy[i] += res.force.y, p.fz[i] += res.force.z;
    p.tx[i] += tq.x, p.ty[i] += tq.y, p.tz[i] += tq.z;
    if constexpr (kRolling) p.roll[i] += cc.mu_ro * res.fn_abs * ri;
    tally.on_wall -= res.force;
    tally.max_overlap = std::max(tally.max_overlap, delta / (2.0 * ri));
    ++tally.contacts;
  }
  return tally;
}

}  // namespace

WallKernel wall_kernel(bool adhesion, bool rolling) {
  if (adhesion) return rolling ? &add_wall_forces<true, true> : &add_wall_forces<true, false>;
  return rolling ? &add_wall_forces<false, true> : &add_wall_forces<false, false>;
}

}  // namespace ss
