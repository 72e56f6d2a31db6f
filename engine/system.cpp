#include "engine/system.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "engine/input_error.hpp"

namespace ss {

namespace {
// Minimum image for a separation already below one period (centres are kept in the box);
// `half` is +inf on bounded axes, so there it is a no-op.
// Written as an add of a selected shift (d - L == d + (-L) exactly) so that loops using it
// vectorise and do not branch.
inline double min_image(double d, double L, double half) {
  return d + (d > half ? -L : (d < -half ? L : 0.0));
}
// Runs `body` on a team of nt threads; with one thread, directly (see forces()).
template <class F>
void run_team(int nt, F&& body) {
  if (nt > 1) {
#pragma omp parallel num_threads(nt)
    body();
  } else {
    body();
  }
}
// Adds per-contact contributions to both particles of each pair, in list order: on_i(q) is
// summed over the contacts of a row and then added to particle i (as a plain loop over the
// list with a per-row accumulator does), on_j(q) is added to particle j at once.
template <class OnI, class OnJ>
inline void accumulate_rows(size_t m, const int32_t* BI, const int32_t* BJ, double* ax, double* ay,
                            double* az, OnI&& on_i, OnJ&& on_j) {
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
}  // namespace


System::System(SystemConfig cfg) : cfg_(std::move(cfg)) {}

size_t System::add_particle(double radius, const Vec3& pos, const Vec3& vel, const Vec3& w,
                            int64_t id) {
  if (!(radius > 0) || !std::isfinite(radius)) throw InputError("radius", "must be > 0");
  const double m = cfg_.material.rho * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  p_.x.push_back(pos.x), p_.y.push_back(pos.y), p_.z.push_back(pos.z);
  p_.vx.push_back(vel.x), p_.vy.push_back(vel.y), p_.vz.push_back(vel.z);
  p_.wx.push_back(w.x), p_.wy.push_back(w.y), p_.wz.push_back(w.z);
  for (auto* v : {&p_.fx, &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.roll}) v->push_back(0.0);
  p_.r.push_back(radius);
  p_.m.push_back(m);
  p_.inv_m.push_back(1.0 / m);
  p_.inv_I.push_back(1.0 / (0.4 * m * radius * radius));
  p_.id.push_back(id >= 0 ? id : static_cast<int64_t>(p_.x.size()));
  kinematic_.push_back(0);
  return p_.x.size() - 1;
}

size_t System::add_wall(const BoxWall& w) {
  walls_.push_back(w);
  return walls_.size() - 1;
}

void System::set_kinematic(size_t i) {
  kinematic_.at(i) = 1;
  p_.inv_m[i] = 0.0;
  p_.inv_I[i] = 0.0;
}

double System::rayleigh_dt() const {
  double rmin = std::numeric_limits<double>::infinity();
  for (double r : p_.r) rmin = std::min(rmin, r);
  if (!std::isfinite(rmin)) return 0.0;
  double t = rayleigh_time(rmin, cfg_.material);
  for (const auto& w : walls_)
    if (w.has_material) t = std::min(t, rayleigh_time(rmin, w.material));
  return t;
}

void System::set_status(RunOutcome s, const std::string& reason) {
  if (status_ == RunOutcome::Ok) {
    status_ = s;
    reason_ = reason;
  }
}

Vec3 System::separation(size_t i, size_t j) const {
  return {min_image(p_.x[j] - p_.x[i], period_[0], half_period_[0]),
          min_image(p_.y[j] - p_.y[i], period_[1], half_period_[1]),
          min_image(p_.z[j] - p_.z[i], period_[2], half_period_[2])};
}

void System::initialize() {
  if (p_.size() > static_cast<size_t>(std::numeric_limits<int32_t>::max()))
    throw InputError("particles", "too many particles");
  if (!(cfg_.dt > 0) || !std::isfinite(cfg_.dt)) throw InputError("dt_s", "time step must be > 0");
  if (cfg_.threads < 1) cfg_.threads = 1;
  double rmax = 0, rsum = 0;
  for (double r : p_.r) rmax = std::max(rmax, r), rsum += r;
  const double rmean = p_.size() ? rsum / static_cast<double>(p_.size()) : 1e-6;
  if (!(cfg_.skin > 0)) cfg_.skin = 0.4 * rmean;
  for (int a = 0; a < 3; ++a) {
    if (!cfg_.domain.periodic[a]) continue;
    const double L = cfg_.domain.hi[a] - cfg_.domain.lo[a];
    const char* axis = a == 0 ? "x" : a == 1 ? "y" : "z";
    if (!(L > 4.0 * rmax))
      throw InputError(std::string("periodic.") + axis,
                       "periodic length " + format_number(L) +
                           " m must exceed 4 x the largest radius (" + format_number(4 * rmax) +
                           " m)");
    period_[a] = L;
    half_period_[a] = 0.5 * L;
    // Start with every centre inside the periodic box.
    std::vector<double>& c = a == 0 ? p_.x : a == 1 ? p_.y : p_.z;
    for (double& v : c) v -= L * std::floor((v - cfg_.domain.lo[a]) / L);
  }
  // Effects resolved once: each kernel is compiled with exactly the terms the scene needs.
  pair_constants_ = ContactConstants::make(cfg_.material, cfg_.material,
                                           cfg_.contact[static_cast<int>(ContactType::PoPo)]);
  const bool gen = cfg_.force_general_kernel;
  const bool pa = gen || pair_constants_.adhesive();
  any_rolling_ = gen || pair_constants_.rolling();
  wall_constants_.clear();
  for (const auto& w : walls_) {
    auto c = ContactConstants::make(cfg_.material, wall_material(w),
                                    cfg_.contact[static_cast<int>(w.type)]);
    wall_constants_.push_back(c);
    any_rolling_ = any_rolling_ || c.rolling();
  }
  // Rolling friction anywhere compiles the rolling terms in everywhere (a zero mu_ro then
  // adds exact zeros); adhesion is chosen per contact type.
  wall_kernels_.clear();
  for (const auto& c : wall_constants_) {
    const bool a = gen || c.adhesive();
    wall_kernels_.push_back(a ? (any_rolling_ ? &System::wall_forces<true, true> : &System::wall_forces<true, false>)
                              : (any_rolling_ ? &System::wall_forces<false, true> : &System::wall_forces<false, false>));
  }
  if (pa && any_rolling_) force_kernel_ = &System::forces<true, true>, kernel_name_ = "adhesion+rolling";
  else if (pa) force_kernel_ = &System::forces<true, false>, kernel_name_ = "adhesion";
  else if (any_rolling_) force_kernel_ = &System::forces<false, true>, kernel_name_ = "rolling";
  else force_kernel_ = &System::forces<false, false>, kernel_name_ = "hertz-mindlin";
  if (gen) kernel_name_ = "general";
  if (p_.size() >= kSortMinParticles) sort_spatially();

  tbuf_.assign(static_cast<size_t>(cfg_.threads), ThreadBuffer{});
  const size_t n = p_.size();
  for (size_t t = 1; t < tbuf_.size(); ++t)
    for (auto* v : {&tbuf_[t].fx, &tbuf_[t].fy, &tbuf_[t].fz, &tbuf_[t].tx, &tbuf_[t].ty,
                    &tbuf_[t].tz, &tbuf_[t].roll})
      v->assign(n, 0.0);
  wall_lists_.assign(walls_.size(), WallList{});
  nb_offset_.assign(n + 1, 0);
  nb_index_.clear();
  ct_offset_.clear();
  ct_index_.clear();
  hx_.clear(), hy_.clear(), hz_.clear();
  if (!(cfg_.candidate_margin > 0 && cfg_.candidate_margin <= 1))
    throw InputError("candidate_margin", "must be in (0, 1] (a fraction of the skin), got " +
                                             format_number(cfg_.candidate_margin));
  margin_ = cfg_.candidate_margin * cfg_.skin;
  initialized_ = true;
  build_lists();
  (this->*force_kernel_)(false);
}

namespace {

// Closest point of an axis-aligned box to p; for a centre inside the box, the nearest face.
// Returns the distance from p to the box surface along n (n points from p into the wall).
inline double box_contact(const Vec3& lo, const Vec3& hi, const Vec3& p, Vec3& n) {
  const Vec3 c{std::clamp(p.x, lo.x, hi.x), std::clamp(p.y, lo.y, hi.y),
               std::clamp(p.z, lo.z, hi.z)};
  const Vec3 d = c - p;
  const double d2 = dot(d, d);
  if (d2 > 0) {
    const double dist = std::sqrt(d2);
    n = d * (1.0 / dist);
    return dist;
  }
  // Centre inside the box: push out through the nearest face (negative distance).
  const double depth[6] = {p.x - lo.x, hi.x - p.x, p.y - lo.y, hi.y - p.y, p.z - lo.z, hi.z - p.z};
  int best = 0;
  for (int k = 1; k < 6; ++k)
    if (depth[k] < depth[best]) best = k;
  const double s = (best % 2 == 0) ? 1.0 : -1.0;  // into the wall
  n = best / 2 == 0 ? Vec3{s, 0, 0} : best / 2 == 1 ? Vec3{0, s, 0} : Vec3{0, 0, s};
  return -depth[best];
}

}  // namespace

void System::build_lists() {
  const size_t n = p_.size();
  const int nt = threads_for(n);
  const double skin = cfg_.skin;
  double rmax = 0;
  for (double r : p_.r) rmax = std::max(rmax, r);
  // Cell grid: cells at least as large as the largest pair cutoff.
  double cs = std::max(2.0 * rmax + skin, 1e-12);
  std::array<double, 3> lo{}, len{};
  std::array<int64_t, 3> nc{};
  const std::vector<double>* pos[3] = {&p_.x, &p_.y, &p_.z};
  for (int a = 0; a < 3; ++a) {
    if (cfg_.domain.periodic[a]) {
      lo[a] = cfg_.domain.lo[a];
      len[a] = period_[a];
    } else if (n > 0) {
      auto [mn, mx] = std::minmax_element(pos[a]->begin(), pos[a]->end());
      lo[a] = *mn;
      len[a] = *mx - *mn;
    }
  }
  // Bound the number of cells (a runaway particle must not explode memory).
  const double max_cells = std::max<double>(64.0, 4.0 * static_cast<double>(n));
  for (int iter = 0; iter < 200; ++iter) {
    double total = 1;
    for (int a = 0; a < 3; ++a) {
      nc[a] = std::max<int64_t>(1, static_cast<int64_t>(std::floor(len[a] / cs)));
      if (!cfg_.domain.periodic[a]) nc[a] = std::max<int64_t>(1, static_cast<int64_t>(std::ceil(len[a] / cs)));
      total *= static_cast<double>(nc[a]);
    }
    if (total <= max_cells) break;
    cs *= 1.5;
  }
  std::array<double, 3> inv_cell{};
  for (int a = 0; a < 3; ++a) inv_cell[a] = static_cast<double>(nc[a]) / std::max(len[a], 1e-300);
  auto cell_coord = [&](int a, double v) {
    int64_t c = static_cast<int64_t>(std::floor((v - lo[a]) * inv_cell[a]));
    return std::clamp<int64_t>(c, 0, nc[a] - 1);
  };
  const int64_t ncell = nc[0] * nc[1] * nc[2];
  std::vector<int64_t> cell_of(n);
  std::vector<int64_t> cell_start(static_cast<size_t>(ncell) + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    int64_t c = (cell_coord(2, p_.z[i]) * nc[1] + cell_coord(1, p_.y[i])) * nc[0] + cell_coord(0, p_.x[i]);
    cell_of[i] = c;
    ++cell_start[static_cast<size_t>(c) + 1];
  }
  for (int64_t c = 0; c < ncell; ++c) cell_start[c + 1] += cell_start[c];
  std::vector<int32_t> cell_items(n);
  {
    std::vector<int64_t> fill(cell_start.begin(), cell_start.end() - 1);
    for (size_t i = 0; i < n; ++i) cell_items[static_cast<size_t>(fill[cell_of[i]]++)] = static_cast<int32_t>(i);
  }
  // Unique neighbour offsets per axis (a periodic axis with 1 or 2 cells must not repeat).
  auto neighbours_on_axis = [&](int a, int64_t c, int64_t out[3]) {
    int k = 0;
    for (int d = -1; d <= 1; ++d) {
      int64_t v = c + d;
      if (cfg_.domain.periodic[a]) v = ((v % nc[a]) + nc[a]) % nc[a];
      else if (v < 0 || v >= nc[a]) continue;
      bool dup = false;
      for (int q = 0; q < k; ++q) dup = dup || out[q] == v;
      if (!dup) out[k++] = v;
    }
    return k;
  };

  // Half list: each thread fills a contiguous block of i, then blocks are concatenated
  // in order, so the list (and every sum over it) is the same for a given thread count.
  std::vector<int64_t> counts(n, 0);
  std::vector<std::vector<int32_t>> blocks(static_cast<size_t>(nt));
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    const size_t b = n * static_cast<size_t>(t) / static_cast<size_t>(nt);
    const size_t e = n * static_cast<size_t>(t + 1) / static_cast<size_t>(nt);
    auto& out = blocks[static_cast<size_t>(t)];
    std::vector<int32_t> local;
    for (size_t i = b; i < e; ++i) {
      local.clear();
      const int64_t c = cell_of[i];
      const int64_t cx = c % nc[0], cy = (c / nc[0]) % nc[1], cz = c / (nc[0] * nc[1]);
      int64_t ox[3], oy[3], oz[3];
      const int kx = neighbours_on_axis(0, cx, ox), ky = neighbours_on_axis(1, cy, oy),
                kz = neighbours_on_axis(2, cz, oz);
      for (int a = 0; a < kz; ++a)
        for (int bb = 0; bb < ky; ++bb)
          for (int q = 0; q < kx; ++q) {
            const int64_t cc = (oz[a] * nc[1] + oy[bb]) * nc[0] + ox[q];
            for (int64_t s = cell_start[cc]; s < cell_start[cc + 1]; ++s) {
              const int32_t j = cell_items[static_cast<size_t>(s)];
              if (static_cast<size_t>(j) <= i) continue;
              const Vec3 d = separation(i, static_cast<size_t>(j));
              const double cut = p_.r[i] + p_.r[static_cast<size_t>(j)] + skin;
              if (dot(d, d) < cut * cut) local.push_back(j);
            }
          }
      std::sort(local.begin(), local.end());
      counts[i] = static_cast<int64_t>(local.size());
      out.insert(out.end(), local.begin(), local.end());
    }
  });
  std::vector<int64_t> off(n + 1, 0);
  for (size_t i = 0; i < n; ++i) off[i + 1] = off[i] + counts[i];
  std::vector<int32_t> idx;
  idx.reserve(static_cast<size_t>(off[n]));
  for (auto& blk : blocks) idx.insert(idx.end(), blk.begin(), blk.end());
  nb_offset_ = std::move(off);
  nb_index_ = std::move(idx);
  filter_candidates();

