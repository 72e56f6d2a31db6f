// The DEM System of system.hpp: set-up, the step, and the force pass composed of the pair
// pass, the wall passes and the closing half kick in one parallel region.
#include "engine/dem/system.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "engine/dem/cell_grid.hpp"
#include "engine/dem/thread_team.hpp"
#include "engine/input_error.hpp"

namespace ss {

System::System(SystemConfig cfg) : cfg_(std::move(cfg)) {}

size_t System::add_particle(double radius, const Vec3& pos, const Vec3& vel, const Vec3& w,
                            int64_t id) {
  if (!(radius > 0) || !std::isfinite(radius)) throw InputError("radius", "must be > 0");
  const double m = cfg_.material.rho * 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
  const size_t i = p_.append_zeroed();
  p_.x[i] = pos.x, p_.y[i] = pos.y, p_.z[i] = pos.z;
  p_.vx[i] = vel.x, p_.vy[i] = vel.y, p_.vz[i] = vel.z;
  p_.wx[i] = w.x, p_.wy[i] = w.y, p_.wz[i] = w.z;
  p_.r[i] = radius;
  p_.m[i] = m;
  p_.inv_m[i] = 1.0 / m;
  p_.inv_I[i] = 1.0 / (0.4 * m * radius * radius);
  p_.id[i] = id >= 0 ? id : static_cast<int64_t>(i + 1);
  return i;
}

size_t System::add_wall(const BoxWall& w) {
  walls_.push_back(w);
  return walls_.size() - 1;
}

void System::set_kinematic(size_t i) {
  p_.kinematic.at(i) = 1;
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

void System::initialize() {
  validate_and_wrap();
  resolve_effects();
  if (p_.size() >= kSortMinParticles) sort_spatially();
  const size_t n = p_.size();
  pair_forces_.reset_buffers(n, cfg_.threads);
  wall_candidates_.reset(walls_.size());
  list_.clear(n);
  candidates_.clear();
  if (!(cfg_.candidate_margin > 0 && cfg_.candidate_margin <= 1))
    throw InputError("candidate_margin", "must be in (0, 1] (a fraction of the skin), got " +
                                             format_number(cfg_.candidate_margin));
  candidates_.set_margin(cfg_.candidate_margin * cfg_.skin);
  initialized_ = true;
  build_lists();
  (this->*force_kernel_)(false);
}

// Checks the set-up, chooses the skin, and puts every centre inside the periodic box.
void System::validate_and_wrap() {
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
    box_.period[a] = L;
    box_.half[a] = 0.5 * L;
    std::vector<double>& c = a == 0 ? p_.x : a == 1 ? p_.y : p_.z;
    for (double& v : c) v -= L * std::floor((v - cfg_.domain.lo[a]) / L);
  }
}

// Effects resolved once: each kernel is compiled with exactly the terms the scene needs.
// Rolling friction anywhere compiles the rolling terms in everywhere (a zero mu_ro then adds
// exact zeros); adhesion is chosen per contact type.
void System::resolve_effects() {
  pair_constants_ = ContactConstants::make(cfg_.material, cfg_.material,
                                           cfg_.contact[static_cast<int>(ContactType::PoPo)]);
  const bool general = cfg_.force_general_kernel;
  const bool adhesion = general || pair_constants_.adhesive();
  bool rolling = general || pair_constants_.rolling();
  wall_constants_.clear();
  for (const auto& w : walls_) {
    const auto c = ContactConstants::make(cfg_.material, wall_material(w),
                                          cfg_.contact[static_cast<int>(w.type)]);
    wall_constants_.push_back(c);
    rolling = rolling || c.rolling();
  }
  wall_kernels_.clear();
  for (const auto& c : wall_constants_)
    wall_kernels_.push_back(wall_kernel(general || c.adhesive(), rolling));
  if (adhesion && rolling)
    force_kernel_ = &System::forces<true, true>, kernel_name_ = "adhesion+rolling";
  else if (adhesion)
    force_kernel_ = &System::forces<true, false>, kernel_name_ = "adhesion";
  else if (rolling)
    force_kernel_ = &System::forces<false, true>, kernel_name_ = "rolling";
  else
    force_kernel_ = &System::forces<false, false>, kernel_name_ = "hertz-mindlin";
  if (general) kernel_name_ = "general";
}

// Orders particles cell by cell (z, then y, then x) so that neighbours sit close together
// in memory; ids keep their identity for output. The grid's kFixedWidth layout is the
// rounding this sort has always used (the order, and so every sum, depends on it).
void System::sort_spatially() {
  double rmax = 0;
  for (double r : p_.r) rmax = std::max(rmax, r);
  const CellGrid grid(p_.x.data(), p_.y.data(), p_.z.data(), p_.size(),
                      std::max(2.0 * rmax + cfg_.skin, 1e-12), {}, CellGrid::Layout::kFixedWidth);
  const std::vector<int32_t>& by_cell = grid.points_by_cell();
  p_.permute(std::vector<size_t>(by_cell.begin(), by_cell.end()));
}

void System::build_lists() {
  list_.build(p_, cfg_.domain, box_, cfg_.skin, cfg_.threads);
  filter_candidates();
  wall_candidates_.build(walls_, p_, cfg_.skin);
}

void System::filter_candidates() {
  const int64_t longest_row = candidates_.filter(list_, p_, box_, cfg_.threads);
  pair_forces_.plan(candidates_, longest_row, threads_now(), cfg_.threads);
}

bool System::needs_rebuild() const {
  const double moved = list_.max_displacement();
  if (2.0 * moved > cfg_.skin) return true;
  return moved + wall_candidates_.largest_move(walls_) > cfg_.skin;
}

template <bool kAdhesion, bool kRolling>
void System::forces(bool kick) {
  const int nt = threads_now();
  const size_t nw = walls_.size();
  const double dt = cfg_.dt;
  tally_.reset(nt, nw);
  // The steps' loops are work-shared (orphaned `omp for`), see thread_team.hpp.
  run_team(nt, [&]() {
    const int t = omp_get_thread_num();
    const size_t tq = static_cast<size_t>(t);
    pair_forces_.clear_loads<kRolling>(t, p_);
    tally_.pairs[tq] =
        pair_forces_.add_forces<kAdhesion, kRolling>(t, p_, candidates_, pair_constants_, box_, dt);
    pair_forces_.collect_loads<kRolling>(nt, p_, cfg_.gravity);
    for (size_t w = 0; w < nw; ++w)
      if (walls_[w].active)
        tally_.walls[tq * nw + w] =
            wall_kernels_[w](walls_[w], wall_constants_[w], wall_candidates_[w], p_, dt);
    Integrator::close_step<kRolling>(p_, dt, kick);
  });
  monitor_.collect(tally_, nt, nw, time_);
}

void System::step() {
  if (!initialized_) initialize();
  if (status_ != RunOutcome::Ok) return;
  const double dt = cfg_.dt;
  const DriftExtrema drift =
      integrator_.kick_and_drift(p_, cfg_.domain, box_, list_, dt, threads_now());
  for (auto& w : walls_) {
    w.lo += w.velocity * dt;
    w.hi += w.velocity * dt;
  }
  time_ += dt;
  ++steps_;
  if (const std::string why = speed_problem(drift.vmax2, cfg_.max_speed, steps_); !why.empty()) {
    set_status(RunOutcome::Unstable, why);
    return;
  }
  list_.set_max_displacement(std::sqrt(drift.disp2));
  // No particle moved more than the largest speed times dt in this step.
  candidates_.add_motion(std::sqrt(drift.vmax2) * dt);
  if (needs_rebuild())
    build_lists();
  else if (candidates_.stale())
    filter_candidates();
  (this->*force_kernel_)(true);
  const std::string why = overlap_problem(monitor_.last_max_overlap(), cfg_.overlap_abort, steps_,
                                          time_, [&] { return describe_largest_overlap(); });
  if (!why.empty()) set_status(RunOutcome::Unstable, why);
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

std::string System::describe_largest_overlap() const {
  return ss::describe_largest_overlap(p_, box_, candidates_, walls_, wall_candidates_);
}

double System::potential_energy() const {
  return ss::potential_energy(p_, box_, cfg_.gravity, list_, pair_constants_, walls_,
                              wall_candidates_, wall_constants_);
}

size_t System::memory_bytes() const {
  return p_.bytes() + list_.bytes() + candidates_.bytes() + wall_candidates_.bytes() +
         pair_forces_.bytes();
}

void System::remove_particles(const std::vector<size_t>& indices) {
  if (indices.empty()) return;
  const size_t n = p_.size();
  std::vector<int64_t> new_index(n, 0);
  for (size_t i : indices)
    if (i < n) new_index[i] = -1;
  int64_t next = 0;
  for (size_t i = 0; i < n; ++i) new_index[i] = new_index[i] < 0 ? -1 : next++;
  const size_t kept = static_cast<size_t>(next);
  p_.compact(new_index, kept);
  // The candidates keep their history; the neighbour list is made afresh by build_lists()
  // below, which carries the history over (and takes new reference positions).
  candidates_.remap(new_index, kept);
  list_.clear(kept);
  wall_candidates_.remap(new_index);
  pair_forces_.resize_buffers(kept);
  // Forces stay those of the last step (the removed particles were far from the rest); the
  // lists are rebuilt so history carries over. Recomputing forces here would advance the
  // tangential springs twice in one step.
  build_lists();
}

}  // namespace ss
