// Velocity-Verlet integration (integrator.hpp). Both loops vectorise: branch-free selects,
// compiled with -fno-trapping-math like every kernel of engine/dem/.
#include "engine/dem/integrator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "engine/dem/thread_team.hpp"

namespace ss {

DriftExtrema Integrator::kick_and_drift(ParticleStore& p, const Domain& domain,
                                        const PeriodicBox& box, const NeighbourList& list,
                                        double dt, int nt) {
  const size_t n = p.size();
  const double h = 0.5 * dt;
  const bool perx = domain.periodic[0], pery = domain.periodic[1], perz = domain.periodic[2];
  const auto& dlo = domain.lo;
  const auto& dhi = domain.hi;
  const double px = box.period[0], py = box.period[1], pz = box.period[2];
  const double hx = box.half[0], hy = box.half[1], hz = box.half[2];
  vmax2_.assign(static_cast<size_t>(nt), 0.0);
  disp2_.assign(static_cast<size_t>(nt), 0.0);
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    double vmax2_t = 0, disp2_t = 0;
    double* const X = p.x.data();
    double* const Y = p.y.data();
    double* const Z = p.z.data();
    double* const VX = p.vx.data();
    double* const VY = p.vy.data();
    double* const VZ = p.vz.data();
    double* const WX = p.wx.data();
    double* const WY = p.wy.data();
    double* const WZ = p.wz.data();
    const double* const FX = p.fx.data();
    const double* const FY = p.fy.data();
    const double* const FZ = p.fz.data();
    const double* const TX = p.tx.data();
    const double* const TY = p.ty.data();
    const double* const TZ = p.tz.data();
    const double* const IM = p.inv_m.data();
    const double* const II = p.inv_I.data();
    const double* const X0 = list.x0();
    const double* const Y0 = list.y0();
    const double* const Z0 = list.z0();
    // Locals: stores to the particles could alias what the lambda refers to.
    const double lx = dlo[0], ly = dlo[1], lz = dlo[2], ux = dhi[0], uy = dhi[1], uz = dhi[2];
    const double pxl = px, pyl = py, pzl = pz, hxl = hx, hyl = hy, hzl = hz;
    const RowBlock rows = row_block(n, t, nt);
    // Opening half kick and drift; wrap into the periodic box; the largest speed and the
    // largest displacement since the list build (max reductions: order-independent).
#pragma omp simd reduction(max : vmax2_t, disp2_t)
    for (size_t i = rows.begin; i < rows.end; ++i) {
      const double im = IM[i], iI = II[i];
      const double vx = VX[i] + h * FX[i] * im, vy = VY[i] + h * FY[i] * im,
                   vz = VZ[i] + h * FZ[i] * im;
      VX[i] = vx, VY[i] = vy, VZ[i] = vz;
      WX[i] += h * TX[i] * iI, WY[i] += h * TY[i] * iI, WZ[i] += h * TZ[i] * iI;
      double x = X[i] + dt * vx, y = Y[i] + dt * vy, z = Z[i] + dt * vz;
      if (perx) x += x < lx ? pxl : x >= ux ? -pxl : 0.0;
      if (pery) y += y < ly ? pyl : y >= uy ? -pyl : 0.0;
      if (perz) z += z < lz ? pzl : z >= uz ? -pzl : 0.0;
      X[i] = x, Y[i] = y, Z[i] = z;
      const double v2 = vx * vx + vy * vy + vz * vz;
      vmax2_t = std::max(vmax2_t, std::isfinite(v2) ? v2 : std::numeric_limits<double>::infinity());
      const double dx = min_image(x - X0[i], pxl, hxl);
      const double dy = min_image(y - Y0[i], pyl, hyl);
      const double dz = min_image(z - Z0[i], pzl, hzl);
      disp2_t = std::max(disp2_t, dx * dx + dy * dy + dz * dz);
    }
    vmax2_[static_cast<size_t>(t)] = vmax2_t;
    disp2_[static_cast<size_t>(t)] = disp2_t;
  });
  DriftExtrema e;
  for (size_t q = 0; q < static_cast<size_t>(nt); ++q) {
    e.vmax2 = std::max(e.vmax2, vmax2_[q]);
    e.disp2 = std::max(e.disp2, disp2_[q]);
  }
  return e;
}

template <bool kRolling>
void Integrator::close_step(ParticleStore& p, double dt, bool kick) {
  double* const VX = p.vx.data();
  double* const VY = p.vy.data();
  double* const VZ = p.vz.data();
  double* const WX = p.wx.data();
  double* const WY = p.wy.data();
  double* const WZ = p.wz.data();
  double* const TX = p.tx.data();
  double* const TY = p.ty.data();
  double* const TZ = p.tz.data();
  const double* const FX = p.fx.data();
  const double* const FY = p.fy.data();
  const double* const FZ = p.fz.data();
  const double* const IM = p.inv_m.data();
  const double* const II = p.inv_I.data();
  const double* const RL = p.roll.data();
  const double h = 0.5 * dt;
  const size_t n = p.size();
#pragma omp for schedule(static)
  for (size_t i = 0; i < n; ++i) {
    if constexpr (kRolling) {
      // Constant rolling torque -mu_ro |F_n| R w/|w|, limited so that within one step it
      // can stop the rotation but never reverse it (no chatter at rest). Branch-free.
      const double cap = RL[i], iI = II[i];
      const bool active = cap > 0 && iI != 0.0;
      const double I_dt = 1.0 / ((iI != 0.0 ? iI : 1.0) * dt);
      const double sx = WX[i] * I_dt + TX[i], sy = WY[i] * I_dt + TY[i], sz = WZ[i] * I_dt + TZ[i];
      const double st = std::sqrt(sx * sx + sy * sy + sz * sz);
      // The capacity suffices to hold the particle: rotation arrested, net torque 0.
      const bool hold = active && st <= cap;
      const bool limit = active && !(st <= cap);
      const double f = cap / (st > 0 ? st : 1.0);
      WX[i] = hold ? 0.0 : WX[i], WY[i] = hold ? 0.0 : WY[i], WZ[i] = hold ? 0.0 : WZ[i];
      TX[i] = hold ? 0.0 : (limit ? TX[i] - sx * f : TX[i]);
      TY[i] = hold ? 0.0 : (limit ? TY[i] - sy * f : TY[i]);
      TZ[i] = hold ? 0.0 : (limit ? TZ[i] - sz * f : TZ[i]);
    }
    if (kick) {
      const double im = IM[i], iI = II[i];
      VX[i] += h * FX[i] * im, VY[i] += h * FY[i] * im, VZ[i] += h * FZ[i] * im;
      WX[i] += h * TX[i] * iI, WY[i] += h * TY[i] * iI, WZ[i] += h * TZ[i] * iI;
    }
  }
}

template void Integrator::close_step<false>(ParticleStore&, double, bool);
template void Integrator::close_step<true>(ParticleStore&, double, bool);

}  // namespace ss
