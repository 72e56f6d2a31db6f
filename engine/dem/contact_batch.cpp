// The vectorised evaluation of a batch of pair contacts (contact_batch.hpp), compiled for
// several instruction sets and chosen at run time.
#include "engine/dem/contact_batch.hpp"

#include <algorithm>
#include <cstdlib>
#include <cstring>

// Compiled with -fno-trapping-math (engine/CMakeLists.txt: every file of engine/dem/):
// without it GCC keeps the selects around divisions as branches and does not vectorise the
// loop. It changes no value, only which floating-point exception flags may be raised for
// lanes whose result is discarded.

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(SS_NO_TARGET_CLONES)
#define SS_TARGET_CLONES \
  __attribute__((target_clones("default", "arch=x86-64-v3", "arch=x86-64-v4")))
#else
#define SS_TARGET_CLONES
#endif

namespace ss {

namespace {

template <bool kAdhesion>
inline __attribute__((always_inline)) double evaluate(const ContactConstants& c, double dt,
                                                      PairBatch& b) {
  const size_t n = b.n;
  const double* __restrict DX = b.dx.data();
  const double* __restrict DY = b.dy.data();
  const double* __restrict DZ = b.dz.data();
  const double* __restrict RI = b.ri.data();
  const double* __restrict RJ = b.rj.data();
  const double* __restrict MI = b.mi.data();
  const double* __restrict MJ = b.mj.data();
  const double* __restrict VX = b.vx.data();
  const double* __restrict VY = b.vy.data();
  const double* __restrict VZ = b.vz.data();
  const double* __restrict WIX = b.wix.data();
  const double* __restrict WIY = b.wiy.data();
  const double* __restrict WIZ = b.wiz.data();
  const double* __restrict WJX = b.wjx.data();
  const double* __restrict WJY = b.wjy.data();
  const double* __restrict WJZ = b.wjz.data();
  double* __restrict HX = b.hx.data();
  double* __restrict HY = b.hy.data();
  double* __restrict HZ = b.hz.data();
  double* __restrict FX = b.fx.data();
  double* __restrict FY = b.fy.data();
  double* __restrict FZ = b.fz.data();
  double* __restrict QX = b.qx.data();
  double* __restrict QY = b.qy.data();
  double* __restrict QZ = b.qz.data();
  double* __restrict RCI = b.rci.data();
  double* __restrict RCJ = b.rcj.data();
  double* __restrict FN = b.fn.data();
  double* __restrict OV = b.ov.data();
  // Each iteration reads and writes only element q of distinct arrays (GCC does not take
  // __restrict on local pointers into account, hence ivdep).
#pragma GCC ivdep
  for (size_t q = 0; q < n; ++q) {
    const double dx = DX[q], dy = DY[q], dz = DZ[q];
    const double ri = RI[q], rj = RJ[q], rs = ri + rj;
    const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
    const double inv_d = 1.0 / (d > 0 ? d : 1.0);
    // Coincident centres (d = 0): an arbitrary but fixed normal, +z.
    const Vec3 nrm{d > 0 ? dx * inv_d : 0.0, d > 0 ? dy * inv_d : 0.0, d > 0 ? dz * inv_d : 1.0};
    const double delta = rs - d;
    const double rci = ri - 0.5 * delta, rcj = rj - 0.5 * delta;  // lever arms, sum = d
    const Vec3 wi{WIX[q], WIY[q], WIZ[q]}, wj{WJX[q], WJY[q], WJZ[q]};
    const Vec3 vrel = Vec3{VX[q], VY[q], VZ[q]} + cross(wi * rci + wj * rcj, nrm);
    Vec3 hist{HX[q], HY[q], HZ[q]};
    const double mi = MI[q], mj = MJ[q];
    const ContactResult res =
        contact_force<kAdhesion>(c, nrm, delta, ri * rj / rs, mi * mj / (mi + mj), vrel, hist, dt);
    HX[q] = hist.x, HY[q] = hist.y, HZ[q] = hist.z;
    const Vec3 tq = cross(nrm, res.tangential);
    FX[q] = res.force.x, FY[q] = res.force.y, FZ[q] = res.force.z;
    QX[q] = tq.x, QY[q] = tq.y, QZ[q] = tq.z;
    RCI[q] = rci, RCJ[q] = rcj;
    FN[q] = res.fn_abs;
    OV[q] = delta / (2.0 * std::min(ri, rj));
  }
  // The largest overlap, in a separate loop: a max reduction would keep the main loop
  // scalar (its NaN semantics differ from a vector max).
  double max_ov = 0;
  for (size_t q = 0; q < n; ++q) max_ov = std::max(max_ov, OV[q]);
  return max_ov;
}

SS_TARGET_CLONES double evaluate_hertz(const ContactConstants& c, double dt, PairBatch& b) {
  return evaluate<false>(c, dt, b);
}
SS_TARGET_CLONES double evaluate_jkr(const ContactConstants& c, double dt, PairBatch& b) {
  return evaluate<true>(c, dt, b);
}
// The same loops in the baseline instruction set only (SSE2 on x86-64), for comparisons with
// programs built for it: SPREADSENSE_SIMD=baseline.
double evaluate_hertz_baseline(const ContactConstants& c, double dt, PairBatch& b) {
  return evaluate<false>(c, dt, b);
}
double evaluate_jkr_baseline(const ContactConstants& c, double dt, PairBatch& b) {
  return evaluate<true>(c, dt, b);
}

bool baseline_requested() {
  static const bool baseline = [] {
    const char* v = std::getenv("SPREADSENSE_SIMD");
    return v != nullptr && std::strcmp(v, "baseline") == 0;
  }();
  return baseline;
}

}  // namespace

double evaluate_pair_batch(const ContactConstants& c, bool adhesion, double dt, PairBatch& b) {
  if (baseline_requested()) return evaluate_pair_batch_baseline(c, adhesion, dt, b);
  return adhesion ? evaluate_jkr(c, dt, b) : evaluate_hertz(c, dt, b);
}

double evaluate_pair_batch_baseline(const ContactConstants& c, bool adhesion, double dt,
                                    PairBatch& b) {
  return adhesion ? evaluate_jkr_baseline(c, dt, b) : evaluate_hertz_baseline(c, dt, b);
}

const char* pair_batch_isa() {
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(SS_NO_TARGET_CLONES)
  if (baseline_requested()) return "sse2";
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq"))
    return "avx512";
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return "avx2";
  return "sse2";
#else
  return "scalar";
#endif
}

}  // namespace ss
