// The samplers of the blade's sweep (heap profiles, flow zones, small/large particles, blade
// force) and the removal of escaped powder; see samplers.hpp.
#include "engine/scenes/spreading/samplers.hpp"

#include <algorithm>

#include "engine/scenes/spreading/particle_views.hpp"

namespace ss {

analysis::HeapGeometry heap_geometry(const SpreadingParams& P, double blade_front) {
  analysis::HeapGeometry g;
  g.blade_front_x = blade_front;
  g.floor_z = blade_front < 0 ? P.spreading_height : 0.0;
  g.width = P.width;
  return g;
}

HeapProfileSampler::HeapProfileSampler(const SpreadingParams& P) : P_(P) {
  if (!P.record_heap) return;
  for (int k = 0; k < P.heap_samples; ++k) {
    const double f = P.heap_samples == 1
                         ? P.heap_from
                         : P.heap_from + (P.heap_to - P.heap_from) * k / (P.heap_samples - 1);
    targets_.push_back(f * P.spreading_length);
  }
}

void HeapProfileSampler::observe(const System& sys, double blade_front) {
  if (!(next_ < targets_.size() && blade_front >= targets_[next_])) return;
  const auto h = analysis::measure_heap(view_of(sys.particles()), heap_geometry(P_, blade_front));
  samples_.push_back(h.sample);
  profiles_.push_back(h.profile_json()["heap_profile"]);
  ++next_;
}

void HeapProfileSampler::write(Result& res) const {
  if (!P_.record_heap) return;
  // A heap that already hangs over the plate's far end is cut by the edge (its length and
  // angle are those of the edge, not of the heap): such samples stay in RA_series, marked,
  // but not in the summaries.
  std::vector<analysis::HeapSample> valid;
  std::vector<bool> cut;
  for (const auto& s : samples_) {
    cut.push_back(s.blade_x + s.L_heap > P_.spreading_length);
    if (!cut.back()) valid.push_back(s);
  }
  const auto summary = analysis::summarise_recoating_angles(valid, 0.0, P_.spreading_length, 0.2);
  json ra = summary.to_json();
  json series = json::array();
  for (size_t k = 0; k < samples_.size(); ++k) {
    json one = samples_[k].to_json();
    one["blade_fraction"] = samples_[k].blade_x / P_.spreading_length;
    one["reaches_plate_end"] = static_cast<bool>(cut[k]);
    series.push_back(one);
  }
  ra["RA_series"] = series;
  ra["RA_samples_reaching_plate_end"] = samples_.size() - valid.size();
  res.metrics.update(ra);
  res.series["heap_profiles"] = profiles_;
}

FlowSnapshotSampler::FlowSnapshotSampler(const SpreadingParams& P)
    : P_(P), target_(P.flow_snapshot_fraction * P.spreading_length), done_(!P.record_flow) {}

void FlowSnapshotSampler::observe(const System& sys, double blade_front) {
  if (done_ || !(blade_front >= target_)) return;
  const analysis::ParticleView v = view_of(sys.particles());
  const auto h = analysis::measure_heap(v, heap_geometry(P_, blade_front));
  flow_ = analysis::classify_flow_zones(v, h.heap_indices, P_.blade_speed);
  snapshot_ = flow_.snapshot_json(v)["flow_snapshot"];
  snapshot_["blade_x_mm"] = blade_front * 1e3;
  done_ = true;
}

void FlowSnapshotSampler::write(Result& res) const {
  if (!P_.record_flow || !done_) return;
  res.metrics.update(flow_.to_json());
  res.series["flow_snapshot"] = snapshot_;
}

SmallLargeSampler::SmallLargeSampler(const SpreadingParams& P, const SupplyPowder& supply,
                                     const BladeTravel& travel)
    : P_(P), r_small_(0.5 * supply.D10), r_large_(0.5 * supply.D90) {
  if (!P.record_segregation) return;
  const double x0 = travel.start_x;
  for (int k = 0; k < P.small_large_samples; ++k)
    targets_.push_back(x0 + (P.spreading_length - x0) * (k + 0.5) / P.small_large_samples);
}

void SmallLargeSampler::observe(const System& sys, double blade_front) {
  if (!(next_ < targets_.size() && blade_front >= targets_[next_])) return;
  const ParticleStore& p = sys.particles();
  const analysis::HeapGeometry g = heap_geometry(P_, blade_front);
  if (blade_front < 0) {
    // Over the supply the undisturbed powder ahead touches the heap, so there the heap is
    // the moving powder connected to the blade (|v| above 10 % of the blade speed).
    OwnedParticles moving;
    const double vmin2 = 0.01 * P_.blade_speed * P_.blade_speed;
    for (size_t i = 0; i < p.size(); ++i)
      if (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i] > vmin2) moving.add(p, i);
    const analysis::ParticleView v = moving.view();
    const auto h = analysis::measure_heap(v, g);
    samples_.push_back(analysis::sample_small_large(v, h.heap_indices, r_small_, r_large_,
                                                    blade_front, P_.spreading_height));
  } else {
    const analysis::ParticleView v = view_of(p);
    const auto h = analysis::measure_heap(v, g);
    samples_.push_back(
        analysis::sample_small_large(v, h.heap_indices, r_small_, r_large_, blade_front, 0.0));
  }
  ++next_;
}

