// `spreading`: generation in the supply box, release and rest on the feeding plate, the blade's
// sweep across the step and the building plate, settle, analysis (spreading-scene.md,
// metrics.md).
//
// Particle classes at the end (each particle in exactly one, so deposited + heap + removed =
// generated):
//   removed:   taken out during the run or by the final pass: centre more than one largest
//              diameter past the far end of the building plate, or below z = -d_max (fell off
//              an edge);
//   deposited: centre over the building plate (0 <= x <= L_spreading), z >= 0, and behind
//              the blade's front face (all of the plate once the blade has passed its end);
//   heap:      everything else still in the system: in front of the blade (the heap and any
//              ejected particles), hanging or falling beyond the plate's far end but not yet
//              past the removal line, and powder left over the feeding plate (x < 0); the last
//              two are also reported on their own.
#include "engine/scenes/spreading.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numbers>

#include "engine/analysis/bed_metrics.hpp"
#include "engine/analysis/heap_metrics.hpp"
#include "engine/analysis/segregation.hpp"
#include "engine/contact_law.hpp"
#include "engine/scenes/spreading/setup.hpp"
#include "engine/scenes/packing_state.hpp"
#include "engine/vtk_writer.hpp"

namespace ss {
namespace {

using analysis::ParticleView;

// Single-core throughput of this scene on the development machine, in bound particle-steps
// (estimate()'s upper bound) per second of one core: spreading-smoke 1.77e7 and
// spreading-quick 1.58e7 (medians of 6 and 3 runs) with the batched kernel (a forecast for
// estimates).
constexpr double kMeasuredParticleStepsPerS = 1.6e7;

// A particle subset with its own arrays (the analysis functions take SoA views).
struct OwnedParticles {
  std::vector<double> x, y, z, r, vx, vy, vz, wx, wy, wz;
  void add(const ParticleStore& p, size_t i) {
    x.push_back(p.x[i]), y.push_back(p.y[i]), z.push_back(p.z[i]), r.push_back(p.r[i]);
    vx.push_back(p.vx[i]), vy.push_back(p.vy[i]), vz.push_back(p.vz[i]);
    wx.push_back(p.wx[i]), wy.push_back(p.wy[i]), wz.push_back(p.wz[i]);
  }
  ParticleView view() const {
    return {x.data(),  y.data(),  z.data(),  r.data(),  x.size(), vx.data(),
            vy.data(), vz.data(), wx.data(), wy.data(), wz.data()};
  }
};

ParticleView view_of(const ParticleStore& p) {
  return {p.x.data(),  p.y.data(),  p.z.data(),  p.r.data(),  p.size(),   p.vx.data(),
          p.vy.data(), p.vz.data(), p.wx.data(), p.wy.data(), p.wz.data()};
}



}  // namespace

SpreadingScene::SpreadingScene(CommonScene common, SpreadingParams params,
                               SizeDistribution powder_um)
    : c_(std::move(common)), p_(std::move(params)), powder_(std::move(powder_um)) {}

double SpreadingScene::estimated_dt() const {
  if (c_.dt_s) return *c_.dt_s;
  return c_.dt_fraction * rayleigh_time(0.5 * p_.d_min, c_.material);
}

json SpreadingScene::estimate() const {
  const double dt = estimated_dt();
  const int64_t rest = std::llround(p_.rest_time / dt);
  const double travel =
      p_.supply_length + 0.5 * p_.d_min + p_.spreading_length + p_.blade_thickness;
  const int64_t spread = static_cast<int64_t>(std::ceil(travel / (p_.blade_speed * dt)));
  const int64_t settle = std::llround(p_.settle_time / dt);
  const int64_t total = rest + spread + settle;
  // Upper bound: particles removed along the way no longer cost anything.
  const double ps = static_cast<double>(p_.particles) * static_cast<double>(total);
  return {{"particles", p_.particles},
          {"dt_s", dt},
          {"steps",
           {{"release_rest", rest}, {"spreading", spread}, {"settle", settle}, {"total", total}}},
          {"simulated_time_s", static_cast<double>(total) * dt},
          {"particle_steps", ps},
          {"wall_time_s", ps / kMeasuredParticleStepsPerS},
          {"wall_time_basis",
           "particle_steps / " + format_number(kMeasuredParticleStepsPerS) +
               " particle-steps/s (one core, measured on spreading-smoke/-quick runs)"}};
}

double SpreadingScene::estimated_particle_steps() const {
  return estimate()["particle_steps"].get<double>();
}

json SpreadingScene::analyze_state(const std::vector<double>& x, const std::vector<double>& y,
                                   const std::vector<double>& z, const std::vector<double>& r) const {
  const SpreadingParams& P = p_;
  const double d43_powder = analysis::d43_of_radii(draw_supply_radii(P, powder_, c_.seed));
  std::vector<double> bx, by, bz, br;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!over_building_plate(P, x[i], z[i])) continue;
    // Periodic in y: bring every centre into [0, W).
    bx.push_back(x[i]), by.push_back(y[i] - P.width * std::floor(y[i] / P.width));
    bz.push_back(z[i]), br.push_back(r[i]);
  }
  const analysis::ParticleView v{bx.data(), by.data(), bz.data(), br.data(), bx.size()};
  json m = analysis::compute_bed_metrics(v, bed_region(P)).to_json();
  m.update(analysis::compute_d43_profile(v, 0.0, P.spreading_length, kD43Box, d43_powder).to_json());
  m["particles_in_state"] = x.size();
  m["particles_deposited"] = bx.size();
  return m;
}

