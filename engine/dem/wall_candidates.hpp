#pragma once
// Wall contact candidates: per wall, the particles within skin of it at the last list build
// (sorted) with their tangential history, and the walls' positions and activity at that
// build (a wall that moved or was switched on or off may call for a rebuild).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/dem/box_wall.hpp"
#include "engine/dem/particle_store.hpp"

namespace ss {

// One wall's candidates.
struct WallList {
  std::vector<int32_t> index;
  std::vector<double> hx, hy, hz;
};

class WallCandidates {
 public:
  // No candidates for `walls` walls.
  void reset(size_t walls) { lists_.assign(walls, WallList{}); }
  // The particles within skin of each active wall, history carried over; records the
  // walls' positions and activity.
  void build(const std::vector<BoxWall>& walls, const ParticleStore& p, double skin);
  // After a removal: particles renumbered by new_index (-1: removed), history kept.
  void remap(const std::vector<int64_t>& new_index);
  // How far any active wall moved since the build; +inf when one was switched on or off.
  double largest_move(const std::vector<BoxWall>& walls) const;

  WallList& operator[](size_t w) { return lists_[w]; }
  const WallList& operator[](size_t w) const { return lists_[w]; }
  size_t size() const { return lists_.size(); }
  size_t bytes() const;

  // Every wall's candidates and history for a checkpoint (see NeighbourList::state_fields).
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a.size_of(s.lists_);
    for (auto& wl : s.lists_) a(wl.index, wl.hx, wl.hy, wl.hz);
    a(s.pos0_, s.active0_);
  }

 private:
  std::vector<WallList> lists_;
  std::vector<Vec3> pos0_;        // wall lo corner at the last build
  std::vector<uint8_t> active0_;  // wall activity at the last build
};

}  // namespace ss