  // Wall lists: particles within skin of each active wall, history carried over.
  wall_pos0_.assign(walls_.size(), Vec3{});
  for (size_t w = 0; w < walls_.size(); ++w) {
    WallList fresh;
    const WallList& old = wall_lists_[w];
    wall_pos0_[w] = walls_[w].lo;
    if (walls_[w].active) {
      size_t a = 0;
      for (size_t i = 0; i < n; ++i) {
        Vec3 nrm;
        const double dist = box_contact(walls_[w].lo, walls_[w].hi, {p_.x[i], p_.y[i], p_.z[i]}, nrm);
        if (dist >= p_.r[i] + skin) continue;
        fresh.index.push_back(static_cast<int32_t>(i));
        while (a < old.index.size() && old.index[a] < static_cast<int32_t>(i)) ++a;
        const bool keep = a < old.index.size() && old.index[a] == static_cast<int32_t>(i);
        fresh.hx.push_back(keep ? old.hx[a] : 0.0);
        fresh.hy.push_back(keep ? old.hy[a] : 0.0);
        fresh.hz.push_back(keep ? old.hz[a] : 0.0);
      }
    }
    wall_lists_[w] = std::move(fresh);
  }
  wall_active0_.assign(walls_.size(), 0);
  for (size_t w = 0; w < walls_.size(); ++w) wall_active0_[w] = walls_[w].active;
  x0_ = p_.x, y0_ = p_.y, z0_ = p_.z;
  max_disp_ = 0;
  ++rebuilds_;
}

