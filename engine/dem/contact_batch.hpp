#pragma once
// Particle-particle contacts evaluated in batches (the inner loop of the pair pass,
// pair_forces.cpp).
//
// The force loop runs in three passes over a chunk of candidate-list rows:
//  1. detection: for every list entry, is the pair overlapping? Branch-free: contacts are
//     appended to the batch with their separation, non-contacts have their history cleared;
//  2. evaluation (this file): the contact law of contact_law.hpp for every contact of the
//     batch, on contiguous arrays, so the compiler vectorises it (SSE2, AVX2 or AVX-512
//     clones chosen at run time for the CPU);
//  3. accumulation: forces and torques added to both particles in list order.
// Splitting the loop removes the unpredictable "in contact?" branch from the expensive
// path and lets several contacts share each vector square root and division.
//
// Results do not depend on the vector width: every operation is an IEEE add, multiply,
// divide, square root or select, each correctly rounded lane by lane, and the engine is
// compiled with -ffp-contract=off (no fused multiply-add), so the SSE2, AVX2 and AVX-512
// versions give the same bits as the scalar wall kernel's formula.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/dem/contact_law.hpp"

namespace ss {

// The arrays of a batch, one element per contact: X(element type, name).
// Inputs (detection and the gather before evaluation): the candidate-list entry k (for the
// history write-back), i < j, x_j - x_i (minimum image), radii, masses, v_i - v_j, both
// angular velocities, and the tangential spring (read, then updated in place).
// Outputs: the force on i, q = n x F_t (the torque is q rci on i and q rcj on j), the lever
// arms from the centres to the contact point (rci + rcj = d), |F_n| (rolling capacity) and
// the overlap ratio delta / (2 min(R_i, R_j)).
// clang-format off
#define SS_PAIR_BATCH_ARRAYS(X)                             \
  X(int64_t, entry) X(int32_t, i) X(int32_t, j)             \
  X(double, dx) X(double, dy) X(double, dz)                 \
  X(double, ri) X(double, rj) X(double, mi) X(double, mj)   \
  X(double, vx) X(double, vy) X(double, vz)                 \
  X(double, wix) X(double, wiy) X(double, wiz)              \
  X(double, wjx) X(double, wjy) X(double, wjz)              \
  X(double, hx) X(double, hy) X(double, hz)                 \
  X(double, fx) X(double, fy) X(double, fz)                 \
  X(double, qx) X(double, qy) X(double, qz)                 \
  X(double, rci) X(double, rcj) X(double, fn) X(double, ov)
// clang-format on

#define SS_DECLARE_BATCH_ARRAY(type, name) std::vector<type> name;
#define SS_BATCH_ELEMENT_BYTES(type, name) +sizeof(type)

// Structure-of-arrays batch of particle-particle contacts (pair i < j).
struct PairBatch {
  size_t n = 0;  // contacts in the batch
  SS_PAIR_BATCH_ARRAYS(SS_DECLARE_BATCH_ARRAY)

  static constexpr size_t kBytesPerContact = 0 SS_PAIR_BATCH_ARRAYS(SS_BATCH_ELEMENT_BYTES);
  template <class F>
  void for_each(F&& f) {
#define SS_VISIT_BATCH_ARRAY(type, name) f(name);
    SS_PAIR_BATCH_ARRAYS(SS_VISIT_BATCH_ARRAY)
#undef SS_VISIT_BATCH_ARRAY
  }
  void resize(size_t capacity) {
    for_each([&](auto& v) { v.resize(capacity); });
  }
  size_t capacity() const { return dx.size(); }
  size_t bytes() const { return capacity() * kBytesPerContact; }
};

#undef SS_DECLARE_BATCH_ARRAY
#undef SS_BATCH_ELEMENT_BYTES

// Evaluates contacts [0, b.n) of the batch. Returns the largest overlap ratio
// delta / (2 min(R_i, R_j)) among them (0 for an empty batch).
double evaluate_pair_batch(const ContactConstants& c, bool adhesion, double dt, PairBatch& b);
// The same in the baseline instruction set, whatever the CPU offers.
double evaluate_pair_batch_baseline(const ContactConstants& c, bool adhesion, double dt,
                                    PairBatch& b);

// Which vector instruction set the batch kernel uses on this CPU ("avx512", "avx2", "sse2"
// or "scalar"): reported in run timings. The environment variable SPREADSENSE_SIMD=baseline
// makes it use the baseline version (SSE2 on x86-64) whatever the CPU offers; results are
// the same bits either way.
const char* pair_batch_isa();

}  // namespace ss
