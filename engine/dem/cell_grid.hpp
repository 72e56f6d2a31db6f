#pragma once
// The uniform cell grid of the engine: points binned into cells at least as large as an
// interaction distance, so that every partner of a point lies in the (at most 27) cells
// around its own. Used by the neighbour list, the set-up sort and the heap's clusters.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace ss {

class CellGrid {
 public:
  // How cell counts and coordinates are rounded on bounded axes. A periodic axis is always
  // split into floor(period / cell) equal cells (at least one). Each caller keeps the layout
  // it has always had: the order of the set-up sort, and with it every result, depends on it.
  enum class Layout {
    // The neighbour list: a bounded axis's extent (lowest to highest point) is split into
    // ceil(extent / cell) equal cells, at most max(64, 4 n) cells in all (cells widened 1.5x
    // until so). Those cells can be narrower than `cell`, so two points closer than `cell`
    // can lie two cells apart and not be neighbours. Kept as it is: the neighbour list, and
    // so results, would change with it (a fix is a change of results of its own).
    kSplitExtent,
    // The set-up sort and the heap: a bounded axis is cut into cells exactly `cell` wide
    // from its lowest point, at most 2^20 per axis (points further out share the last).
    kFixedWidth,
  };
  struct Axis {
    bool periodic = false;
    double lo = 0, length = 0;  // periodic axes: the period [lo, lo + length)
  };

  // Bins points 0..n-1 at (x[i], y[i], z[i]); on periodic axes they must lie in the period.
  CellGrid(const double* x, const double* y, const double* z, size_t n, double cell,
           const std::array<Axis, 3>& axes, Layout layout);

  // Cell of point i, as (cz * ny + cy) * nx + cx.
  int64_t cell_of(size_t i) const { return cell_of_[i]; }
  // Points of cell c, in increasing index order.
  std::span<const int32_t> points_in(int64_t c) const;
  // Every point, cell by cell (z, then y, then x), in increasing index order within a cell.
  const std::vector<int32_t>& points_by_cell() const { return items_; }
  // The distinct cells next to cell c (c included; periodic axes wrap), z outermost and x
  // innermost: at most 27, fewer on a boundary or where a periodic axis has 1 or 2 cells.
  int neighbour_cells(int64_t c, int64_t out[27]) const;

 private:
  void size_cells(const double* const pos[3], size_t n, double cell);
  int64_t coordinate(int a, double v) const;
  int neighbours_on_axis(int a, int64_t c, int64_t out[3]) const;
  void bin(size_t n);

  std::array<Axis, 3> axes_;
  Layout layout_;
  std::array<double, 3> lo_{}, len_{}, inv_cell_{};
  std::array<int64_t, 3> nc_{};
  double cell_ = 0;
  std::vector<int64_t> cell_of_;
  std::vector<int32_t> items_;
  // Dense grids index cell c's points as items_[start_[c], start_[c + 1]); sparse ones (too
  // many cells for that, only with kFixedWidth) look c up in sorted_cells_ (items_'s cells).
  std::vector<int64_t> start_;
  std::vector<int64_t> sorted_cells_;
};

}  // namespace ss