void System::filter_candidates() {
  // Candidates: list entries closer than R_i + R_j + margin. History carries over from the
  // previous candidates (both sorted by j within a row); a pair that is no longer a
  // candidate is out of contact now (its gap exceeds the margin), so its history ends.
  const size_t n = p_.size();
  const int nt = threads_for(n);
  const bool have_old = ct_offset_.size() == n + 1;
  std::vector<int64_t> counts(n, 0);
  struct Block {
    std::vector<int32_t> j;
    std::vector<double> hx, hy, hz;
  };
  std::vector<Block> blocks(static_cast<size_t>(nt));
  const double margin = margin_;
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    const size_t b = n * static_cast<size_t>(t) / static_cast<size_t>(nt);
    const size_t e = n * static_cast<size_t>(t + 1) / static_cast<size_t>(nt);
    Block& out = blocks[static_cast<size_t>(t)];
    for (size_t i = b; i < e; ++i) {
      int64_t a = have_old ? ct_offset_[i] : 0;
      const int64_t ae = have_old ? ct_offset_[i + 1] : 0;
      const size_t before = out.j.size();
      for (int64_t k = nb_offset_[i]; k < nb_offset_[i + 1]; ++k) {
        const int32_t j = nb_index_[static_cast<size_t>(k)];
        const Vec3 d = separation(i, static_cast<size_t>(j));
        const double cut = p_.r[i] + p_.r[static_cast<size_t>(j)] + margin;
        if (!(dot(d, d) < cut * cut)) continue;
        while (a < ae && ct_index_[static_cast<size_t>(a)] < j) ++a;
        const bool keep = a < ae && ct_index_[static_cast<size_t>(a)] == j;
        out.j.push_back(j);
        out.hx.push_back(keep ? hx_[static_cast<size_t>(a)] : 0.0);
        out.hy.push_back(keep ? hy_[static_cast<size_t>(a)] : 0.0);
        out.hz.push_back(keep ? hz_[static_cast<size_t>(a)] : 0.0);
      }
      counts[i] = static_cast<int64_t>(out.j.size() - before);
    }
  });
  std::vector<int64_t> off(n + 1, 0);
  int64_t longest_row = 0;
  for (size_t i = 0; i < n; ++i) off[i + 1] = off[i] + counts[i], longest_row = std::max(longest_row, counts[i]);
  std::vector<int32_t> idx;
  std::vector<double> hx, hy, hz;
  idx.reserve(static_cast<size_t>(off[n]));
  hx.reserve(static_cast<size_t>(off[n])), hy.reserve(static_cast<size_t>(off[n])), hz.reserve(static_cast<size_t>(off[n]));
  for (const Block& blk : blocks) {
    idx.insert(idx.end(), blk.j.begin(), blk.j.end());
    hx.insert(hx.end(), blk.hx.begin(), blk.hx.end());
    hy.insert(hy.end(), blk.hy.begin(), blk.hy.end());
    hz.insert(hz.end(), blk.hz.begin(), blk.hz.end());
  }
  ct_offset_ = std::move(off);
  ct_index_ = std::move(idx);
  hx_ = std::move(hx), hy_ = std::move(hy), hz_ = std::move(hz);
  // A batch takes whole rows until it holds kPairBatch contacts: room for one more row.
  batches_.resize(static_cast<size_t>(cfg_.threads));
  for (auto& pb : batches_)
    if (pb.capacity() < kPairBatch + static_cast<size_t>(longest_row))
      pb.resize(kPairBatch + static_cast<size_t>(longest_row));
  // Thread blocks of rows with equal numbers of candidates (the pair work), not equal
  // numbers of rows: the top of a bed has fewer contacts than its bulk.
  row_split_.assign(static_cast<size_t>(nt) + 1, n);
  row_split_[0] = 0;
  const int64_t total = ct_offset_[n];
  for (int q = 1; q < nt; ++q) {
    const int64_t target = total * q / nt;
    row_split_[static_cast<size_t>(q)] = static_cast<size_t>(
        std::lower_bound(ct_offset_.begin(), ct_offset_.end(), target) - ct_offset_.begin());
    row_split_[static_cast<size_t>(q)] = std::clamp(row_split_[static_cast<size_t>(q)], row_split_[static_cast<size_t>(q) - 1], n);
  }
  // Per thread: the first row whose particles no lower thread's rows reach, and the end of
  // the span its buffered rows write (both from the largest j of each row; rows are sorted).
  direct_from_.assign(static_cast<size_t>(nt), 0);
  buffer_end_.assign(static_cast<size_t>(nt), 0);
  {
    auto row_reach = [&](size_t i) {
      return ct_offset_[i + 1] > ct_offset_[i] ? static_cast<size_t>(ct_index_[static_cast<size_t>(ct_offset_[i + 1] - 1)]) + 1 : i + 1;
    };
    size_t reach = 0;  // one past the largest particle the rows so far write
    for (int q = 0; q < nt; ++q) {
      const size_t lo = row_split_[static_cast<size_t>(q)], hi = row_split_[static_cast<size_t>(q) + 1];
      const size_t d = q == 0 ? 0 : std::min(std::max(lo, reach), hi);
      direct_from_[static_cast<size_t>(q)] = d;
      size_t end = lo;
      for (size_t i = lo; i < d; ++i) end = std::max(end, row_reach(i));
      buffer_end_[static_cast<size_t>(q)] = end;
      for (size_t i = lo; i < hi; ++i) reach = std::max(reach, row_reach(i));
    }
  }
  margin_moved_ = 0;
  ++filters_;
}

