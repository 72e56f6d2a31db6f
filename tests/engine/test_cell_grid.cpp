// The engine's one cell grid (engine/dem/cell_grid.hpp): every point binned once, and every
// pair closer than the cell size found in neighbouring cells, against a brute-force search.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>
#include <vector>

#include "engine/dem/cell_grid.hpp"
#include "engine/util/rng.hpp"

using namespace ss;

namespace {

struct Cloud {
  std::vector<double> x, y, z;
};

Cloud random_cloud(size_t n, double lx, double ly, double lz, std::uint64_t seed) {
  Rng rng = Rng::for_scene(seed);
  Cloud c;
  for (size_t i = 0; i < n; ++i) {
    c.x.push_back(rng.uniform() * lx);
    c.y.push_back(rng.uniform() * ly);
    c.z.push_back(rng.uniform() * lz);
  }
  return c;
}

// Pairs i < j closer than `cut`, with the minimum image on periodic axes.
std::set<std::pair<int, int>> brute_force_pairs(const Cloud& c, double cut,
                                                const std::array<CellGrid::Axis, 3>& axes) {
  std::set<std::pair<int, int>> out;
  const std::vector<double>* pos[3] = {&c.x, &c.y, &c.z};
  for (size_t i = 0; i < c.x.size(); ++i)
    for (size_t j = i + 1; j < c.x.size(); ++j) {
      double d2 = 0;
      for (int a = 0; a < 3; ++a) {
        double d = (*pos[a])[i] - (*pos[a])[j];
        if (axes[a].periodic) d -= axes[a].length * std::round(d / axes[a].length);
        d2 += d * d;
      }
      if (d2 < cut * cut) out.emplace(static_cast<int>(i), static_cast<int>(j));
    }
  return out;
}

// Pairs i < j whose cells are neighbours in the grid.
std::set<std::pair<int, int>> grid_pairs(const CellGrid& g, size_t n) {
  std::set<std::pair<int, int>> out;
  int64_t cells[27];
  for (size_t i = 0; i < n; ++i) {
    const int k = g.neighbour_cells(g.cell_of(i), cells);
    for (int c = 0; c < k; ++c)
      for (int32_t j : g.points_in(cells[c]))
        if (static_cast<size_t>(j) > i) out.emplace(static_cast<int>(i), j);
  }
  return out;
}

}  // namespace

TEST(CellGrid, FixedWidthFindsEveryPairCloserThanTheCell) {
  const Cloud c = random_cloud(600, 1.0, 0.5, 0.3, 11);
  const double cell = 0.07;
  const std::array<CellGrid::Axis, 3> axes{};  // all bounded
  const CellGrid g(c.x.data(), c.y.data(), c.z.data(), c.x.size(), cell, axes,
                   CellGrid::Layout::kFixedWidth);
  const auto close = brute_force_pairs(c, cell, axes);
  const auto found = grid_pairs(g, c.x.size());
  ASSERT_GT(close.size(), 100u);
  for (const auto& p : close) EXPECT_TRUE(found.count(p)) << p.first << " " << p.second;
}

TEST(CellGrid, PeriodicAxisWrapsTheNeighbourCells) {
  // Periods that are not multiples of the cell: floor(period / cell) cells, each at least a
  // cell wide, in both layouts, so pairs across the seams are found too. (Bounded axes of the
  // kSplitExtent layout can have cells narrower than the cell size: see cell_grid.hpp.)
  const double ly = 0.43;
  Cloud c = random_cloud(500, 1.0, ly, 0.3, 5);
  const double cell = 0.06;
  const std::array<CellGrid::Axis, 3> axes{
      CellGrid::Axis{true, 0.0, 1.0}, CellGrid::Axis{true, 0.0, ly}, CellGrid::Axis{true, 0.0, 0.3}};
  for (const auto layout : {CellGrid::Layout::kFixedWidth, CellGrid::Layout::kSplitExtent}) {
    const CellGrid g(c.x.data(), c.y.data(), c.z.data(), c.x.size(), cell, axes, layout);
    const auto close = brute_force_pairs(c, cell, axes);
    const auto found = grid_pairs(g, c.x.size());
    size_t across_seam = 0;
    for (const auto& p : close) {
      EXPECT_TRUE(found.count(p)) << p.first << " " << p.second;
      across_seam += std::fabs(c.y[p.first] - c.y[p.second]) > 0.5 * ly;
    }
    EXPECT_GT(across_seam, 3u);  // the y seam is exercised
  }
}

TEST(CellGrid, EveryPointIsBinnedOnceInIndexOrderWithinItsCell) {
  const Cloud c = random_cloud(400, 0.8, 0.8, 0.8, 3);
  for (const auto layout : {CellGrid::Layout::kFixedWidth, CellGrid::Layout::kSplitExtent}) {
    const CellGrid g(c.x.data(), c.y.data(), c.z.data(), c.x.size(), 0.1, {}, layout);
    std::vector<int32_t> all = g.points_by_cell();
    ASSERT_EQ(all.size(), c.x.size());
    for (size_t i = 0; i < c.x.size(); ++i) {
      const auto in = g.points_in(g.cell_of(i));
      EXPECT_TRUE(std::find(in.begin(), in.end(), static_cast<int32_t>(i)) != in.end());
      EXPECT_TRUE(std::is_sorted(in.begin(), in.end()));
    }
    std::sort(all.begin(), all.end());
    for (size_t i = 0; i < all.size(); ++i) EXPECT_EQ(all[i], static_cast<int32_t>(i));
  }
}

TEST(CellGrid, NeighbourCellsAreDistinctAndIncludeTheCellItself) {
  // A periodic axis with two cells would list the same neighbour twice without the check.
  const Cloud c = random_cloud(50, 0.3, 0.25, 0.3, 9);
  std::array<CellGrid::Axis, 3> axes{};
  axes[1] = {true, 0.0, 0.25};
  const CellGrid g(c.x.data(), c.y.data(), c.z.data(), c.x.size(), 0.1, axes,
                   CellGrid::Layout::kFixedWidth);
  int64_t cells[27];
  for (size_t i = 0; i < c.x.size(); ++i) {
    const int k = g.neighbour_cells(g.cell_of(i), cells);
    const std::set<int64_t> distinct(cells, cells + k);
    EXPECT_EQ(distinct.size(), static_cast<size_t>(k));
    EXPECT_TRUE(distinct.count(g.cell_of(i)));
  }
}
