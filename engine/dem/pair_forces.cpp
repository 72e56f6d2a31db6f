// The pair pass (pair_forces.hpp). Each chunk of whole candidate rows goes through four
// named steps: (1) detect, branch-free: every candidate's geometry is written to the batch,
// only overlapping pairs advance it; (2) gather the state the contact law needs, then clear
// the history of the chunk's candidates (contacts get theirs back in (3), the others are
// out of contact); evaluate the batch (vectorised, contact_batch.cpp); (3) store the
// contacts' history; (4) accumulate in list order, so every sum is that of a plain loop
// over the list. The steps are split by the arrays they touch so that their pointers stay
// in registers; each is a static function of this file, inlined into add_forces.
// Compiled with -fno-trapping-math (engine/CMakeLists.txt) like every kernel of engine/dem/.
#include "engine/dem/pair_forces.hpp"

#include <omp.h>

#include <algorithm>

namespace ss {

namespace {

#define SS_ALWAYS_INLINE inline __attribute__((always_inline))

// (1) Writes the candidates of rows [row, stop) to the batch, stopping after the row that
// brings it to kBatch contacts; only overlapping pairs advance it (m). Returns the next row.
SS_ALWAYS_INLINE size_t detect_contacts(const ParticleStore& p, const PeriodicBox& box,
                                        const int64_t* off, const int32_t* idx, size_t row,
                                        size_t stop, PairBatch& B, size_t& m_out) {
  int64_t* const BE = B.entry.data();
  int32_t* const BI = B.i.data();
  int32_t* const BJ = B.j.data();
  double* const BDX = B.dx.data();
  double* const BDY = B.dy.data();
  double* const BDZ = B.dz.data();
  double* const BRI = B.ri.data();
  double* const BRJ = B.rj.data();
  const double* const X = p.x.data();
  const double* const Y = p.y.data();
  const double* const Z = p.z.data();
  const double* const R = p.r.data();
  // Locals: stores to the batch could alias the box's members.
  const double px = box.period[0], py = box.period[1], pz = box.period[2];
  const double hx = box.half[0], hy = box.half[1], hz = box.half[2];
  size_t m = 0;
  for (; row < stop && m < PairForces::kBatch; ++row) {
    const double xi = X[row], yi = Y[row], zi = Z[row], ri = R[row];
    const int64_t kend = off[row + 1];
    for (int64_t k = off[row]; k < kend; ++k) {
      const int32_t j = idx[k];
      const double dx = min_image(X[j] - xi, px, hx);
      const double dy = min_image(Y[j] - yi, py, hy);
      const double dz = min_image(Z[j] - zi, pz, hz);
      const double rj = R[j], rs = ri + rj;
      BE[m] = k, BI[m] = static_cast<int32_t>(row), BJ[m] = j;
      BDX[m] = dx, BDY[m] = dy, BDZ[m] = dz, BRI[m] = ri, BRJ[m] = rj;
      m += dx * dx + dy * dy + dz * dz < rs * rs ? 1 : 0;
    }
  }
  m_out = m;
  return row;
}

// (2) Masses, relative velocities and spins of the batch's contacts.
SS_ALWAYS_INLINE void gather_motion(const ParticleStore& p, PairBatch& B, size_t m) {
  const int32_t* const BI = B.i.data();
  const int32_t* const BJ = B.j.data();
  {
    const double* const M = p.m.data();
    const double* const VX = p.vx.data();
    const double* const VY = p.vy.data();
    const double* const VZ = p.vz.data();
    double* const bm_i = B.mi.data();
    double* const bm_j = B.mj.data();
    double* const bvx = B.vx.data();
    double* const bvy = B.vy.data();
    double* const bvz = B.vz.data();
    for (size_t q = 0; q < m; ++q) {
      const size_t i = static_cast<size_t>(BI[q]), j = static_cast<size_t>(BJ[q]);
      bm_i[q] = M[i], bm_j[q] = M[j];
      bvx[q] = VX[i] - VX[j], bvy[q] = VY[i] - VY[j], bvz[q] = VZ[i] - VZ[j];
    }
  }
  const double* const WX = p.wx.data();
  const double* const WY = p.wy.data();
  const double* const WZ = p.wz.data();
  double* const b0 = B.wix.data();
  double* const b1 = B.wiy.data();
  double* const b2 = B.wiz.data();
  double* const b3 = B.wjx.data();
  double* const b4 = B.wjy.data();
  double* const b5 = B.wjz.data();
  for (size_t q = 0; q < m; ++q) {
    const size_t i = static_cast<size_t>(BI[q]), j = static_cast<size_t>(BJ[q]);
    b0[q] = WX[i], b1[q] = WY[i], b2[q] = WZ[i];
    b3[q] = WX[j], b4[q] = WY[j], b5[q] = WZ[j];
  }
}

// (2) The contacts' springs into the batch.
SS_ALWAYS_INLINE void gather_history(const double* HX, const double* HY, const double* HZ,
                                     PairBatch& B, size_t m) {
  const int64_t* const BE = B.entry.data();
  double* const b0 = B.hx.data();
  double* const b1 = B.hy.data();
  double* const b2 = B.hz.data();
  for (size_t q = 0; q < m; ++q) {
    const size_t k = static_cast<size_t>(BE[q]);
    b0[q] = HX[k], b1[q] = HY[k], b2[q] = HZ[k];
  }
}

// (3) The contacts' updated springs back to the candidates.
SS_ALWAYS_INLINE void store_history(const PairBatch& B, size_t m, double* HX, double* HY,
                                    double* HZ) {
  const int64_t* const BE = B.entry.data();
  const double* const b0 = B.hx.data();
  const double* const b1 = B.hy.data();
  const double* const b2 = B.hz.data();
  for (size_t q = 0; q < m; ++q) {
    const size_t k = static_cast<size_t>(BE[q]);
    HX[k] = b0[q], HY[k] = b1[q], HZ[k] = b2[q];
  }
}

// (4) Adds per-contact contributions to both particles of each pair, in list order: on_i(q)
// is summed over the contacts of a row and then added to particle i (as a plain loop over
// the list with a per-row accumulator does), on_j(q) is added to particle j at once.
template <class OnI, class OnJ>
SS_ALWAYS_INLINE void accumulate_rows(size_t m, const int32_t* BI, const int32_t* BJ, double* ax,
                                      double* ay, double* az, OnI&& on_i, OnJ&& on_j) {
  int32_t cur = -1;
  double sx = 0, sy = 0, sz = 0;
  for (size_t q = 0; q < m; ++q) {
    if (BI[q] != cur) {
      if (cur >= 0) ax[cur] += sx, ay[cur] += sy, az[cur] += sz;
      cur = BI[q], sx = 0, sy = 0, sz = 0;
    }
    const Vec3 a = on_i(q);
    sx += a.x, sy += a.y, sz += a.z;
    const Vec3 b = on_j(q);
    const int32_t j = BJ[q];
    ax[j] += b.x, ay[j] += b.y, az[j] += b.z;
  }
  if (cur >= 0) ax[cur] += sx, ay[cur] += sy, az[cur] += sz;
}

// (4) Rolling capacity mu_ro |F_n| R of each contact, on both particles, in list order.
SS_ALWAYS_INLINE void accumulate_rolling(const PairBatch& B, size_t m, double mu_ro, double* rl) {
  const int32_t* const BI = B.i.data();
  const int32_t* const BJ = B.j.data();
  const double* const bfn = B.fn.data();
  const double* const bri = B.ri.data();
  const double* const brj = B.rj.data();
  int32_t cur = -1;
  double rolli = 0;
  for (size_t q = 0; q < m; ++q) {
    if (BI[q] != cur) {
      if (cur >= 0) rl[cur] += rolli;
      cur = BI[q], rolli = 0;
    }
    rolli += mu_ro * bfn[q] * bri[q];
    rl[BJ[q]] += mu_ro * bfn[q] * brj[q];
  }
  if (cur >= 0) rl[cur] += rolli;
}

// (4) Forces (+F on i, -F on j), torques ((n x F_t) times each lever arm) and, with
// kRolling, rolling capacities of the batch.
template <bool kRolling>
SS_ALWAYS_INLINE void accumulate_loads(const PairBatch& B, size_t m, double mu_ro,
                                       const LoadPointers& out) {
  const int32_t* const BI = B.i.data();
  const int32_t* const BJ = B.j.data();
  const double* const bfx = B.fx.data();
  const double* const bfy = B.fy.data();
  const double* const bfz = B.fz.data();
  accumulate_rows(
      m, BI, BJ, out.fx, out.fy, out.fz,
      [&](size_t q) {
        return Vec3{bfx[q], bfy[q], bfz[q]};
      },
      [&](size_t q) {
        return Vec3{-bfx[q], -bfy[q], -bfz[q]};
      });
  const double* const bqx = B.qx.data();
  const double* const bqy = B.qy.data();
  const double* const bqz = B.qz.data();
  const double* const brci = B.rci.data();
  const double* const brcj = B.rcj.data();
  accumulate_rows(
      m, BI, BJ, out.tx, out.ty, out.tz,
      [&](size_t q) {
        return Vec3{bqx[q], bqy[q], bqz[q]} * brci[q];
      },
      [&](size_t q) {
        return Vec3{bqx[q] * brcj[q], bqy[q] * brcj[q], bqz[q] * brcj[q]};
      });
  if constexpr (kRolling) accumulate_rolling(B, m, mu_ro, out.roll);
}

}  // namespace

void PairForces::reset_buffers(size_t n, int threads) {
  buffers_.assign(static_cast<size_t>(threads), LoadBuffer{});
  resize_buffers(n);
}

void PairForces::resize_buffers(size_t n) {
  for (size_t t = 1; t < buffers_.size(); ++t) buffers_[t].assign_zeros(n);
}

void PairForces::plan(const ContactCandidates& candidates, int64_t longest_row, int nt,
                      int threads) {
  const std::vector<int64_t>& off = candidates.offsets();
  const std::vector<int32_t>& idx = candidates.partners();
  const size_t n = off.size() - 1;
  // A batch takes whole rows until it holds kBatch contacts: room for one more row.
  batches_.resize(static_cast<size_t>(threads));
  for (auto& pb : batches_)
    if (pb.capacity() < kBatch + static_cast<size_t>(longest_row))
      pb.resize(kBatch + static_cast<size_t>(longest_row));
  // Thread blocks of rows with equal numbers of candidates (the pair work), not equal
  // numbers of rows: the top of a bed has fewer contacts than its bulk.
  row_split_.assign(static_cast<size_t>(nt) + 1, n);
  row_split_[0] = 0;
  const int64_t total = off[n];
  for (size_t q = 1; q < static_cast<size_t>(nt); ++q) {
    const int64_t target = total * static_cast<int64_t>(q) / nt;
    const auto at = std::lower_bound(off.begin(), off.end(), target) - off.begin();
    row_split_[q] = std::clamp(static_cast<size_t>(at), row_split_[q - 1], n);
  }
  // Per thread: the first row whose particles no lower thread's rows reach, and the end of
  // the span its buffered rows write (both from the largest j of each row; rows are sorted).
  direct_from_.assign(static_cast<size_t>(nt), 0);
  buffer_end_.assign(static_cast<size_t>(nt), 0);
  auto row_reach = [&](size_t i) {
    return off[i + 1] > off[i] ? static_cast<size_t>(idx[static_cast<size_t>(off[i + 1] - 1)]) + 1
                               : i + 1;
  };
  size_t reach = 0;  // one past the largest particle the rows so far write
  for (size_t q = 0; q < static_cast<size_t>(nt); ++q) {
    const size_t lo = row_split_[q], hi = row_split_[q + 1];
    const size_t d = q == 0 ? 0 : std::min(std::max(lo, reach), hi);
    direct_from_[q] = d;
    size_t end = lo;
    for (size_t i = lo; i < d; ++i) end = std::max(end, row_reach(i));
    buffer_end_[q] = end;
    for (size_t i = lo; i < hi; ++i) reach = std::max(reach, row_reach(i));
  }
}

template <bool kRolling>
void PairForces::clear_loads(int t, ParticleStore& p) {
  const size_t tq = static_cast<size_t>(t);
  if (t > 0) {
    const LoadPointers b = LoadPointers::of(buffers_[tq]);
    const size_t lo = row_split_[tq], hi = buffer_end_[tq];
#define SS_ZERO_SPAN(type, name)                            \
  if constexpr (load_in_use<kRolling>(&LoadPointers::name)) \
    std::fill(b.name + lo, b.name + hi, 0.0);
    SS_PARTICLE_LOADS(SS_ZERO_SPAN)
#undef SS_ZERO_SPAN
  }
  const LoadPointers a = LoadPointers::of(p);
  const size_t n = p.size();
#pragma omp for schedule(static)
  for (size_t i = 0; i < n; ++i) {
#define SS_ZERO_LOAD(type, name) \
  if constexpr (load_in_use<kRolling>(&LoadPointers::name)) a.name[i] = 0.0;
    SS_PARTICLE_LOADS(SS_ZERO_LOAD)
#undef SS_ZERO_LOAD
  }
}

template <bool kAdhesion, bool kRolling>
PairTally PairForces::add_forces(int t, ParticleStore& p, ContactCandidates& candidates,
                                 const ContactConstants& cc, const PeriodicBox& box, double dt) {
  const size_t tq = static_cast<size_t>(t);
  PairBatch& B = batches_[tq];
  const LoadPointers direct = LoadPointers::of(p), buffered = LoadPointers::of(buffers_[tq]);
  const int64_t* const off = candidates.offsets().data();
  const int32_t* const idx = candidates.partners().data();
  double* const HX = candidates.hx();
  double* const HY = candidates.hy();
  double* const HZ = candidates.hz();
  const size_t row_end = row_split_[tq + 1], direct_from = direct_from_[tq];
  PairTally tally;
  size_t row = row_split_[tq];
  while (row < row_end) {
    const int64_t first_entry = off[row];
    const LoadPointers& out = row >= direct_from ? direct : buffered;
    const size_t stop = row < direct_from ? std::min(row_end, direct_from) : row_end;
    size_t m = 0;
    row = detect_contacts(p, box, off, idx, row, stop, B, m);
    const int64_t last_entry = off[row];
    B.n = m;
    gather_motion(p, B, m);
    gather_history(HX, HY, HZ, B, m);
    std::fill(HX + first_entry, HX + last_entry, 0.0);
    std::fill(HY + first_entry, HY + last_entry, 0.0);
    std::fill(HZ + first_entry, HZ + last_entry, 0.0);
    tally.max_overlap = std::max(tally.max_overlap, evaluate_pair_batch(cc, kAdhesion, dt, B));
    tally.contacts += m;
    store_history(B, m, HX, HY, HZ);
    accumulate_loads<kRolling>(B, m, cc.mu_ro, out);
  }
  return tally;
}

template <bool kRolling>
void PairForces::collect_loads(int nt, ParticleStore& p, double g) {
  const size_t n = p.size();
  if (nt == 1) {
    for (size_t i = 0; i < n; ++i) p.fz[i] -= p.m[i] * g;
    return;
  }
#pragma omp barrier
#pragma omp for schedule(static)
  for (size_t i = 0; i < n; ++i) {
    for (size_t q = 1; q < static_cast<size_t>(nt); ++q) {
      if (i < row_split_[q] || i >= buffer_end_[q]) continue;
      const LoadBuffer& b = buffers_[q];
#define SS_ADD_LOAD(type, name) \
  if constexpr (load_in_use<kRolling>(&LoadPointers::name)) p.name[i] += b.name[i];
      SS_PARTICLE_LOADS(SS_ADD_LOAD)
#undef SS_ADD_LOAD
    }
    p.fz[i] -= p.m[i] * g;
  }
}

size_t PairForces::bytes() const {
  size_t b = 0;
  for (const auto& tb : buffers_) b += tb.bytes();
  for (const auto& pb : batches_) b += pb.bytes();
  return b;
}

#define SS_INSTANTIATE_PAIR_PASS(kAdhesion, kRolling)                                       \
  template PairTally PairForces::add_forces<kAdhesion, kRolling>(                           \
      int, ParticleStore&, ContactCandidates&, const ContactConstants&, const PeriodicBox&, \
      double);
SS_INSTANTIATE_PAIR_PASS(false, false)
SS_INSTANTIATE_PAIR_PASS(false, true)
SS_INSTANTIATE_PAIR_PASS(true, false)
SS_INSTANTIATE_PAIR_PASS(true, true)
template void PairForces::clear_loads<false>(int, ParticleStore&);
template void PairForces::clear_loads<true>(int, ParticleStore&);
template void PairForces::collect_loads<false>(int, ParticleStore&, double);
template void PairForces::collect_loads<true>(int, ParticleStore&, double);

}  // namespace ss
