#pragma once
// Particle-particle contacts evaluated in batches (the inner loop of System::forces).
//
// The force loop runs in three passes over a chunk of neighbour-list rows:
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

#include "engine/contact_law.hpp"

namespace ss {

// Structure-of-arrays batch of particle-particle contacts (pair i < j).
struct PairBatch {
  size_t n = 0;  // contacts in the batch
  // Inputs (pass 1 and the gather before pass 2).
  std::vector<int64_t> entry;         // neighbour-list entry k (for the history write-back)
  std::vector<int32_t> i, j;
  std::vector<double> dx, dy, dz;     // x_j - x_i, minimum image
  std::vector<double> ri, rj, mi, mj;
  std::vector<double> vx, vy, vz;     // v_i - v_j
  std::vector<double> wix, wiy, wiz, wjx, wjy, wjz;
  std::vector<double> hx, hy, hz;     // tangential spring: in, then updated
  // Outputs.
  std::vector<double> fx, fy, fz;     // force on i
  std::vector<double> qx, qy, qz;     // n x F_t: torque on i is q * rci, on j q * rcj
  std::vector<double> rci, rcj;       // lever arms (centre to contact point), rci + rcj = d
  std::vector<double> fn;             // |F_n| (rolling capacity)
  std::vector<double> ov;             // overlap ratio delta / (2 min(R_i, R_j))

  void resize(size_t capacity);
  size_t capacity() const { return dx.size(); }
  size_t bytes() const;
};

// Evaluates contacts [0, b.n) of the batch. Returns the largest overlap ratio
// delta / (2 min(R_i, R_j)) among them (0 for an empty batch).
double evaluate_pair_batch(const ContactConstants& c, bool adhesion, double dt, PairBatch& b);
// The same in the baseline instruction set, whatever the CPU offers.
double evaluate_pair_batch_baseline(const ContactConstants& c, bool adhesion, double dt, PairBatch& b);

// Which vector instruction set the batch kernel uses on this CPU ("avx512", "avx2", "sse2"
// or "scalar"): reported in run timings. The environment variable SPREADSENSE_SIMD=baseline
// makes it use the baseline version (SSE2 on x86-64) whatever the CPU offers; results are
// the same bits either way.
const char* pair_batch_isa();

}  // namespace ss