void System::sort_spatially() {
  // Order particles cell by cell (z, then y, then x) so that neighbours sit close together
  // in memory; ids keep their identity for output.
  const size_t n = p_.size();
  double rmax = 0;
  for (double r : p_.r) rmax = std::max(rmax, r);
  const double cs = std::max(2.0 * rmax + cfg_.skin, 1e-12);
  const std::vector<double>* pos[3] = {&p_.x, &p_.y, &p_.z};
  std::array<double, 3> lo{};
  std::array<int64_t, 3> nc{};
  for (int a = 0; a < 3; ++a) {
    auto [mn, mx] = std::minmax_element(pos[a]->begin(), pos[a]->end());
    lo[a] = *mn;
    nc[a] = std::clamp<int64_t>(static_cast<int64_t>((*mx - *mn) / cs) + 1, 1, 1 << 20);
  }
  std::vector<std::pair<int64_t, size_t>> key(n);
  for (size_t i = 0; i < n; ++i) {
    int64_t c[3];
    for (int a = 0; a < 3; ++a)
      c[a] = std::clamp<int64_t>(static_cast<int64_t>(((*pos[a])[i] - lo[a]) / cs), 0, nc[a] - 1);
    key[i] = {(c[2] * nc[1] + c[1]) * nc[0] + c[0], i};
  }
  std::stable_sort(key.begin(), key.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  auto permute = [&](auto& v) {
    auto old = v;
    for (size_t k = 0; k < n; ++k) v[k] = old[key[k].second];
  };
  for (auto* v : {&p_.x, &p_.y, &p_.z, &p_.vx, &p_.vy, &p_.vz, &p_.wx, &p_.wy, &p_.wz, &p_.fx,
                  &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.r, &p_.m, &p_.inv_m, &p_.inv_I,
                  &p_.roll})
    permute(*v);
  permute(p_.id);
  permute(kinematic_);
}

bool System::needs_rebuild() const {
  if (2.0 * max_disp_ > cfg_.skin) return true;
  double wall_disp = 0;
  for (size_t w = 0; w < walls_.size(); ++w) {
    if (static_cast<bool>(wall_active0_[w]) != walls_[w].active) return true;
    if (!walls_[w].active) continue;
    wall_disp = std::max(wall_disp, norm(walls_[w].lo - wall_pos0_[w]));
  }
  return max_disp_ + wall_disp > cfg_.skin;
}

int System::threads_for(size_t n) const {
  // Below a few thousand particles a step is too short to amortise a thread team.
  return n >= kParallelMinParticles ? cfg_.threads : 1;
}

template <bool kAdhesion, bool kRolling>
void System::forces(bool kick) {
  const size_t n = p_.size();
  const int nt = threads_for(n);
  const double dt = cfg_.dt, h = 0.5 * dt;
  const ContactConstants cc = pair_constants_;
  const double px = period_[0], py = period_[1], pz = period_[2];
  const double hx = half_period_[0], hy = half_period_[1], hz = half_period_[2];
  const double* X = p_.x.data();
  const double* Y = p_.y.data();
  const double* Z = p_.z.data();
  const double* VX = p_.vx.data();
  const double* VY = p_.vy.data();
  const double* VZ = p_.vz.data();
  const double* WX = p_.wx.data();
  const double* WY = p_.wy.data();
  const double* WZ = p_.wz.data();
  const double* R = p_.r.data();
  const double* M = p_.m.data();
  const int64_t* off = ct_offset_.data();
  const int32_t* idx = ct_index_.data();
  double* HX = hx_.data();
  double* HY = hy_.data();
  double* HZ = hz_.data();
  const double g = cfg_.gravity;
  tl_max_.assign(static_cast<size_t>(nt), 0.0);
  tl_count_.assign(static_cast<size_t>(nt), 0);
  tl_wall_count_.assign(static_cast<size_t>(nt), 0);
  tl_wall_force_.assign(static_cast<size_t>(nt) * walls_.size(), Vec3{});
  tl_wall_max_.assign(static_cast<size_t>(nt) * walls_.size(), 0.0);
  // The body's loops are work-shared (orphaned `omp for`); with one thread it runs without
  // entering a parallel region at all, which costs futex calls even for a team of one.
  auto body = [&]() {
    const int t = omp_get_thread_num();
    ThreadBuffer& tb = tbuf_[static_cast<size_t>(t)];
    // Thread t's rows write particles i >= row_split_[t] only (the list holds j > i). Rows
    // from direct_from_[t] on reach no particle a lower thread writes, so they add into the
    // particle arrays directly; the rows before it add into the thread's buffer, whose span
    // [row_split_[t], buffer_end_[t]) is zeroed here and reduced after the loop. Thread 0
    // writes directly throughout.
    const size_t buf_lo = row_split_[static_cast<size_t>(t)], buf_hi = buffer_end_[static_cast<size_t>(t)];
    const size_t direct_from = direct_from_[static_cast<size_t>(t)];
    if (t > 0) {
      for (auto* v : {&tb.fx, &tb.fy, &tb.fz, &tb.tx, &tb.ty, &tb.tz})
        std::fill(v->data() + buf_lo, v->data() + buf_hi, 0.0);
      if constexpr (kRolling) std::fill(tb.roll.data() + buf_lo, tb.roll.data() + buf_hi, 0.0);
    }
    {
      double* const a0 = p_.fx.data();
      double* const a1 = p_.fy.data();
      double* const a2 = p_.fz.data();
      double* const a3 = p_.tx.data();
      double* const a4 = p_.ty.data();
      double* const a5 = p_.tz.data();
      double* const a6 = p_.roll.data();
#pragma omp for schedule(static)
      for (size_t i = 0; i < n; ++i) {
        a0[i] = 0.0, a1[i] = 0.0, a2[i] = 0.0, a3[i] = 0.0, a4[i] = 0.0, a5[i] = 0.0;
        if constexpr (kRolling) a6[i] = 0.0;
      }
    }
    // Pair contacts, in chunks of whole rows of the candidate list: (1) detect, branch-free:
    // every candidate's geometry is written to the batch, only overlapping pairs advance
    // it; (2) gather the state the contact law needs, then clear the history of the chunk's
    // candidates (contacts get theirs back in (4), the others are out of contact); (3)
    // evaluate the batch (vectorised, engine/contact_batch.cpp); (4) accumulate in list
    // order, so every sum is that of a plain loop over the list. Each thread takes a fixed
    // block of rows, so results are deterministic for a given thread count. The passes are
    // split by the arrays they touch so that their pointers stay in registers.
    PairBatch& B = batches_[static_cast<size_t>(t)];
    const double pxl = px, pyl = py, pzl = pz, hxl = hx, hyl = hy, hzl = hz;
    const size_t row_end = row_split_[static_cast<size_t>(t) + 1];
    size_t row = row_split_[static_cast<size_t>(t)];
    double max_ov = 0;
    size_t contacts = 0;
    while (row < row_end) {
      size_t m = 0;
      const int64_t first_entry = off[row];
      const bool direct = row >= direct_from;
      double* const fx = direct ? p_.fx.data() : tb.fx.data();
      double* const fy = direct ? p_.fy.data() : tb.fy.data();
      double* const fz = direct ? p_.fz.data() : tb.fz.data();
      double* const tx = direct ? p_.tx.data() : tb.tx.data();
      double* const ty = direct ? p_.ty.data() : tb.ty.data();
      double* const tz = direct ? p_.tz.data() : tb.tz.data();
      [[maybe_unused]] double* const rl = direct ? p_.roll.data() : tb.roll.data();
      {
        int64_t* const BE = B.entry.data();
        int32_t* const BI = B.i.data();
        int32_t* const BJ = B.j.data();
        double* const BDX = B.dx.data();
        double* const BDY = B.dy.data();
        double* const BDZ = B.dz.data();
        double* const BRI = B.ri.data();
        double* const BRJ = B.rj.data();
        const double* const Xl = X;
        const double* const Yl = Y;
        const double* const Zl = Z;
        const double* const Rl = R;
        const int32_t* const idxl = idx;
        const size_t stop = row < direct_from ? std::min(row_end, direct_from) : row_end;
        for (; row < stop && m < kPairBatch; ++row) {
          const double xi = Xl[row], yi = Yl[row], zi = Zl[row], ri = Rl[row];
          const int64_t kend = off[row + 1];
          for (int64_t k = off[row]; k < kend; ++k) {
            const int32_t j = idxl[k];
            const double dx = min_image(Xl[j] - xi, pxl, hxl);
            const double dy = min_image(Yl[j] - yi, pyl, hyl);
            const double dz = min_image(Zl[j] - zi, pzl, hzl);
            const double rj = Rl[j], rs = ri + rj;
            BE[m] = k, BI[m] = static_cast<int32_t>(row), BJ[m] = j;
            BDX[m] = dx, BDY[m] = dy, BDZ[m] = dz, BRI[m] = ri, BRJ[m] = rj;
            m += dx * dx + dy * dy + dz * dz < rs * rs ? 1 : 0;
          }
        }
      }
      const int64_t last_entry = off[row];
      B.n = m;
      const int32_t* const BI = B.i.data();
      const int32_t* const BJ = B.j.data();
      const int64_t* const BE = B.entry.data();
      {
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
      {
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
      {
        double* const b0 = B.hx.data();
        double* const b1 = B.hy.data();
        double* const b2 = B.hz.data();
        for (size_t q = 0; q < m; ++q) {
          const size_t k = static_cast<size_t>(BE[q]);
          b0[q] = HX[k], b1[q] = HY[k], b2[q] = HZ[k];
        }
      }
      std::fill(HX + first_entry, HX + last_entry, 0.0);
      std::fill(HY + first_entry, HY + last_entry, 0.0);
      std::fill(HZ + first_entry, HZ + last_entry, 0.0);
      max_ov = std::max(max_ov, evaluate_pair_batch(cc, kAdhesion, dt, B));
      contacts += m;
      {
        const double* const b0 = B.hx.data();
        const double* const b1 = B.hy.data();
        const double* const b2 = B.hz.data();
        for (size_t q = 0; q < m; ++q) {
          const size_t k = static_cast<size_t>(BE[q]);
          HX[k] = b0[q], HY[k] = b1[q], HZ[k] = b2[q];
        }
      }
      // Force on i: +F (summed over the row, then added); on j: -F.
      const double* const bfx = B.fx.data();
      const double* const bfy = B.fy.data();
      const double* const bfz = B.fz.data();
      accumulate_rows(m, BI, BJ, fx, fy, fz,
                      [&](size_t q) { return Vec3{bfx[q], bfy[q], bfz[q]}; },
                      [&](size_t q) { return Vec3{-bfx[q], -bfy[q], -bfz[q]}; });
      // Torques: (n x F_t) times each lever arm.
      const double* const bqx = B.qx.data();
      const double* const bqy = B.qy.data();
      const double* const bqz = B.qz.data();
      const double* const brci = B.rci.data();
      const double* const brcj = B.rcj.data();
      accumulate_rows(m, BI, BJ, tx, ty, tz,
                      [&](size_t q) { return Vec3{bqx[q], bqy[q], bqz[q]} * brci[q]; },
                      [&](size_t q) { return Vec3{bqx[q] * brcj[q], bqy[q] * brcj[q], bqz[q] * brcj[q]}; });
      if constexpr (kRolling) {
        // Rolling capacity mu_ro |F_n| R of each contact, on both particles.
        const double* const bfn = B.fn.data();
        const double* const bri = B.ri.data();
        const double* const brj = B.rj.data();
        const double mu_ro = cc.mu_ro;  // a local: stores to rl[] could alias cc.mu_ro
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
    }
    if (nt > 1) {
#pragma omp barrier
    }
    // Reduce the thread buffers in thread order, add gravity.
    if (nt > 1) {
#pragma omp for schedule(static)
      for (size_t i = 0; i < n; ++i) {
        for (int q = 1; q < nt; ++q) {
          if (i < row_split_[static_cast<size_t>(q)] || i >= buffer_end_[static_cast<size_t>(q)]) continue;
          const ThreadBuffer& b = tbuf_[static_cast<size_t>(q)];
          p_.fx[i] += b.fx[i], p_.fy[i] += b.fy[i], p_.fz[i] += b.fz[i];
          p_.tx[i] += b.tx[i], p_.ty[i] += b.ty[i], p_.tz[i] += b.tz[i];
          if constexpr (kRolling) p_.roll[i] += b.roll[i];
        }
        p_.fz[i] -= p_.m[i] * g;
      }
    } else {
      for (size_t i = 0; i < n; ++i) p_.fz[i] -= p_.m[i] * g;
    }
    tl_max_[static_cast<size_t>(t)] = max_ov;
    tl_count_[static_cast<size_t>(t)] = contacts;
    for (size_t w = 0; w < walls_.size(); ++w)
      if (walls_[w].active) (this->*wall_kernels_[w])(w, t);
    // Rolling limit and the closing half kick, per particle.
    {
      double* const VXl = p_.vx.data();
      double* const VYl = p_.vy.data();
      double* const VZl = p_.vz.data();
      double* const WXl = p_.wx.data();
      double* const WYl = p_.wy.data();
      double* const WZl = p_.wz.data();
      double* const TXl = p_.tx.data();
      double* const TYl = p_.ty.data();
      double* const TZl = p_.tz.data();
      const double* const FXl = p_.fx.data();
      const double* const FYl = p_.fy.data();
      const double* const FZl = p_.fz.data();
      const double* const IM = p_.inv_m.data();
      const double* const II = p_.inv_I.data();
      const double* const RL = p_.roll.data();
      const double hl = h, dtl = dt;
#pragma omp for schedule(static)
      for (size_t i = 0; i < n; ++i) {
        if constexpr (kRolling) {
          // Constant rolling torque -mu_ro |F_n| R w/|w|, limited so that within one step it
          // can stop the rotation but never reverse it (no chatter at rest). Branch-free.
          const double cap = RL[i], iI = II[i];
          const bool active = cap > 0 && iI != 0.0;
          const double I_dt = 1.0 / ((iI != 0.0 ? iI : 1.0) * dtl);
          const double sx = WXl[i] * I_dt + TXl[i], sy = WYl[i] * I_dt + TYl[i],
                       sz = WZl[i] * I_dt + TZl[i];
          const double st = std::sqrt(sx * sx + sy * sy + sz * sz);
          // The capacity suffices to hold the particle: rotation arrested, net torque 0.
          const bool hold = active && st <= cap;
          const bool limit = active && !(st <= cap);
          const double f = cap / (st > 0 ? st : 1.0);
          WXl[i] = hold ? 0.0 : WXl[i], WYl[i] = hold ? 0.0 : WYl[i], WZl[i] = hold ? 0.0 : WZl[i];
          TXl[i] = hold ? 0.0 : (limit ? TXl[i] - sx * f : TXl[i]);
          TYl[i] = hold ? 0.0 : (limit ? TYl[i] - sy * f : TYl[i]);
          TZl[i] = hold ? 0.0 : (limit ? TZl[i] - sz * f : TZl[i]);
        }
        if (kick) {
          const double im = IM[i], iI = II[i];
          VXl[i] += hl * FXl[i] * im, VYl[i] += hl * FYl[i] * im, VZl[i] += hl * FZl[i] * im;
          WXl[i] += hl * TXl[i] * iI, WYl[i] += hl * TYl[i] * iI, WZl[i] += hl * TZl[i] * iI;
        }
      }
    }
  };
  run_team(nt, body);
  // The largest overlap per contact kind ([0] pairs, [1 + w] wall w), and over all.
  const size_t nw = walls_.size();
  overlap_now_.assign(1 + nw, 0.0);
  size_t pairs = 0, walls = 0;
  for (int q = 0; q < nt; ++q) {
    const size_t tq = static_cast<size_t>(q);
    overlap_now_[0] = std::max(overlap_now_[0], tl_max_[tq]);
    for (size_t w = 0; w < nw; ++w) overlap_now_[1 + w] = std::max(overlap_now_[1 + w], tl_wall_max_[tq * nw + w]);
    pairs += tl_count_[tq];
    walls += tl_wall_count_[tq];
  }
  last_overlap_ = *std::max_element(overlap_now_.begin(), overlap_now_.end());
  counts_.pair_contacts = pairs;
  counts_.wall_contacts = walls;
  wall_force_.assign(nw, Vec3{});
  for (int q = 0; q < nt; ++q)
    for (size_t w = 0; w < nw; ++w) wall_force_[w] += tl_wall_force_[static_cast<size_t>(q) * nw + w];
  if (overlap_seen_.size() != 1 + nw) overlap_seen_.resize(1 + nw, 0.0);
  for (size_t k = 0; k <= nw; ++k) overlap_seen_[k] = std::max(overlap_seen_[k], overlap_now_[k]);
  // Not `!(<=)`: a NaN overlap is no new maximum (the step's own check reports it).
  if (last_overlap_ > max_overlap_seen_) {
    max_overlap_seen_ = last_overlap_;
    max_overlap_time_ = time_;
  }
}

std::vector<std::pair<std::string, double>> System::max_overlap_by_contact() const {
  std::vector<std::pair<std::string, double>> out;
  out.emplace_back("pairs", overlap_seen_.empty() ? 0.0 : overlap_seen_[0]);
  for (size_t w = 0; w < walls_.size(); ++w)
    out.emplace_back(walls_[w].name.empty() ? "wall_" + std::to_string(w) : walls_[w].name,
                     1 + w < overlap_seen_.size() ? overlap_seen_[1 + w] : 0.0);
  return out;
}

std::string System::describe_largest_overlap() const {
  // A scan of every candidate pair and wall contact: only for the reason of an unstable run.
  const auto um = [](double v) { return format_number(v * 1e6); };
  const auto speed = [&](size_t i, Vec3 other) {
    return norm(Vec3{p_.vx[i], p_.vy[i], p_.vz[i]} - other);
  };
  double best = -1;
  std::string text;
  for (size_t i = 0; i + 1 < ct_offset_.size() && i < p_.size(); ++i) {
    for (int64_t k = ct_offset_[i]; k < ct_offset_[i + 1]; ++k) {
      const size_t j = static_cast<size_t>(ct_index_[static_cast<size_t>(k)]);
      const double dx = min_image(p_.x[j] - p_.x[i], period_[0], half_period_[0]);
      const double dy = min_image(p_.y[j] - p_.y[i], period_[1], half_period_[1]);
      const double dz = min_image(p_.z[j] - p_.z[i], period_[2], half_period_[2]);
      const double delta = p_.r[i] + p_.r[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
      const double ratio = delta / (2.0 * std::min(p_.r[i], p_.r[j]));
      if (!(ratio > best)) continue;
      best = ratio;
      text = "particles " + std::to_string(i) + " and " + std::to_string(j) + " (R " + um(p_.r[i]) +
             " and " + um(p_.r[j]) + " um) at (" + um(p_.x[i]) + ", " + um(p_.y[i]) + ", " +
             um(p_.z[i]) + ") um, approach speed " +
             format_number(speed(i, Vec3{p_.vx[j], p_.vy[j], p_.vz[j]})) + " m/s";
    }
  }
  for (size_t w = 0; w < walls_.size() && w < wall_lists_.size(); ++w) {
    if (!walls_[w].active) continue;
    for (const int32_t ii : wall_lists_[w].index) {
      const size_t i = static_cast<size_t>(ii);
      Vec3 nrm;
      const double dist = box_contact(walls_[w].lo, walls_[w].hi, {p_.x[i], p_.y[i], p_.z[i]}, nrm);
      const double ratio = (p_.r[i] - dist) / (2.0 * p_.r[i]);
      if (!(ratio > best)) continue;
      best = ratio;
      text = "particle " + std::to_string(i) + " (R " + um(p_.r[i]) + " um) and wall " +
             walls_[w].name + " at (" + um(p_.x[i]) + ", " + um(p_.y[i]) + ", " + um(p_.z[i]) +
             ") um, speed against the wall " + format_number(speed(i, walls_[w].velocity)) + " m/s";
    }
  }
  return best > 0 ? "delta/2R " + format_number(best) + " between " + text : "no contact";
}

// Called by every thread of the force region (an orphaned work-sharing loop).
template <bool kAdhesion, bool kRolling>
void System::wall_forces(size_t w, int t) {
  const BoxWall& wall = walls_[w];
  WallList& wl = wall_lists_[w];
  const ContactConstants cc = wall_constants_[w];
  const double dt = cfg_.dt;
  const Vec3 vw = wall.velocity, lo = wall.lo, hi = wall.hi;
  const size_t m = wl.index.size();
  double max_ov = 0;
  size_t contacts = 0;
  Vec3 on_wall{};
#pragma omp for schedule(static)
  for (size_t k = 0; k < m; ++k) {
    const size_t i = static_cast<size_t>(wl.index[k]);
    const double ri = p_.r[i];
    Vec3 nrm;
    const double dist = box_contact(lo, hi, {p_.x[i], p_.y[i], p_.z[i]}, nrm);
    if (dist >= ri) {
      wl.hx[k] = 0.0, wl.hy[k] = 0.0, wl.hz[k] = 0.0;
      continue;
    }
    const double delta = ri - dist;
    const double rci = dist;  // centre to contact point on the wall surface
    const Vec3 vi{p_.vx[i], p_.vy[i], p_.vz[i]}, wi{p_.wx[i], p_.wy[i], p_.wz[i]};
    const Vec3 vrel = vi + cross(wi * rci, nrm) - vw;
    Vec3 h{wl.hx[k], wl.hy[k], wl.hz[k]};
    const ContactResult res = contact_force<kAdhesion>(cc, nrm, delta, ri, p_.m[i], vrel, h, dt);
    wl.hx[k] = h.x, wl.hy[k] = h.y, wl.hz[k] = h.z;
    const Vec3 tq = cross(nrm, res.tangential) * rci;
    p_.fx[i] += res.force.x, p_.fy[i] += res.force.y, p_.fz[i] += res.force.z;
    p_.tx[i] += tq.x, p_.ty[i] += tq.y, p_.tz[i] += tq.z;
    if constexpr (kRolling) p_.roll[i] += cc.mu_ro * res.fn_abs * ri;
    on_wall -= res.force;
    max_ov = std::max(max_ov, delta / (2.0 * ri));
    ++contacts;
  }
  tl_wall_force_[static_cast<size_t>(t) * walls_.size() + w] += on_wall;
  tl_wall_max_[static_cast<size_t>(t) * walls_.size() + w] = max_ov;
  tl_wall_count_[static_cast<size_t>(t)] += contacts;
}

void System::step() {
  if (!initialized_) initialize();
  if (status_ != RunOutcome::Ok) return;
  const size_t n = p_.size();
  const double dt = cfg_.dt, h = 0.5 * dt;
  const int nt = threads_for(n);
  double vmax2 = 0, disp2 = 0;
  const bool perx = cfg_.domain.periodic[0], pery = cfg_.domain.periodic[1],
             perz = cfg_.domain.periodic[2];
  const auto& dlo = cfg_.domain.lo;
  const auto& dhi = cfg_.domain.hi;
  const double px = period_[0], py = period_[1], pz = period_[2];
  const double hx = half_period_[0], hy = half_period_[1], hz = half_period_[2];
  tl_max_.assign(static_cast<size_t>(nt), 0.0);
  tl_disp_.assign(static_cast<size_t>(nt), 0.0);
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    double vmax2_t = 0, disp2_t = 0;
    double* const X = p_.x.data();
    double* const Y = p_.y.data();
    double* const Z = p_.z.data();
    double* const VX = p_.vx.data();
    double* const VY = p_.vy.data();
    double* const VZ = p_.vz.data();
    double* const WX = p_.wx.data();
    double* const WY = p_.wy.data();
    double* const WZ = p_.wz.data();
    const double* const FX = p_.fx.data();
    const double* const FY = p_.fy.data();
    const double* const FZ = p_.fz.data();
    const double* const TX = p_.tx.data();
    const double* const TY = p_.ty.data();
    const double* const TZ = p_.tz.data();
    const double* const IM = p_.inv_m.data();
    const double* const II = p_.inv_I.data();
    const double* const X0 = x0_.data();
    const double* const Y0 = y0_.data();
    const double* const Z0 = z0_.data();
    const double lx = dlo[0], ly = dlo[1], lz = dlo[2], ux = dhi[0], uy = dhi[1], uz = dhi[2];
    const double pxl = px, pyl = py, pzl = pz, hxl = hx, hyl = hy, hzl = hz;
    const size_t b = n * static_cast<size_t>(t) / static_cast<size_t>(nt);
    const size_t e = n * static_cast<size_t>(t + 1) / static_cast<size_t>(nt);
    // Opening half kick and drift; wrap into the periodic box; the largest speed and the
    // largest displacement since the list build (max reductions: order-independent).
#pragma omp simd reduction(max : vmax2_t, disp2_t)
    for (size_t i = b; i < e; ++i) {
      const double im = IM[i], iI = II[i];
      const double vx = VX[i] + h * FX[i] * im, vy = VY[i] + h * FY[i] * im, vz = VZ[i] + h * FZ[i] * im;
      VX[i] = vx, VY[i] = vy, VZ[i] = vz;
      WX[i] += h * TX[i] * iI, WY[i] += h * TY[i] * iI, WZ[i] += h * TZ[i] * iI;
      double x = X[i] + dt * vx, y = Y[i] + dt * vy, z = Z[i] + dt * vz;
      if (perx) x += x < lx ? pxl : x >= ux ? -pxl : 0.0;
      if (pery) y += y < ly ? pyl : y >= uy ? -pyl : 0.0;
      if (perz) z += z < lz ? pzl : z >= uz ? -pzl : 0.0;
      X[i] = x, Y[i] = y, Z[i] = z;
      const double v2 = vx * vx + vy * vy + vz * vz;
      vmax2_t = std::max(vmax2_t, std::isfinite(v2) ? v2 : std::numeric_limits<double>::infinity());
      const double dx = min_image(x - X0[i], pxl, hxl);
      const double dy = min_image(y - Y0[i], pyl, hyl);
      const double dz = min_image(z - Z0[i], pzl, hzl);
      disp2_t = std::max(disp2_t, dx * dx + dy * dy + dz * dz);
    }
    tl_max_[static_cast<size_t>(t)] = vmax2_t;
    tl_disp_[static_cast<size_t>(t)] = disp2_t;
  });
  for (int q = 0; q < nt; ++q) {
    vmax2 = std::max(vmax2, tl_max_[static_cast<size_t>(q)]);
    disp2 = std::max(disp2, tl_disp_[static_cast<size_t>(q)]);
  }
  for (auto& w : walls_) {
    w.lo += w.velocity * dt;
    w.hi += w.velocity * dt;
  }
  time_ += dt;
  ++steps_;
  if (!(vmax2 <= cfg_.max_speed * cfg_.max_speed)) {
    set_status(RunOutcome::Unstable,
               std::isfinite(vmax2)
                   ? "runaway speed " + format_number(std::sqrt(vmax2)) + " m/s above the limit " +
                         format_number(cfg_.max_speed) + " m/s at step " + std::to_string(steps_)
                   : "non-finite velocity (NaN/Inf) at step " + std::to_string(steps_));
    return;
  }
  max_disp_ = std::sqrt(disp2);
  // No particle moved more than the largest speed times dt in this step.
  margin_moved_ += std::sqrt(vmax2) * dt;
  if (needs_rebuild()) build_lists();
  else if (2.0 * margin_moved_ > 0.999 * margin_) filter_candidates();
  (this->*force_kernel_)(true);
  if (!(last_overlap_ <= cfg_.overlap_abort)) {
    set_status(RunOutcome::Unstable,
               std::isfinite(last_overlap_)
                   ? "overlap ratio delta/2R = " + format_number(last_overlap_) +
                         " above the abort threshold " + format_number(cfg_.overlap_abort) +
                         " at step " + std::to_string(steps_) + ", t = " + format_number(time_ * 1e3) +
                         " ms (time step too large or impact too fast); largest: " +
                         describe_largest_overlap()
                   : "non-finite overlap (NaN/Inf) at step " + std::to_string(steps_));
  }
}

int64_t System::run(int64_t nsteps) {
  if (!initialized_) initialize();
  int64_t done = 0;
  while (done < nsteps && status_ == RunOutcome::Ok) {
    step();
    ++done;
  }
  return done;
}

double System::kinetic_energy() const {
  double e = 0;
  for (size_t i = 0; i < p_.size(); ++i) {
    if (kinematic_[i]) continue;
    e += 0.5 * p_.m[i] * (p_.vx[i] * p_.vx[i] + p_.vy[i] * p_.vy[i] + p_.vz[i] * p_.vz[i]);
    e += 0.5 / p_.inv_I[i] * (p_.wx[i] * p_.wx[i] + p_.wy[i] * p_.wy[i] + p_.wz[i] * p_.wz[i]);
  }
  return e;
}

double System::potential_energy() const {
  double e = 0;
  for (size_t i = 0; i < p_.size(); ++i) e += p_.m[i] * cfg_.gravity * p_.z[i];
  // Hertz elastic energy 8/15 E* sqrt(R*) delta^(5/2) of every contact.
  for (size_t i = 0; i < p_.size(); ++i)
    for (int64_t k = nb_offset_[i]; k < nb_offset_[i + 1]; ++k) {
      const size_t j = static_cast<size_t>(nb_index_[static_cast<size_t>(k)]);
      const Vec3 d = separation(i, j);
      const double delta = p_.r[i] + p_.r[j] - norm(d);
      if (delta > 0)
        e += 8.0 / 15.0 * pair_constants_.E_eff * std::sqrt(p_.r[i] * p_.r[j] / (p_.r[i] + p_.r[j])) *
             std::pow(delta, 2.5);
    }
  for (size_t w = 0; w < walls_.size(); ++w) {
    if (!walls_[w].active) continue;
    for (int32_t ii : wall_lists_[w].index) {
      const size_t i = static_cast<size_t>(ii);
      Vec3 nrm;
      const double dist = box_contact(walls_[w].lo, walls_[w].hi, {p_.x[i], p_.y[i], p_.z[i]}, nrm);
      const double delta = p_.r[i] - dist;
      if (delta > 0) e += 8.0 / 15.0 * wall_constants_[w].E_eff * std::sqrt(p_.r[i]) * std::pow(delta, 2.5);
    }
  }
  return e;
}

size_t System::memory_bytes() const {
  auto bytes = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  size_t b = 0;
  for (const auto* v : {&p_.x, &p_.y, &p_.z, &p_.vx, &p_.vy, &p_.vz, &p_.wx, &p_.wy, &p_.wz,
                        &p_.fx, &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.r, &p_.m, &p_.inv_m,
                        &p_.inv_I, &p_.roll, &x0_, &y0_, &z0_})
    b += bytes(*v);
  b += bytes(p_.id) + bytes(kinematic_) + bytes(nb_offset_) + bytes(nb_index_) +
       bytes(ct_offset_) + bytes(ct_index_) + bytes(hx_) + bytes(hy_) + bytes(hz_);
  for (const auto& tb : tbuf_)
    for (const auto* v : {&tb.fx, &tb.fy, &tb.fz, &tb.tx, &tb.ty, &tb.tz, &tb.roll}) b += bytes(*v);
  for (const auto& wl : wall_lists_) b += bytes(wl.index) + bytes(wl.hx) + bytes(wl.hy) + bytes(wl.hz);
  for (const auto& pb : batches_) b += pb.bytes();
  return b;
}

void System::remove_particles(const std::vector<size_t>& indices) {
  if (indices.empty()) return;
  const size_t n = p_.size();
  std::vector<int64_t> map(n, 0);
  for (size_t i : indices)
    if (i < n) map[i] = -1;
  int64_t next = 0;
  for (size_t i = 0; i < n; ++i) map[i] = map[i] < 0 ? -1 : next++;
  auto compact = [&](auto& v) {
    for (size_t i = 0; i < n; ++i)
      if (map[i] >= 0) v[static_cast<size_t>(map[i])] = v[i];
    v.resize(static_cast<size_t>(next));
  };
  for (auto* v : {&p_.x, &p_.y, &p_.z, &p_.vx, &p_.vy, &p_.vz, &p_.wx, &p_.wy, &p_.wz, &p_.fx,
                  &p_.fy, &p_.fz, &p_.tx, &p_.ty, &p_.tz, &p_.r, &p_.m, &p_.inv_m, &p_.inv_I,
                  &p_.roll, &x0_, &y0_, &z0_})
    compact(*v);
  compact(p_.id);
  compact(kinematic_);
  // Remap the contact candidates with their history (the map is monotonic, so each row
  // stays sorted); build_lists() below makes the neighbour list afresh and carries it over.
  std::vector<int64_t> off(static_cast<size_t>(next) + 1, 0);
  std::vector<int32_t> idx;
  std::vector<double> hx, hy, hz;
  for (size_t i = 0; i < n; ++i) {
    if (map[i] < 0) continue;
    for (int64_t k = ct_offset_[i]; k < ct_offset_[i + 1]; ++k) {
      const int64_t j = map[static_cast<size_t>(ct_index_[static_cast<size_t>(k)])];
      if (j < 0) continue;
      idx.push_back(static_cast<int32_t>(j));
      hx.push_back(hx_[static_cast<size_t>(k)]), hy.push_back(hy_[static_cast<size_t>(k)]),
          hz.push_back(hz_[static_cast<size_t>(k)]);
    }
    off[static_cast<size_t>(map[i]) + 1] = static_cast<int64_t>(idx.size());
  }
  ct_offset_ = std::move(off), ct_index_ = std::move(idx);
  hx_ = std::move(hx), hy_ = std::move(hy), hz_ = std::move(hz);
  nb_offset_.assign(static_cast<size_t>(next) + 1, 0);
  nb_index_.clear();
  for (auto& wl : wall_lists_) {
    WallList fresh;
    for (size_t k = 0; k < wl.index.size(); ++k) {
      const int64_t j = map[static_cast<size_t>(wl.index[k])];
      if (j < 0) continue;
      fresh.index.push_back(static_cast<int32_t>(j));
      fresh.hx.push_back(wl.hx[k]), fresh.hy.push_back(wl.hy[k]), fresh.hz.push_back(wl.hz[k]);
    }
    wl = std::move(fresh);
  }
  for (size_t t = 1; t < tbuf_.size(); ++t)
    for (auto* v : {&tbuf_[t].fx, &tbuf_[t].fy, &tbuf_[t].fz, &tbuf_[t].tx, &tbuf_[t].ty,
                    &tbuf_[t].tz, &tbuf_[t].roll})
      v->assign(static_cast<size_t>(next), 0.0);
  // Forces stay those of the last step (the removed particles were far from the rest); the
  // lists are rebuilt so history carries over. Recomputing forces here would advance the
  // tangential springs twice in one step.
  build_lists();
}

}  // namespace ss
