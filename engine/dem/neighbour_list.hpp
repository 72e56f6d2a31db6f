#pragma once
// The Verlet neighbour list: a half list in CSR form of the pairs (i, j > i) closer than
// R_i + R_j + skin at the last build, with the positions of that build, from which the
// step tracks how far particles have moved (the list is valid until that reaches skin / 2).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/dem/domain.hpp"
#include "engine/dem/particle_store.hpp"

namespace ss {

class NeighbourList {
 public:
  // Rebuilds the list from the particles' positions (cell grid, one block of rows per
  // thread) and takes them as the new reference positions.
  void build(const ParticleStore& p, const Domain& domain, const PeriodicBox& box, double skin,
             int threads);
  // An empty list for n particles (until the next build).
  void clear(size_t n);

  const std::vector<int64_t>& offsets() const {
    return offset_;
  }  // row i: [offsets[i], offsets[i+1])
  const std::vector<int32_t>& partners() const {
    return index_;
  }  // j of each entry, sorted per row
  size_t entries() const { return index_.size(); }
  int64_t builds() const { return builds_; }

  // Positions at the last build.
  const double* x0() const { return x0_.data(); }
  const double* y0() const { return y0_.data(); }
  const double* z0() const { return z0_.data(); }
  // The largest displacement of any particle since the last build (set by each step).
  double max_displacement() const { return max_disp_; }
  void set_max_displacement(double d) { max_disp_ = d; }

  size_t bytes() const;

  // The list's state for a checkpoint, for either direction of the archive
  // (engine/dem/checkpoint.hpp); `Self` is const when saving.
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.offset_, s.index_, s.x0_, s.y0_, s.z0_, s.max_disp_, s.builds_);
  }

 private:
  std::vector<int64_t> offset_;
  std::vector<int32_t> index_;
  std::vector<double> x0_, y0_, z0_;
  double max_disp_ = 0;
  int64_t builds_ = 0;
};

}  // namespace ss
