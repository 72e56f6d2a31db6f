// The phases of a spreading run: release and rest, the blade's sweep, settle; see phases.hpp.
#include "engine/scenes/spreading/phases.hpp"

#include <algorithm>
#include <cmath>

namespace ss {

SpreadingRun::SpreadingRun(const CommonScene& c, const SpreadingParams& P, const RunOptions& opts,
                           const SupplyPowder& supply, int64_t planned_steps)
    : P_(P),
      supply_(supply),
      sys_(spreading_config(c, P, opts.threads)),
      blade_(set_up_spreading_system(sys_, c, P, supply)),
      progress_(opts, supply.radii.size()),
      removal_(P, supply),
      snapshots_(P.vtk_times, sys_.dt(), opts.out_dir),
      checkpoints_(opts),
      planned_(planned_steps) {
  const double dt = sys_.dt(), H = P.spreading_height;
  rest_steps_ = std::llround(P.rest_time / dt);
  const double fall = c.gravity > 0 ? std::sqrt(2.0 * (supply.top_z - H) / c.gravity) : 0.0;
  release_steps_ = std::min<int64_t>(rest_steps_, static_cast<int64_t>(std::ceil(fall / dt)));
  settle_steps_ = std::llround(P.settle_time / dt);
  snapshots_.take_due(sys_);  // a snapshot at t = 0 is the generated powder
}

template <class Archive, class Self>
void SpreadingRun::state_fields(Archive& a, Self& s) {
  if constexpr (Archive::kLoading)
    s.sys_.load_state(a);
  else
    s.sys_.save_state(a);
  auto& at = s.at_;
  a(at.phase, at.rest.end_time_s, at.rest.ke_per_particle_J, at.rest.ended_by_ke_threshold,
    at.travel.start_x, at.travel.steps, at.sweep_steps, at.blade_end_x, at.settle_end);
  a(s.planned_, s.done_, s.particle_steps_);
  EscapedPowderRemoval::state_fields(a, s.removal_);
  VtkSnapshotSchedule::state_fields(a, s.snapshots_);
  if (at.phase == SpreadingProgress::Phase::rest) return;
  if constexpr (Archive::kLoading) s.samplers_.emplace(s.P_, s.supply_, at.travel);
  SweepSamplers::state_fields(a, *s.samplers_);
}

void SpreadingRun::resume_from_checkpoint() {
  const std::optional<Checkpoint> c = checkpoints_.newest();
  if (!c) return;
  StateReader in(c->payload, "payload");
  state_fields(in, *this);
  in.expect_end();
  checkpoints_.resumed_at(sys_.steps());
}

bool SpreadingRun::pause_point() {
  if (checkpoints_.pause_point(sys_.steps(), [&](StateWriter& out) { state_fields(out, *this); }))
    return true;
  sys_.set_status(RunOutcome::Cancelled, "cancelled");
  return false;
}

void SpreadingRun::report_progress(const char* phase) {
  progress_.update(phase, sys_.time(), static_cast<double>(done_) / static_cast<double>(planned_),
                   done_);
}

// With checkpoints the next pause point stops a cancelled run, after writing one.
void SpreadingRun::stop_if_cancelled() {
  if (progress_.cancelled() && !checkpoints_.enabled())
    sys_.set_status(RunOutcome::Cancelled, "cancelled");
}

bool SpreadingRun::advance(int64_t n, const char* phase) {
  const double np = static_cast<double>(sys_.particles().size());
  const int64_t k = sys_.run(n);
  done_ += k;
  particle_steps_ += np * static_cast<double>(k);
  if (sys_.steps() % P_.removal_interval == 0 || k < n) removal_.remove_from(sys_);
  snapshots_.take_due(sys_);
  report_progress(phase);
  stop_if_cancelled();
  return sys_.status() == RunOutcome::Ok;
}

int64_t SpreadingRun::chunk_to_boundary(int64_t left) const {
  int64_t n = std::min<int64_t>(left, P_.removal_interval - sys_.steps() % P_.removal_interval);
  if (const auto snap = snapshots_.next_step_after(sys_.steps()))
    n = std::min<int64_t>(n, *snap - sys_.steps());
  return n;
}

RestOutcome SpreadingRun::release_and_rest() {
  if (at_.phase != SpreadingProgress::Phase::rest) return at_.rest;
  RestOutcome out;
  double rest_ke = 0;
  while (sys_.steps() < rest_steps_ && pause_point()) {
    const bool releasing = sys_.steps() < release_steps_;
    const int64_t limit = releasing ? release_steps_ : rest_steps_;
    if (!advance(chunk_to_boundary(limit - sys_.steps()), releasing ? "release" : "rest")) break;
    if (P_.rest_ke_threshold && sys_.steps() >= release_steps_ && !sys_.particles().x.empty()) {
      rest_ke = sys_.kinetic_energy() / static_cast<double>(sys_.particles().size());
      if (rest_ke < *P_.rest_ke_threshold && sys_.steps() < rest_steps_) {
        out.ended_by_ke_threshold = true;
        break;
      }
    }
  }
  out.end_time_s = sys_.time();
  if (!sys_.particles().x.empty())
    rest_ke = sys_.kinetic_energy() / static_cast<double>(sys_.particles().size());
  out.ke_per_particle_J = rest_ke;
  at_.rest = out;
  return out;
}

BladeTravel SpreadingRun::start_blade() {
  if (at_.phase != SpreadingProgress::Phase::rest) return at_.travel;
  const ParticleStore& p = sys_.particles();
  double x_min = -P_.supply_length;
  for (size_t i = 0; i < p.size(); ++i) x_min = std::min(x_min, p.x[i] - p.r[i]);
  BladeTravel travel;
  travel.start_x = x_min - 0.5 * supply_.r_min();
  const double x_end = P_.spreading_length + P_.blade_thickness;
  travel.steps =
      static_cast<int64_t>(std::ceil((x_end - travel.start_x) / (P_.blade_speed * sys_.dt())));
  planned_ = done_ + travel.steps + settle_steps_;
  BoxWall& b = sys_.walls()[blade_];
  b.lo.x = travel.start_x - P_.blade_thickness;
  b.hi.x = travel.start_x;
  b.velocity = {P_.blade_speed, 0, 0};
  b.active = true;
  at_.travel = travel;
  at_.phase = SpreadingProgress::Phase::sweep;
  samplers_.emplace(P_, supply_, at_.travel);
  return travel;
}

double SpreadingRun::sweep() {
  if (at_.phase != SpreadingProgress::Phase::sweep) return at_.blade_end_x;
  int64_t& k = at_.sweep_steps;
  bool ok = sys_.status() == RunOutcome::Ok;
  while (ok && k < at_.travel.steps && pause_point()) {
    const double np = static_cast<double>(sys_.particles().size());
    sys_.step();
    ++k, ++done_;
    particle_steps_ += np;
    if (sys_.status() != RunOutcome::Ok) break;
    snapshots_.take_due(sys_);
    const bool last = k == at_.travel.steps;
    samplers_->observe(sys_, blade_, blade_front(), last);
    if (sys_.steps() % P_.removal_interval == 0 || last) {
      removal_.remove_from(sys_);
      report_progress("spreading");
      stop_if_cancelled();
    }
    ok = sys_.status() == RunOutcome::Ok;
  }
  at_.blade_end_x = blade_front();
  // Past the plate's end nothing is left to push; the blade stops and costs nothing more.
  BoxWall& b = sys_.walls()[blade_];
  b.velocity = {0, 0, 0};
  b.active = false;
  at_.settle_end = sys_.steps() + settle_steps_;
  at_.phase = SpreadingProgress::Phase::settle;
  return at_.blade_end_x;
}

void SpreadingRun::settle() {
  if (at_.phase != SpreadingProgress::Phase::settle) return;
  const int64_t settle_end = at_.settle_end;
  while (sys_.status() == RunOutcome::Ok && sys_.steps() < settle_end && pause_point())
    if (!advance(chunk_to_boundary(settle_end - sys_.steps()), "settle")) break;
  at_.phase = SpreadingProgress::Phase::analysis;
}

void SpreadingRun::begin_analysis() {
  report_progress("analysis");
  if (sys_.status() == RunOutcome::Ok) removal_.remove_from(sys_);
}

}  // namespace ss
