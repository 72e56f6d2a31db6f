// Building and remapping the wall contact candidates (wall_candidates.hpp).
#include "engine/dem/wall_candidates.hpp"

#include <algorithm>

#include "engine/dem/domain.hpp"

namespace ss {

void WallCandidates::build(const std::vector<BoxWall>& walls, const ParticleStore& p, double skin) {
  const size_t n = p.size();
  pos0_.assign(walls.size(), Vec3{});
  for (size_t w = 0; w < walls.size(); ++w) {
    WallList fresh;
    const WallList& old = lists_[w];
    pos0_[w] = walls[w].lo;
    if (walls[w].active) {
      size_t a = 0;
      for (size_t i = 0; i < n; ++i) {
        Vec3 nrm;
        const double dist = box_contact(walls[w].lo, walls[w].hi, {p.x[i], p.y[i], p.z[i]}, nrm);
        if (dist >= p.r[i] + skin) continue;
        fresh.index.push_back(static_cast<int32_t>(i));
        while (a < old.index.size() && old.index[a] < static_cast<int32_t>(i)) ++a;
        const bool keep = a < old.index.size() && old.index[a] == static_cast<int32_t>(i);
        fresh.hx.push_back(keep ? old.hx[a] : 0.0);
        fresh.hy.push_back(keep ? old.hy[a] : 0.0);
        fresh.hz.push_back(keep ? old.hz[a] : 0.0);
      }
    }
    lists_[w] = std::move(fresh);
  }
  active0_.assign(walls.size(), 0);
  for (size_t w = 0; w < walls.size(); ++w) active0_[w] = walls[w].active;
}

void WallCandidates::remap(const std::vector<int64_t>& new_index) {
  for (auto& wl : lists_) {
    WallList fresh;
    for (size_t k = 0; k < wl.index.size(); ++k) {
      const int64_t j = new_index[static_cast<size_t>(wl.index[k])];
      if (j < 0) continue;
      fresh.index.push_back(static_cast<int32_t>(j));
      fresh.hx.push_back(wl.hx[k]), fresh.hy.push_back(wl.hy[k]), fresh.hz.push_back(wl.hz[k]);
    }
    wl = std::move(fresh);
  }
}

double WallCandidates::largest_move(const std::vector<BoxWall>& walls) const {
  double moved = 0;
  for (size_t w = 0; w < walls.size(); ++w) {
    if (static_cast<bool>(active0_[w]) != walls[w].active) return kInf;
    if (!walls[w].active) continue;
    moved = std::max(moved, norm(walls[w].lo - pos0_[w]));
  }
  return moved;
}

size_t WallCandidates::bytes() const {
  size_t b = 0;
  for (const auto& wl : lists_)
    b += wl.index.capacity() * sizeof(int32_t) +
         (wl.hx.capacity() + wl.hy.capacity() + wl.hz.capacity()) * sizeof(double);
  return b;
}

}  // namespace ss
