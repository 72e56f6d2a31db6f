#pragma once
// Contact candidates: the entries of the neighbour list closer than R_i + R_j + margin
// (margin = candidate_margin x skin), with the tangential history xi of each pair. They are
// filtered again whenever the particles may have moved margin / 2 since the last filter
// (bounded by the sum of the largest step displacements), and at every list build. Every
// overlapping pair is a candidate, so the force pass scans these instead of the whole list:
// in a resting bed that is a fraction of the entries. A pair out of the candidates is out of
// contact and has no history.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/dem/domain.hpp"
#include "engine/dem/neighbour_list.hpp"
#include "engine/dem/particle_store.hpp"

namespace ss {

class ContactCandidates {
 public:
  void set_margin(double margin) { margin_ = margin; }
  double margin() const { return margin_; }
  // No candidates (before the first filter).
  void clear();

  // Filters the list's entries; history carries over from the previous candidates (a pair
  // no longer a candidate is out of contact now, its gap exceeds the margin, so its history
  // ends). Returns the longest row.
  int64_t filter(const NeighbourList& list, const ParticleStore& p, const PeriodicBox& box,
                 int threads);
  // After a removal: the rows of the particles kept, renumbered by new_index (-1: removed;
  // monotonic, so rows stay sorted), with their history.
  void remap(const std::vector<int64_t>& new_index, size_t kept);

  // The step's bound on any particle's displacement since the last filter.
  void add_motion(double bound) { moved_ += bound; }
  // True once the particles may have moved margin / 2 since the last filter.
  bool stale() const { return 2.0 * moved_ > 0.999 * margin_; }

  const std::vector<int64_t>& offsets() const { return offset_; }
  const std::vector<int32_t>& partners() const { return index_; }
  size_t pairs() const { return index_.size(); }
  int64_t filters() const { return filters_; }
  // Tangential springs, one per candidate (the pair pass reads and writes them).
  double* hx() { return hx_.data(); }
  double* hy() { return hy_.data(); }
  double* hz() { return hz_.data(); }
  double hx(size_t k) const { return hx_[k]; }
  double hy(size_t k) const { return hy_[k]; }
  double hz(size_t k) const { return hz_[k]; }

  size_t bytes() const;

  // The candidates and their history for a checkpoint (see NeighbourList::state_fields).
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.offset_, s.index_, s.hx_, s.hy_, s.hz_, s.margin_, s.moved_, s.filters_);
  }

 private:
  std::vector<int64_t> offset_;
  std::vector<int32_t> index_;
  std::vector<double> hx_, hy_, hz_;
  double margin_ = 0;  // m
  double moved_ = 0;   // bound on any particle's displacement since the last filter
  int64_t filters_ = 0;
};

}  // namespace ss
