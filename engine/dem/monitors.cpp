// The stability monitors and diagnostics of a System, declared in monitors.hpp.
#include "engine/dem/monitors.hpp"

#include <algorithm>
#include <cmath>

#include "engine/input_error.hpp"

namespace ss {

void ForcePassTally::reset(int threads, size_t nw) {
  pairs.assign(static_cast<size_t>(threads), PairTally{});
  walls.assign(static_cast<size_t>(threads) * nw, WallTally{});
}

void ContactMonitor::collect(const ForcePassTally& tally, int nt, size_t nw, double time) {
  // The largest overlap per contact kind ([0] pairs, [1 + w] wall w), and over all.
  overlap_now_.assign(1 + nw, 0.0);
  size_t pairs = 0, walls = 0;
  for (size_t q = 0; q < static_cast<size_t>(nt); ++q) {
    overlap_now_[0] = std::max(overlap_now_[0], tally.pairs[q].max_overlap);
    for (size_t w = 0; w < nw; ++w)
      overlap_now_[1 + w] = std::max(overlap_now_[1 + w], tally.walls[q * nw + w].max_overlap);
    pairs += tally.pairs[q].contacts;
    for (size_t w = 0; w < nw; ++w) walls += tally.walls[q * nw + w].contacts;
  }
  last_overlap_ = *std::max_element(overlap_now_.begin(), overlap_now_.end());
  counts_.pair_contacts = pairs;
  counts_.wall_contacts = walls;
  wall_force_.assign(nw, Vec3{});
  for (size_t q = 0; q < static_cast<size_t>(nt); ++q)
    for (size_t w = 0; w < nw; ++w) wall_force_[w] += tally.walls[q * nw + w].on_wall;
  if (overlap_seen_.size() != 1 + nw) overlap_seen_.resize(1 + nw, 0.0);
  for (size_t k = 0; k <= nw; ++k) overlap_seen_[k] = std::max(overlap_seen_[k], overlap_now_[k]);
  // Not `!(<=)`: a NaN overlap is no new maximum (the step's own check reports it).
  if (last_overlap_ > max_overlap_seen_) {
    max_overlap_seen_ = last_overlap_;
    max_overlap_time_ = time;
  }
}

std::vector<std::pair<std::string, double>> ContactMonitor::by_contact(
    const std::vector<BoxWall>& walls) const {
  std::vector<std::pair<std::string, double>> out;
  out.emplace_back("pairs", overlap_seen_.empty() ? 0.0 : overlap_seen_[0]);
  for (size_t w = 0; w < walls.size(); ++w)
    out.emplace_back(walls[w].name.empty() ? "wall_" + std::to_string(w) : walls[w].name,
                     1 + w < overlap_seen_.size() ? overlap_seen_[1 + w] : 0.0);
  return out;
}

std::string speed_problem(double vmax2, double max_speed, int64_t step) {
  if (vmax2 <= max_speed * max_speed) return {};
  return std::isfinite(vmax2)
             ? "runaway speed " + format_number(std::sqrt(vmax2)) + " m/s above the limit " +
                   format_number(max_speed) + " m/s at step " + std::to_string(step)
             : "non-finite velocity (NaN/Inf) at step " + std::to_string(step);
}

std::string overlap_reason(double ratio, double abort, int64_t step, double time,
                           const std::string& largest) {
  return "overlap ratio delta/2R = " + format_number(ratio) + " above the abort threshold " +
         format_number(abort) + " at step " + std::to_string(step) +
         ", t = " + format_number(time * 1e3) +
         " ms (time step too large or impact too fast); largest: " + largest;
}

std::string non_finite_overlap_reason(int64_t step) {
  return "non-finite overlap (NaN/Inf) at step " + std::to_string(step);
}

namespace {

std::string um(double v) { return format_number(v * 1e6); }
double speed_against(const ParticleStore& p, size_t i, Vec3 other) {
  return norm(Vec3{p.vx[i], p.vy[i], p.vz[i]} - other);
}

}  // namespace

std::string describe_largest_overlap(const ParticleStore& p, const PeriodicBox& box,
                                     const ContactCandidates& candidates,
                                     const std::vector<BoxWall>& walls,
                                     const WallCandidates& wall_candidates) {
  double best = -1;
  std::string text;
  const auto& off = candidates.offsets();
  const auto& idx = candidates.partners();
  for (size_t i = 0; i + 1 < off.size() && i < p.size(); ++i) {
    for (int64_t k = off[i]; k < off[i + 1]; ++k) {
      const size_t j = static_cast<size_t>(idx[static_cast<size_t>(k)]);
      const Vec3 d = box.separation(p, i, j);
      const double delta = p.r[i] + p.r[j] - std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
      const double ratio = delta / (2.0 * std::min(p.r[i], p.r[j]));
      if (!(ratio > best)) continue;
      best = ratio;
      text = "particles " + std::to_string(i) + " and " + std::to_string(j) + " (R " + um(p.r[i]) +
             " and " + um(p.r[j]) + " um) at (" + um(p.x[i]) + ", " + um(p.y[i]) + ", " +
             um(p.z[i]) + ") um, approach speed " +
             format_number(speed_against(p, i, Vec3{p.vx[j], p.vy[j], p.vz[j]})) + " m/s";
    }
  }
  for (size_t w = 0; w < walls.size() && w < wall_candidates.size(); ++w) {
    if (!walls[w].active) continue;
    for (const int32_t ii : wall_candidates[w].index) {
      const size_t i = static_cast<size_t>(ii);
      Vec3 nrm;
      const double dist = box_contact(walls[w].lo, walls[w].hi, {p.x[i], p.y[i], p.z[i]}, nrm);
      const double ratio = (p.r[i] - dist) / (2.0 * p.r[i]);
      if (!(ratio > best)) continue;
      best = ratio;
      text = "particle " + std::to_string(i) + " (R " + um(p.r[i]) + " um) and wall " +
             walls[w].name + " at (" + um(p.x[i]) + ", " + um(p.y[i]) + ", " + um(p.z[i]) +
             ") um, speed against the wall " +
             format_number(speed_against(p, i, walls[w].velocity)) + " m/s";
    }
  }
  return best > 0 ? "delta/2R " + format_number(best) + " between " + text : "no contact";
}

double kinetic_energy(const ParticleStore& p) {
  double e = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    if (p.kinematic[i]) continue;
    e += 0.5 * p.m[i] * (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
    e += 0.5 / p.inv_I[i] * (p.wx[i] * p.wx[i] + p.wy[i] * p.wy[i] + p.wz[i] * p.wz[i]);
  }
  return e;
}

double potential_energy(const ParticleStore& p, const PeriodicBox& box, double gravity,
                        const NeighbourList& list, const ContactConstants& pair_constants,
                        const std::vector<BoxWall>& walls, const WallCandidates& wall_candidates,
                        const std::vector<ContactConstants>& wall_constants) {
  double e = 0;
  for (size_t i = 0; i < p.size(); ++i) e += p.m[i] * gravity * p.z[i];
  // Hertz elastic energy 8/15 E* sqrt(R*) delta^(5/2) of every contact.
  const auto& off = list.offsets();
  const auto& idx = list.partners();
  for (size_t i = 0; i < p.size(); ++i)
    for (int64_t k = off[i]; k < off[i + 1]; ++k) {
      const size_t j = static_cast<size_t>(idx[static_cast<size_t>(k)]);
      const Vec3 d = box.separation(p, i, j);
      const double delta = p.r[i] + p.r[j] - norm(d);
      if (delta > 0)
        e += 8.0 / 15.0 * pair_constants.E_eff * std::sqrt(p.r[i] * p.r[j] / (p.r[i] + p.r[j])) *
             std::pow(delta, 2.5);
    }
  for (size_t w = 0; w < walls.size(); ++w) {
    if (!walls[w].active) continue;
    for (int32_t ii : wall_candidates[w].index) {
      const size_t i = static_cast<size_t>(ii);
      Vec3 nrm;
      const double dist = box_contact(walls[w].lo, walls[w].hi, {p.x[i], p.y[i], p.z[i]}, nrm);
      const double delta = p.r[i] - dist;
      if (delta > 0)
        e += 8.0 / 15.0 * wall_constants[w].E_eff * std::sqrt(p.r[i]) * std::pow(delta, 2.5);
    }
  }
  return e;
}

}  // namespace ss
