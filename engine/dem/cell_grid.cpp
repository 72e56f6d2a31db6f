// The uniform cell grid (cell_grid.hpp): cell sizes per layout, binning by counting sort
// (or, for grids with too many cells to index densely, a stable sort by cell).
#include "engine/dem/cell_grid.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

namespace ss {

namespace {
constexpr int64_t kMaxCellsPerAxis = int64_t{1} << 20;

// floor(v) for v >= 0 as a cell index, at most kMaxCellsPerAxis; NaN gives 0.
int64_t fixed_width_index(double v) {
  if (!(v >= 0)) return 0;
  return v < static_cast<double>(kMaxCellsPerAxis) ? static_cast<int64_t>(v) : kMaxCellsPerAxis;
}
}  // namespace

CellGrid::CellGrid(const double* x, const double* y, const double* z, size_t n, double cell,
                   const std::array<Axis, 3>& axes, Layout layout)
    : axes_(axes), layout_(layout), cell_(cell) {
  const double* const pos[3] = {x, y, z};
  size_cells(pos, n, cell);
  cell_of_.resize(n);
  for (size_t i = 0; i < n; ++i)
    cell_of_[i] =
        (coordinate(2, z[i]) * nc_[1] + coordinate(1, y[i])) * nc_[0] + coordinate(0, x[i]);
  bin(n);
}

void CellGrid::size_cells(const double* const pos[3], size_t n, double cell) {
  for (int a = 0; a < 3; ++a) {
    if (axes_[a].periodic) {
      lo_[a] = axes_[a].lo;
      len_[a] = axes_[a].length;
    } else if (n > 0) {
      const auto [mn, mx] = std::minmax_element(pos[a], pos[a] + n);
      lo_[a] = *mn;
      len_[a] = *mx - *mn;
    }
  }
  if (layout_ == Layout::kFixedWidth) {
    for (int a = 0; a < 3; ++a)
      nc_[a] =
          axes_[a].periodic
              ? std::clamp<int64_t>(fixed_width_index(len_[a] / cell), 1, kMaxCellsPerAxis)
              : std::clamp<int64_t>(fixed_width_index(len_[a] / cell) + 1, 1, kMaxCellsPerAxis);
  } else {
    // Bound the number of cells (a runaway particle must not explode memory).
    const double max_cells = std::max<double>(64.0, 4.0 * static_cast<double>(n));
    double cs = cell;
    for (int iter = 0; iter < 200; ++iter) {
      double total = 1;
      for (int a = 0; a < 3; ++a) {
        nc_[a] = std::max<int64_t>(1, static_cast<int64_t>(std::floor(len_[a] / cs)));
        if (!axes_[a].periodic)
          nc_[a] = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(len_[a] / cs)));
        total *= static_cast<double>(nc_[a]);
      }
      if (total <= max_cells) break;
      cs *= 1.5;
    }
  }
  for (int a = 0; a < 3; ++a)
    inv_cell_[a] = static_cast<double>(nc_[a]) / std::max(len_[a], 1e-300);
}

int64_t CellGrid::coordinate(int a, double v) const {
  if (layout_ == Layout::kFixedWidth && !axes_[a].periodic)
    return std::min(fixed_width_index((v - lo_[a]) / cell_), nc_[a] - 1);
  const int64_t c = static_cast<int64_t>(std::floor((v - lo_[a]) * inv_cell_[a]));
  return std::clamp<int64_t>(c, 0, nc_[a] - 1);
}

void CellGrid::bin(size_t n) {
  const int64_t ncell = nc_[0] * nc_[1] * nc_[2];
  items_.resize(n);
  if (static_cast<double>(ncell) <= std::max<double>(64.0, 4.0 * static_cast<double>(n))) {
    start_.assign(static_cast<size_t>(ncell) + 1, 0);
    for (size_t i = 0; i < n; ++i) ++start_[static_cast<size_t>(cell_of_[i]) + 1];
    for (int64_t c = 0; c < ncell; ++c) start_[c + 1] += start_[c];
    std::vector<int64_t> fill(start_.begin(), start_.end() - 1);
    for (size_t i = 0; i < n; ++i)
      items_[static_cast<size_t>(fill[cell_of_[i]]++)] = static_cast<int32_t>(i);
    return;
  }
  std::vector<std::pair<int64_t, int32_t>> key(n);
  for (size_t i = 0; i < n; ++i) key[i] = {cell_of_[i], static_cast<int32_t>(i)};
  std::stable_sort(key.begin(), key.end(),
                   [](const auto& l, const auto& r) { return l.first < r.first; });
  sorted_cells_.resize(n);
  for (size_t k = 0; k < n; ++k) sorted_cells_[k] = key[k].first, items_[k] = key[k].second;
}

std::span<const int32_t> CellGrid::points_in(int64_t c) const {
  if (!start_.empty()) {
    const auto b = static_cast<size_t>(start_[static_cast<size_t>(c)]);
    const auto e = static_cast<size_t>(start_[static_cast<size_t>(c) + 1]);
    return {items_.data() + b, e - b};
  }
  const auto [b, e] = std::equal_range(sorted_cells_.begin(), sorted_cells_.end(), c);
  return {items_.data() + (b - sorted_cells_.begin()), static_cast<size_t>(e - b)};
}

// Unique neighbour coordinates on one axis (a periodic axis with 1 or 2 cells must not
// repeat a cell).
int CellGrid::neighbours_on_axis(int a, int64_t c, int64_t out[3]) const {
  int k = 0;
  for (int d = -1; d <= 1; ++d) {
    int64_t v = c + d;
    if (axes_[a].periodic)
      v = ((v % nc_[a]) + nc_[a]) % nc_[a];
    else if (v < 0 || v >= nc_[a])
      continue;
    bool dup = false;
    for (int q = 0; q < k; ++q) dup = dup || out[q] == v;
    if (!dup) out[k++] = v;
  }
  return k;
}

int CellGrid::neighbour_cells(int64_t c, int64_t out[27]) const {
  const int64_t cx = c % nc_[0], cy = (c / nc_[0]) % nc_[1], cz = c / (nc_[0] * nc_[1]);
  int64_t ox[3], oy[3], oz[3];
  const int kx = neighbours_on_axis(0, cx, ox), ky = neighbours_on_axis(1, cy, oy),
            kz = neighbours_on_axis(2, cz, oz);
  int k = 0;
  for (int a = 0; a < kz; ++a)
    for (int b = 0; b < ky; ++b)
      for (int q = 0; q < kx; ++q) out[k++] = (oz[a] * nc_[1] + oy[b]) * nc_[0] + ox[q];
  return k;
}

}  // namespace ss
