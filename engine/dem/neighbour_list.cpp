// Building the Verlet neighbour list (neighbour_list.hpp) over the cell grid.
#include "engine/dem/neighbour_list.hpp"

#include <algorithm>

#include "engine/dem/cell_grid.hpp"
#include "engine/dem/thread_team.hpp"

namespace ss {

namespace {

// Cells of the size of the largest pair cutoff 2 R_max + skin, in the kSplitExtent layout
// the list has always used (see cell_grid.hpp about its bounded axes).
CellGrid list_grid(const ParticleStore& p, const Domain& domain, const PeriodicBox& box,
                   double skin) {
  double rmax = 0;
  for (double r : p.r) rmax = std::max(rmax, r);
  std::array<CellGrid::Axis, 3> axes;
  for (int a = 0; a < 3; ++a)
    if (domain.periodic[a]) axes[a] = {true, domain.lo[a], box.period[a]};
  return CellGrid(p.x.data(), p.y.data(), p.z.data(), p.size(), std::max(2.0 * rmax + skin, 1e-12),
                  axes, CellGrid::Layout::kSplitExtent);
}

// Row i of the half list: every j > i in the cells around i's closer than R_i + R_j + skin,
// sorted.
void find_partners(const ParticleStore& p, const PeriodicBox& box, const CellGrid& grid,
                   double skin, size_t i, std::vector<int32_t>& out) {
  out.clear();
  int64_t cells[27];
  const int nc = grid.neighbour_cells(grid.cell_of(i), cells);
  for (int c = 0; c < nc; ++c)
    for (const int32_t j : grid.points_in(cells[c])) {
      if (static_cast<size_t>(j) <= i) continue;
      const Vec3 d = box.separation(p, i, static_cast<size_t>(j));
      const double cut = p.r[i] + p.r[static_cast<size_t>(j)] + skin;
      if (dot(d, d) < cut * cut) out.push_back(j);
    }
  std::sort(out.begin(), out.end());
}

}  // namespace

void NeighbourList::build(const ParticleStore& p, const Domain& domain, const PeriodicBox& box,
                          double skin, int threads) {
  const size_t n = p.size();
  const int nt = threads_for(n, threads);
  const CellGrid grid = list_grid(p, domain, box, skin);
  // Each thread fills a contiguous block of rows, then blocks are concatenated in order, so
  // the list (and every sum over it) is the same for a given thread count.
  std::vector<int64_t> counts(n, 0);
  std::vector<std::vector<int32_t>> blocks(static_cast<size_t>(nt));
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    const RowBlock rows = row_block(n, t, nt);
    auto& out = blocks[static_cast<size_t>(t)];
    std::vector<int32_t> local;
    for (size_t i = rows.begin; i < rows.end; ++i) {
      find_partners(p, box, grid, skin, i, local);
      counts[i] = static_cast<int64_t>(local.size());
      out.insert(out.end(), local.begin(), local.end());
    }
  });
  std::vector<int64_t> off(n + 1, 0);
  for (size_t i = 0; i < n; ++i) off[i + 1] = off[i] + counts[i];
  std::vector<int32_t> idx;
  idx.reserve(static_cast<size_t>(off[n]));
  for (auto& blk : blocks) idx.insert(idx.end(), blk.begin(), blk.end());
  offset_ = std::move(off);
  index_ = std::move(idx);
  x0_ = p.x, y0_ = p.y, z0_ = p.z;
  max_disp_ = 0;
  ++builds_;
}

void NeighbourList::clear(size_t n) {
  offset_.assign(n + 1, 0);
  index_.clear();
}

size_t NeighbourList::bytes() const {
  size_t b = 0;
  for (const auto* v : {&x0_, &y0_, &z0_}) b += v->capacity() * sizeof(double);
  return b + offset_.capacity() * sizeof(int64_t) + index_.capacity() * sizeof(int32_t);
}

}  // namespace ss