Result SpreadingScene::run(const RunOptions& opts) {
  const double wall0 = wall_clock();
  const SpreadingParams& P = p_;
  const double H = P.spreading_height, W = P.width;

  const SupplyPowder supply = generate_supply(P, powder_, c_.seed);
  const double gen_top = supply.top_z, r_min = supply.r_min(), d_max = 2.0 * supply.r_max();
  const double r_small = 0.5 * supply.D10, r_large = 0.5 * supply.D90;
  const size_t generated = supply.radii.size();
  System sys(spreading_config(c_, P, opts.threads));
  const size_t blade_w = set_up_spreading_system(sys, c_, P, supply);
  const double dt = sys.dt();
  const double t_generation = wall_clock() - wall0;

  Result res;
  ProgressReporter prog(opts, generated);
  const int64_t rest_steps = std::llround(P.rest_time / dt);
  const double fall = c_.gravity > 0 ? std::sqrt(2.0 * (gen_top - H) / c_.gravity) : 0.0;
  const int64_t release_steps =
      std::min<int64_t>(rest_steps, static_cast<int64_t>(std::ceil(fall / dt)));
  const int64_t settle_steps = std::llround(P.settle_time / dt);
  int64_t planned = estimate()["steps"]["total"].get<int64_t>();
  int64_t done = 0;
  double particle_steps = 0;
  size_t removed = 0;
  const double removal_x = P.spreading_length + d_max, removal_z = -d_max;

  auto remove_escaped = [&] {
    const ParticleStore& p = sys.particles();
    std::vector<size_t> out;
    for (size_t i = 0; i < p.size(); ++i)
      if (p.x[i] > removal_x || p.z[i] < removal_z) out.push_back(i);
    if (out.empty()) return;
    sys.remove_particles(out);
    removed += out.size();
  };
  // VTK snapshots at the steps nearest the requested times, only with an output directory.
  std::vector<int64_t> snap_steps;
  for (double t : P.vtk_times) snap_steps.push_back(std::llround(t / dt));
  std::vector<VtkSnapshot> snapshots;
  size_t next_snap = 0;
  if (!snap_steps.empty() && !opts.out_dir.empty())
    std::filesystem::create_directories(opts.out_dir + "/snapshots");
  auto take_snapshots = [&] {
    while (next_snap < snap_steps.size() && sys.steps() >= snap_steps[next_snap]) {
      if (!opts.out_dir.empty()) {
        char name[64];
        std::snprintf(name, sizeof name, "particles_%04zu.vtp", next_snap);
        write_vtp(opts.out_dir + "/snapshots/" + name, sys.particles(), sys.time());
        snapshots.push_back({sys.time(), name});
        write_pvd(opts.out_dir + "/snapshots/particles.pvd", snapshots);
      }
      ++next_snap;
    }
  };
  // Advances up to n steps; false once the run must stop (unstable or cancelled).
  auto advance = [&](int64_t n, const char* phase) {
    const double np = static_cast<double>(sys.particles().size());
    const int64_t k = sys.run(n);
    done += k;
    particle_steps += np * static_cast<double>(k);
    if (sys.steps() % P.removal_interval == 0 || k < n) remove_escaped();
    take_snapshots();
    prog.update(phase, sys.time(), static_cast<double>(done) / static_cast<double>(planned), done);
    if (prog.cancelled()) sys.set_status(RunStatus::Cancelled, "cancelled");
    return sys.status() == RunStatus::Ok;
  };
  take_snapshots();  // a snapshot at t = 0 is the generated powder
  auto chunk_to_boundary = [&](int64_t left) {
    int64_t n = std::min<int64_t>(left, P.removal_interval - sys.steps() % P.removal_interval);
    if (next_snap < snap_steps.size() && snap_steps[next_snap] > sys.steps())
      n = std::min<int64_t>(n, snap_steps[next_snap] - sys.steps());
    return n;
  };

  // Release (free fall of the highest particle onto the feeding plate) and rest, both counted
  // in rest_time_ms; the kinetic-energy threshold can end the rest once the release is over.
  const double t_rest0 = wall_clock();
  double rest_ke = 0;
  bool rest_ended_early = false;
  while (sys.steps() < rest_steps) {
    const bool releasing = sys.steps() < release_steps;
    const int64_t limit = releasing ? release_steps : rest_steps;
    if (!advance(chunk_to_boundary(limit - sys.steps()), releasing ? "release" : "rest")) break;
    if (P.rest_ke_threshold && sys.steps() >= release_steps && !sys.particles().x.empty()) {
      rest_ke = sys.kinetic_energy() / static_cast<double>(sys.particles().size());
      if (rest_ke < *P.rest_ke_threshold && sys.steps() < rest_steps) {
        rest_ended_early = true;
        break;
      }
    }
  }
  const double t_rest_end = sys.time();
  if (!sys.particles().x.empty())
    rest_ke = sys.kinetic_energy() / static_cast<double>(sys.particles().size());
  const double t_rest = wall_clock() - t_rest0;

  // Spreading: the blade's front starts just behind the rearmost particle (powder may have
  // slumped backwards during the rest) and travels until its rear face has passed the end of
  // the building plate.
  const double t_spread0 = wall_clock();
  double x_min = -P.supply_length;
  for (size_t i = 0; i < sys.particles().size(); ++i)
    x_min = std::min(x_min, sys.particles().x[i] - sys.particles().r[i]);
  const double x_start = x_min - 0.5 * r_min;
  const double x_end = P.spreading_length + P.blade_thickness;
  const int64_t spread_steps =
      static_cast<int64_t>(std::ceil((x_end - x_start) / (P.blade_speed * dt)));
  planned = done + spread_steps + settle_steps;
  {
    BoxWall& b = sys.walls()[blade_w];
    b.lo.x = x_start - P.blade_thickness;
    b.hi.x = x_start;
    b.velocity = {P.blade_speed, 0, 0};
    b.active = true;
  }

  // Sampling plans: blade front positions at which the heap is measured.
  std::vector<double> ra_targets, sl_targets;
  if (P.record_heap)
    for (int k = 0; k < P.heap_samples; ++k) {
      const double f = P.heap_samples == 1
                           ? P.heap_from
                           : P.heap_from + (P.heap_to - P.heap_from) * k / (P.heap_samples - 1);
      ra_targets.push_back(f * P.spreading_length);
    }
  if (P.record_segregation)
    for (int k = 0; k < P.small_large_samples; ++k)
      sl_targets.push_back(x_start +
                           (P.spreading_length - x_start) * (k + 0.5) / P.small_large_samples);
  const double flow_target = P.flow_snapshot_fraction * P.spreading_length;
  bool flow_done = !P.record_flow;
  size_t next_ra = 0, next_sl = 0;
  std::vector<analysis::HeapSample> ra_samples;
  std::vector<analysis::SmallLargeSample> sl_samples;
  json heap_profiles = json::array();
  analysis::FlowZones flow;
  json flow_snapshot;

  // Blade force: every step while the blade moves; the series keeps window means and maxima.
  const int64_t bf_stride = std::max<int64_t>(1, spread_steps / std::max(1, P.blade_force_points));
  double bf_max = 0, bf_sum = 0, win_fx = 0, win_fz = 0, win_max = 0;
  int64_t bf_n = 0, win_n = 0;
  std::vector<double> s_t, s_x, s_fx, s_fz, s_fmax;

  auto geometry_at = [&](double front) {
    analysis::HeapGeometry g;
    g.blade_front_x = front;
    g.floor_z = front < 0 ? H : 0.0;
    g.width = W;
    return g;
  };

  int64_t k_spread = 0;
  bool ok = sys.status() == RunStatus::Ok;
  while (ok && k_spread < spread_steps) {
    const double np = static_cast<double>(sys.particles().size());
    sys.step();
    ++k_spread, ++done;
    particle_steps += np;
    if (sys.status() != RunStatus::Ok) break;
    take_snapshots();
    const BoxWall& b = sys.walls()[blade_w];
    const double front = b.hi.x;
    if (P.record_blade_force) {
      const Vec3 f = sys.wall_force(blade_w);
      const double fa = norm(f);
      bf_max = std::max(bf_max, fa);
      bf_sum += fa, ++bf_n;
      win_fx += f.x, win_fz += f.z, win_max = std::max(win_max, fa), ++win_n;
      if (win_n == bf_stride || k_spread == spread_steps) {
        s_t.push_back(sys.time()), s_x.push_back(front * 1e3);
        s_fx.push_back(win_fx / static_cast<double>(win_n));
        s_fz.push_back(win_fz / static_cast<double>(win_n));
        s_fmax.push_back(win_max);
        win_fx = win_fz = win_max = 0, win_n = 0;
      }
    }
    if (next_ra < ra_targets.size() && front >= ra_targets[next_ra]) {
      const auto h = analysis::measure_heap(view_of(sys.particles()), geometry_at(front));
      ra_samples.push_back(h.sample);
      heap_profiles.push_back(h.profile_json()["heap_profile"]);
      ++next_ra;
    }
    if (!flow_done && front >= flow_target) {
      const ParticleView v = view_of(sys.particles());
      const auto h = analysis::measure_heap(v, geometry_at(front));
      flow = analysis::classify_flow_zones(v, h.heap_indices, P.blade_speed);
      flow_snapshot = flow.snapshot_json(v)["flow_snapshot"];
      flow_snapshot["blade_x_mm"] = front * 1e3;
      flow_done = true;
    }
    if (next_sl < sl_targets.size() && front >= sl_targets[next_sl]) {
      // Over the supply the undisturbed powder ahead touches the heap, so there the heap is
      // the moving powder connected to the blade (|v| above 10 % of the blade speed).
      if (front < 0) {
        OwnedParticles moving;
        const ParticleStore& p = sys.particles();
        const double vmin2 = 0.01 * P.blade_speed * P.blade_speed;
        for (size_t i = 0; i < p.size(); ++i)
          if (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i] > vmin2) moving.add(p, i);
        const ParticleView v = moving.view();
        const auto h = analysis::measure_heap(v, geometry_at(front));
        sl_samples.push_back(
            analysis::sample_small_large(v, h.heap_indices, r_small, r_large, front, H));
      } else {
        const ParticleView v = view_of(sys.particles());
        const auto h = analysis::measure_heap(v, geometry_at(front));
        sl_samples.push_back(
            analysis::sample_small_large(v, h.heap_indices, r_small, r_large, front, 0.0));
      }
      ++next_sl;
    }
    if (sys.steps() % P.removal_interval == 0 || k_spread == spread_steps) {
      remove_escaped();
      prog.update("spreading", sys.time(), static_cast<double>(done) / static_cast<double>(planned),
                  done);
      if (prog.cancelled()) sys.set_status(RunStatus::Cancelled, "cancelled");
    }
    ok = sys.status() == RunStatus::Ok;
  }
  const double blade_final_front = sys.walls()[blade_w].hi.x;
  {
    // Past the plate's end nothing is left to push; the blade stops and costs nothing more.
    BoxWall& b = sys.walls()[blade_w];
    b.velocity = {0, 0, 0};
    b.active = false;
  }
  const double t_spread = wall_clock() - t_spread0;

  const double t_settle0 = wall_clock();
  const int64_t settle_end = sys.steps() + settle_steps;
  while (sys.status() == RunStatus::Ok && sys.steps() < settle_end)
    if (!advance(chunk_to_boundary(settle_end - sys.steps()), "settle")) break;
  const double t_settle = wall_clock() - t_settle0;

  // Analysis.
  const double t_an0 = wall_clock();
  prog.update("analysis", sys.time(), static_cast<double>(done) / static_cast<double>(planned),
              done);
  if (sys.status() == RunStatus::Ok) remove_escaped();
  const ParticleStore& p = sys.particles();
  const double front = sys.walls()[blade_w].hi.x;
  OwnedParticles bed;
  size_t on_supply = 0, beyond_end = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const bool deposited = over_building_plate(P, p.x[i], p.z[i]) && p.x[i] < front;
    if (deposited)
      bed.add(p, i);
    else if (p.x[i] < 0.0)
      ++on_supply;
    else if (p.x[i] > P.spreading_length || p.z[i] < 0.0)
      ++beyond_end;
  }
  const size_t deposited = bed.x.size(), heap = p.size() - deposited;
  json& m = res.metrics;
  m["particles_generated"] = generated;
  m["particles_deposited"] = deposited;
  m["particles_in_heap"] = heap;
  m["particles_left_on_supply"] = on_supply;
  m["particles_beyond_plate_end"] = beyond_end;
  m["particles_removed"] = removed;
  m["generation_height_um"] = (gen_top - supply.box_floor_z) * 1e6;
  m["generation_porosity"] =
      1.0 - supply.solid_volume / (P.supply_length * W * (gen_top - supply.box_floor_z));
  m["powder_D10_um"] = supply.D10 * 1e6;
  m["powder_D50_um"] = supply.D50 * 1e6;
  m["powder_D90_um"] = supply.D90 * 1e6;
  m["powder_d_min_um"] = 2e6 * supply.r_min();
  m["powder_d_max_um"] = 2e6 * supply.r_max();
  m["rest_end_time_ms"] = t_rest_end * 1e3;
  m["rest_ended_by_ke_threshold"] = rest_ended_early;
  m["rest_ke_per_particle_J"] = rest_ke;
  m["blade_start_x_mm"] = x_start * 1e3;
  m["blade_end_x_mm"] = blade_final_front * 1e3;
  const bool ok_state = sys.status() == RunStatus::Ok;
  if (P.record_bed && ok_state) {
    m.update(analysis::compute_bed_metrics(bed.view(), bed_region(P)).to_json());
  }
  if (P.record_segregation && ok_state) {
    m.update(analysis::compute_d43_profile(bed.view(), 0.0, P.spreading_length, kD43Box, supply.d43)
                 .to_json());
    m.update(analysis::small_large_series_json(sl_samples));
  }
  if (P.record_heap) {
    // A heap that already hangs over the plate's far end is cut by the edge (its length and
    // angle are those of the edge, not of the heap): such samples stay in RA_series, marked,
    // but not in the summaries.
    std::vector<analysis::HeapSample> valid;
    std::vector<bool> cut;
    for (const auto& s : ra_samples) {
      cut.push_back(s.blade_x + s.L_heap > P.spreading_length);
      if (!cut.back()) valid.push_back(s);
    }
    const auto summary = analysis::summarise_recoating_angles(valid, 0.0, P.spreading_length, 0.2);
    json ra = summary.to_json();
    json series = json::array();
    for (size_t k = 0; k < ra_samples.size(); ++k) {
      json one = ra_samples[k].to_json();
      one["blade_fraction"] = ra_samples[k].blade_x / P.spreading_length;
      one["reaches_plate_end"] = static_cast<bool>(cut[k]);
      series.push_back(one);
    }
    ra["RA_series"] = series;
    ra["RA_samples_reaching_plate_end"] = ra_samples.size() - valid.size();
    m.update(ra);
    res.series["heap_profiles"] = heap_profiles;
  }
  if (P.record_flow && flow_done) {
    m.update(flow.to_json());
    res.series["flow_snapshot"] = flow_snapshot;
  }
  if (P.record_blade_force) {
    m["blade_force_max_N"] = bf_max;
    m["blade_force_mean_N"] = bf_n ? bf_sum / static_cast<double>(bf_n) : 0.0;
    res.series["blade_force"] = {
        {"t_s", s_t}, {"blade_x_mm", s_x}, {"Fx_N", s_fx}, {"Fz_N", s_fz}, {"F_max_N", s_fmax}};
  }
  const double t_analysis = wall_clock() - t_an0;
  if (!opts.out_dir.empty()) save_packing_state(opts.out_dir + "/final_state.data", sys);
  if (!P.vtk_times.empty()) {
    json snaps = json::array();
    for (const auto& s : snapshots)
      snaps.push_back({{"t_ms", s.time_s * 1e3}, {"file", "snapshots/" + s.file}});
    res.series["vtk_snapshots"] = snaps;
    if (snapshots.size() < P.vtk_times.size())
      res.series["vtk_snapshots_skipped"] =
          opts.out_dir.empty() ? "no output directory: snapshots are written only with --out"
                               : "the run ended before the later snapshot times";
  }

  const double wall = wall_clock() - wall0;
  finish_result(res, sys, wall, done);
  // Particle count at generation (removals happen along the way) and the exact work done.
  res.timings["particles"] = generated;
  res.timings["particles_final"] = p.size();
  res.timings["particle_steps"] = particle_steps;
  res.timings["particle_steps_per_s"] = wall > 0 ? particle_steps / wall : 0.0;
  res.timings["phases_s"] = {{"generation", t_generation},
                             {"release_rest", t_rest},
                             {"spreading", t_spread},
                             {"settle", t_settle},
                             {"analysis", t_analysis}};
  return res;
}

std::unique_ptr<Scene> parse_spreading(ObjectReader& r) {
  CommonScene c = parse_common(r, 9.81);
  SpreadingParams P = read_spreading_keys(r);
  ObjectReader pw = r.object("powder");
  SizeDistribution powder = read_powder(pw, P.porosity);
  r.finish();
  derive_and_check(P, powder);
  return std::make_unique<SpreadingScene>(std::move(c), std::move(P), std::move(powder));
}

}  // namespace ss