void SmallLargeSampler::write(Result& res) const {
  res.metrics.update(analysis::small_large_series_json(samples_));
}

BladeForceSampler::BladeForceSampler(const SpreadingParams& P, const BladeTravel& travel)
    : P_(P), stride_(std::max<int64_t>(1, travel.steps / std::max(1, P.blade_force_points))) {}

void BladeForceSampler::observe(const Vec3& f, double time, double blade_front, bool last_step) {
  if (!P_.record_blade_force) return;
  const double fa = norm(f);
  max_ = std::max(max_, fa);
  sum_ += fa, ++n_;
  win_fx_ += f.x, win_fz_ += f.z, win_max_ = std::max(win_max_, fa), ++win_n_;
  if (win_n_ == stride_ || last_step) {
    t_.push_back(time), x_.push_back(blade_front * 1e3);
    fx_.push_back(win_fx_ / static_cast<double>(win_n_));
    fz_.push_back(win_fz_ / static_cast<double>(win_n_));
    fmax_.push_back(win_max_);
    win_fx_ = win_fz_ = win_max_ = 0, win_n_ = 0;
  }
}

void BladeForceSampler::write(Result& res) const {
  if (!P_.record_blade_force) return;
  res.metrics["blade_force_max_N"] = max_;
  res.metrics["blade_force_mean_N"] = n_ ? sum_ / static_cast<double>(n_) : 0.0;
  res.series["blade_force"] = {
      {"t_s", t_}, {"blade_x_mm", x_}, {"Fx_N", fx_}, {"Fz_N", fz_}, {"F_max_N", fmax_}};
}

SweepSamplers::SweepSamplers(const SpreadingParams& P, const SupplyPowder& supply,
                             const BladeTravel& travel)
    : P_(P), heap_(P), flow_(P), small_large_(P, supply, travel), blade_force_(P, travel) {}

void SweepSamplers::observe(const System& sys, size_t blade_wall, double blade_front,
                            bool last_step) {
  blade_force_.observe(sys.wall_force(blade_wall), sys.time(), blade_front, last_step);
  heap_.observe(sys, blade_front);
  flow_.observe(sys, blade_front);
  small_large_.observe(sys, blade_front);
}

void SweepSamplers::write(Result& res, bool state_ok) const {
  if (P_.record_segregation && state_ok) small_large_.write(res);
  heap_.write(res);
  flow_.write(res);
  blade_force_.write(res);
}

EscapedPowderRemoval::EscapedPowderRemoval(const SpreadingParams& P, const SupplyPowder& supply)
    : x_beyond_(P.spreading_length + 2.0 * supply.r_max()), z_below_(-(2.0 * supply.r_max())) {}

void EscapedPowderRemoval::remove_from(System& sys) {
  const ParticleStore& p = sys.particles();
  std::vector<size_t> out;
  for (size_t i = 0; i < p.size(); ++i)
    if (p.x[i] > x_beyond_ || p.z[i] < z_below_) out.push_back(i);
  if (out.empty()) return;
  sys.remove_particles(out);
  removed_ += out.size();
}

}  // namespace ss
