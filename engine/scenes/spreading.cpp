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
#include "engine/generation.hpp"
#include "engine/scenes/common_presets.hpp"
#include "engine/scenes/packing_state.hpp"
#include "engine/vtk_writer.hpp"

namespace ss {
namespace {

using analysis::ParticleView;

constexpr double kPlateThickness = 1e-3;  // thicker than any overlap; costs nothing
constexpr double kWallSpanY = 1.0;        // walls span the periodic width with room to spare
constexpr double kD43Box = 500e-6;        // metrics.md segregation boxes
constexpr double kBedMargin = 50e-6, kBedBox = 100e-6;  // metrics.md bed region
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



// Scene keys of the powder distribution, in um inside the SizeDistribution: errors from it name
// "powder.D10"; map them to the scene's key names.
std::string powder_field(const std::string& f) {
  for (const char* k : {"D10", "D50", "D90", "d_min", "d_max"})
    if (f == std::string("powder.") + k) return f + "_um";
  if (f.rfind("powder.classes[", 0) == 0) {
    const auto close = f.find(']');
    const std::string head = f.substr(0, close + 1), tail = f.substr(close + 1);
    return head + (tail == ".diameter" ? "[0]" : tail == ".fraction" ? "[1]" : tail);
  }
  return f;
}

SizeDistribution parse_powder(ObjectReader& pw, double& porosity) {
  porosity = pw.number_excl("porosity", 0.26, false, 1.0, true);
  try {
    if (pw.has("classes")) {
      const json& cl = pw.raw("classes");
      if (!cl.is_array() || cl.empty())
        throw InputError(pw.path_of("classes"),
                         "must be a non-empty array of [diameter_um, volume_fraction] pairs");
      const double lo = pw.number_or("d_min_um", 0.0, 0.0, 1e5);
      const double hi = pw.number_or("d_max_um", 1e5, 0.0, 1e5);
      std::vector<SizeClass> classes;
      for (size_t k = 0; k < cl.size(); ++k) {
        const std::string at = pw.path_of("classes") + "[" + std::to_string(k) + "]";
        if (!cl[k].is_array() || cl[k].size() != 2)
          throw InputError(at, "must be a pair [diameter_um, volume_fraction]");
        const double d = check_number(cl[k][0], at + "[0]", 1e-3, 1e5);
        const double f = check_number(cl[k][1], at + "[1]", 0.0, 1e12);
        // d_min_um / d_max_um truncate a table by dropping the classes outside them.
        if (d >= lo && d <= hi) classes.push_back({d, f});
      }
      if (classes.empty())
        throw InputError(pw.path_of("classes"), "no class lies within [d_min_um, d_max_um]");
      pw.finish();
      return SizeDistribution::from_volume_table(classes, "powder");
    }
    const double d10 = pw.number_excl("D10_um", 0, true, 1e5, false);
    const double d50 = pw.number_excl("D50_um", 0, true, 1e5, false);
    const double d90 = pw.number_excl("D90_um", 0, true, 1e5, false);
    // Truncation is required: without d_min the smallest particle (hence dt) is unbounded.
    const double lo = pw.number_excl("d_min_um", 0, true, 1e5, false);
    const double hi = pw.number_excl("d_max_um", 0, true, 1e5, false);
    pw.finish();
    return SizeDistribution::from_volume_quantiles(d10, d50, d90, lo, hi, "powder");
  } catch (const InputError& e) {
    const std::string f = powder_field(e.field());
    if (f == e.field()) throw;
    const std::string what = e.what();
    throw InputError(f, what.substr(std::min(what.size(), e.field().size() + 2)));
  }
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
  Rng rng = Rng::for_scene(c_.seed);  // the same draw as run()'s generation
  std::vector<double> radii = powder_.sample(rng, static_cast<size_t>(P.particles));
  for (double& v : radii) v *= 0.5e-6;
  std::sort(radii.begin(), radii.end(), std::greater<>());  // run()'s order: the same sums
  const double d43_powder = analysis::d43_of_radii(radii);
  std::vector<double> bx, by, bz, br;
  for (size_t i = 0; i < x.size(); ++i) {
    if (x[i] < 0 || x[i] > P.spreading_length || z[i] < 0) continue;
    // Periodic in y: bring every centre into [0, W).
    bx.push_back(x[i]), by.push_back(y[i] - P.width * std::floor(y[i] / P.width));
    bz.push_back(z[i]), br.push_back(r[i]);
  }
  const analysis::ParticleView v{bx.data(), by.data(), bz.data(), br.data(), bx.size()};
  analysis::BedRegion reg;
  reg.x0 = P.blind_length;
  reg.x1 = P.blind_length + P.analysis_length;
  reg.width = P.width;
  reg.margin = kBedMargin;
  reg.box = kBedBox;
  json m = analysis::compute_bed_metrics(v, reg).to_json();
  m.update(analysis::compute_d43_profile(v, 0.0, P.spreading_length, kD43Box, d43_powder).to_json());
  m["particles_in_state"] = x.size();
  m["particles_deposited"] = bx.size();
  return m;
}

Result SpreadingScene::run(const RunOptions& opts) {
  const double wall0 = monotonic_seconds();
  const SpreadingParams& P = p_;
  const double H = P.spreading_height, W = P.width;

  // Generation: largest first in the supply box, raised above the feeding plate; the box grows
  // upward when random sequential addition cannot reach the porosity.
  Rng rng = Rng::for_scene(c_.seed);
  std::vector<double> radii = powder_.sample(rng, static_cast<size_t>(P.particles));
  for (double& r : radii) r *= 0.5e-6;
  std::sort(radii.begin(), radii.end(), std::greater<>());
  PlacementRegion region;
  region.lo = {-P.supply_length, 0.0, H + P.generation_gap};
  region.hi = {0.0, W, H + P.generation_gap + P.supply_height};
  region.periodic = {false, true, false};
  region.grow_z = true;
  const std::vector<Vec3> pos = place_without_overlap(radii, region, rng);
  double gen_top = region.lo.z, solid = 0;
  for (size_t i = 0; i < radii.size(); ++i) {
    gen_top = std::max(gen_top, pos[i].z + radii[i]);
    solid += 4.0 / 3.0 * std::numbers::pi * radii[i] * radii[i] * radii[i];
  }
  const double r_max = radii.front(), r_min = radii.back(), d_max = 2.0 * r_max;
  std::vector<double> diam(radii.size());
  for (size_t i = 0; i < radii.size(); ++i) diam[i] = 2.0 * radii[i];
  const double D10 = volume_quantile_of_sample(diam, 0.1),
               D50 = volume_quantile_of_sample(diam, 0.5),
               D90 = volume_quantile_of_sample(diam, 0.9);
  const double d43_powder = analysis::d43_of_radii(radii);
  const size_t generated = radii.size();

  SystemConfig cfg = make_config(c_, opts.threads);
  cfg.domain.periodic = {false, true, false};
  cfg.domain.lo = {0, 0, 0};
  cfg.domain.hi = {0, W, 0};
  System sys(cfg);
  for (size_t i = 0; i < radii.size(); ++i)
    sys.add_particle(radii[i], pos[i], {}, {}, static_cast<int64_t>(i + 1));
  // Feeding plate reaches behind the supply so the blade starts over it; the building plate's
  // top is the step lower.
  BoxWall feed;
  feed.name = "feeding_plate";
  feed.type = ContactType::PoPl;
  feed.lo = {-(P.supply_length + P.blade_thickness + 1e-3), -kWallSpanY, -kPlateThickness};
  feed.hi = {0.0, kWallSpanY, H};
  sys.add_wall(feed);
  BoxWall build;
  build.name = "building_plate";
  build.type = ContactType::PoPl;
  build.lo = {0.0, -kWallSpanY, -kPlateThickness};
  build.hi = {P.spreading_length, kWallSpanY, 0.0};
  sys.add_wall(build);
  // The blade is placed and switched on when spreading begins: an idle wall costs nothing.
  BoxWall blade;
  blade.name = "blade";
  blade.type = ContactType::PoBl;
  blade.lo = {feed.lo.x, -kWallSpanY, H};
  blade.hi = {feed.lo.x + P.blade_thickness, kWallSpanY, H + std::max(5e-3, 20.0 * (gen_top - H))};
  blade.active = false;
  const size_t blade_w = sys.add_wall(blade);
  // Replicates from the same initial state: same positions, a tiny seeded velocity nudge.
  perturb_velocities(sys, c_.seed, c_.replicate, 1e-4);
  sys.set_dt(resolve_dt(c_, sys));
  sys.initialize();
  const double dt = sys.dt();
  const double t_generation = monotonic_seconds() - wall0;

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
    if (prog.cancelled()) sys.set_status(RunOutcome::Cancelled, "cancelled");
    return sys.status() == RunOutcome::Ok;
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
  const double t_rest0 = monotonic_seconds();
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
  const double t_rest = monotonic_seconds() - t_rest0;

  // Spreading: the blade's front starts just behind the rearmost particle (powder may have
  // slumped backwards during the rest) and travels until its rear face has passed the end of
  // the building plate.
  const double t_spread0 = monotonic_seconds();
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
  const double r_small = 0.5 * D10, r_large = 0.5 * D90;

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
  bool ok = sys.status() == RunOutcome::Ok;
  while (ok && k_spread < spread_steps) {
    const double np = static_cast<double>(sys.particles().size());
    sys.step();
    ++k_spread, ++done;
    particle_steps += np;
    if (sys.status() != RunOutcome::Ok) break;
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
      if (prog.cancelled()) sys.set_status(RunOutcome::Cancelled, "cancelled");
    }
    ok = sys.status() == RunOutcome::Ok;
  }
  const double blade_final_front = sys.walls()[blade_w].hi.x;
  {
    // Past the plate's end nothing is left to push; the blade stops and costs nothing more.
    BoxWall& b = sys.walls()[blade_w];
    b.velocity = {0, 0, 0};
    b.active = false;
  }
  const double t_spread = monotonic_seconds() - t_spread0;

  const double t_settle0 = monotonic_seconds();
  const int64_t settle_end = sys.steps() + settle_steps;
  while (sys.status() == RunOutcome::Ok && sys.steps() < settle_end)
    if (!advance(chunk_to_boundary(settle_end - sys.steps()), "settle")) break;
  const double t_settle = monotonic_seconds() - t_settle0;

  // Analysis.
  const double t_an0 = monotonic_seconds();
  prog.update("analysis", sys.time(), static_cast<double>(done) / static_cast<double>(planned),
              done);
  if (sys.status() == RunOutcome::Ok) remove_escaped();
  const ParticleStore& p = sys.particles();
  const double front = sys.walls()[blade_w].hi.x;
  OwnedParticles bed;
  size_t on_supply = 0, beyond_end = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const bool deposited =
        p.x[i] >= 0.0 && p.x[i] <= P.spreading_length && p.z[i] >= 0.0 && p.x[i] < front;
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
  m["generation_height_um"] = (gen_top - region.lo.z) * 1e6;
  m["generation_porosity"] = 1.0 - solid / (P.supply_length * W * (gen_top - region.lo.z));
  m["powder_D10_um"] = D10 * 1e6;
  m["powder_D50_um"] = D50 * 1e6;
  m["powder_D90_um"] = D90 * 1e6;
  m["powder_d_min_um"] = 2e6 * r_min;
  m["powder_d_max_um"] = 2e6 * r_max;
  m["rest_end_time_ms"] = t_rest_end * 1e3;
  m["rest_ended_by_ke_threshold"] = rest_ended_early;
  m["rest_ke_per_particle_J"] = rest_ke;
  m["blade_start_x_mm"] = x_start * 1e3;
  m["blade_end_x_mm"] = blade_final_front * 1e3;
  const bool ok_state = sys.status() == RunOutcome::Ok;
  if (P.record_bed && ok_state) {
    analysis::BedRegion reg;
    reg.x0 = P.blind_length;
    reg.x1 = P.blind_length + P.analysis_length;
    reg.width = W;
    reg.margin = kBedMargin;
    reg.box = kBedBox;
    m.update(analysis::compute_bed_metrics(bed.view(), reg).to_json());
  }
  if (P.record_segregation && ok_state) {
    m.update(analysis::compute_d43_profile(bed.view(), 0.0, P.spreading_length, kD43Box, d43_powder)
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
  const double t_analysis = monotonic_seconds() - t_an0;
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

  const double wall = monotonic_seconds() - wall0;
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
  SpreadingParams P;
  auto pos = [&](const char* key, double scale, double hi) {
    return r.number_excl(key, 0, true, hi, false) * scale;
  };
  P.supply_length = pos("supply_length_mm", 1e-3, 1e3);
  P.spreading_length = pos("spreading_length_mm", 1e-3, 1e3);
  P.width = pos("width_um", 1e-6, 1e6);
  P.blade_speed = pos("blade_speed_mm_s", 1e-3, 1e5);
  P.blind_length = r.number("blind_length_mm", 0.0, 1e3) * 1e-3;
  P.analysis_length = pos("analysis_length_mm", 1e-3, 1e3);
  P.supply_height = pos("supply_height_um", 1e-6, 1e6);
  P.spreading_height = pos("spreading_height_um", 1e-6, 1e6);
  P.blade_thickness = pos("blade_thickness_um", 1e-6, 1e6);
  P.generation_gap = r.number_or("generation_gap_um", 5.0, 0.0, 1e6) * 1e-6;
  P.rest_time = r.number("rest_time_ms", 0.0, 1e5) * 1e-3;
  if (r.has("rest_ke_threshold_J"))
    P.rest_ke_threshold = r.number_excl("rest_ke_threshold_J", 0, true, 1.0, false);
  P.settle_time = r.number("settle_time_ms", 0.0, 1e5) * 1e-3;
  if (r.has("record")) {
    const json& rec = r.raw("record");
    if (!rec.is_array())
      throw InputError(
          r.path_of("record"),
          "must be an array of \"bed\", \"segregation\", \"heap\", \"flow\", \"blade_force\"");
    P.record_bed = P.record_segregation = P.record_heap = P.record_flow = P.record_blade_force =
        false;
    for (size_t k = 0; k < rec.size(); ++k) {
      const std::string s = rec[k].is_string() ? rec[k].get<std::string>() : "";
      bool* flag = s == "bed"           ? &P.record_bed
                   : s == "segregation" ? &P.record_segregation
                   : s == "heap"        ? &P.record_heap
                   : s == "flow"        ? &P.record_flow
                   : s == "blade_force" ? &P.record_blade_force
                                        : nullptr;
      if (!flag)
        throw InputError(
            r.path_of("record") + "[" + std::to_string(k) + "]",
            "must be one of \"bed\", \"segregation\", \"heap\", \"flow\", \"blade_force\"");
      *flag = true;
    }
  }
  P.heap_samples = static_cast<int>(r.integer_or("heap_samples", 6, 1, 1000));
  if (r.has("heap_sample_range")) {
    const auto v = r.numbers("heap_sample_range", 2, 2, 0.0, 1.0);
    if (v[1] < v[0])
      throw InputError(r.path_of("heap_sample_range"), "must be [from, to] with from <= to");
    P.heap_from = v[0], P.heap_to = v[1];
  }
  P.small_large_samples = static_cast<int>(r.integer_or("heap_small_large_samples", 30, 1, 10000));
  P.flow_snapshot_fraction = r.number_or("flow_snapshot_fraction", 0.5, 0.0, 1.0);
  P.blade_force_points = static_cast<int>(r.integer_or("blade_force_points", 400, 1, 1000000));
  P.removal_interval = r.integer_or("removal_interval_steps", 200, 1, 1000000);
  if (r.has("vtk_snapshots_ms")) {
    P.vtk_times = r.numbers("vtk_snapshots_ms", 0, 1000, 0.0, 1e5);
    for (size_t k = 1; k < P.vtk_times.size(); ++k)
      if (!(P.vtk_times[k] > P.vtk_times[k - 1]))
        throw InputError(r.path_of("vtk_snapshots_ms") + "[" + std::to_string(k) + "]",
                         "snapshot times must increase strictly, got " +
                             format_number(P.vtk_times[k]) + " after " +
                             format_number(P.vtk_times[k - 1]));
    for (double& t : P.vtk_times) t *= 1e-3;
  }
  double porosity = 0.5;
  ObjectReader pw = r.object("powder");
  SizeDistribution powder = parse_powder(pw, porosity);
  r.finish();
  P.porosity = porosity;
  P.d_min = powder.min_diameter() * 1e-6;
  P.d_max = powder.max_diameter() * 1e-6;

  // Cross-field checks: geometry that the analysis or the periodic box cannot use.
  if (P.blind_length + P.analysis_length > P.spreading_length * (1 + 1e-9))
    throw InputError("analysis_length_mm",
                     "blind_length_mm + analysis_length_mm (" +
                         format_number((P.blind_length + P.analysis_length) * 1e3) +
                         ") must not exceed spreading_length_mm (" +
                         format_number(P.spreading_length * 1e3) + ")");
  if (!(P.width > 2.0 * P.d_max))
    throw InputError("width_um", "must exceed twice the largest diameter (d_max " +
                                     format_number(P.d_max * 1e6) + " um), got " +
                                     format_number(P.width * 1e6));
  if (P.record_bed) {
    if (P.width - 2 * kBedMargin < kBedBox * (1 - 1e-9))
      throw InputError("width_um",
                       "must be >= 200 um for the bed metrics (50 um margins and one "
                       "100 um box); got " +
                           format_number(P.width * 1e6));
    if (P.analysis_length < kBedBox * (1 - 1e-9))
      throw InputError("analysis_length_mm", "must be >= 0.1 (one 100 um box) for the bed metrics");
  }
  const double mean_v = powder.mean_particle_volume() * 1e-18;
  const double n = (1.0 - P.porosity) * P.supply_length * P.width * P.supply_height / mean_v;
  if (!(n >= 1.0))
    throw InputError("powder.porosity", "the supply box holds no particle at this porosity (" +
                                            format_number(n) + " expected)");
  if (n > 5e7)
    throw InputError("supply_length_mm", "the supply would hold " + format_number(n) +
                                             " particles, above the 5e7 the engine accepts");
  P.particles = std::llround(n);
  return std::make_unique<SpreadingScene>(std::move(c), std::move(P), std::move(powder));
}

// Fidelity levels, every knob written out. Between levels only the fidelity knobs of
// spreading-scene.md change (lengths, width, truncation, modulus, dt fraction, rest and settle),
// plus the heap-sampling range that a short plate needs; gap, heights, blade, powder D-values,
// contacts and blade speed stay those of the reference.
json preset_spreading(const std::string& name) {
  json j = reference_common("spreading", 9.81);
  j["supply_length_mm"] = 15.0;
  j["spreading_length_mm"] = 15.0;
  j["width_um"] = 500.0;
  j["blade_speed_mm_s"] = 50.0;
  j["blind_length_mm"] = 4.0;
  j["analysis_length_mm"] = 9.0;
  j["supply_height_um"] = 90.0;
  j["spreading_height_um"] = 60.0;
  j["blade_thickness_um"] = 100.0;
  j["generation_gap_um"] = 5.0;
  j["powder"] = {{"D10_um", 10.0},  {"D50_um", 18.0},   {"D90_um", 32.0},
                 {"d_min_um", 5.0}, {"d_max_um", 70.0}, {"porosity", 0.5}};
  j["rest_time_ms"] = 300.0;
  j["settle_time_ms"] = 100.0;
  j["record"] = {"bed", "segregation", "heap", "flow", "blade_force"};
  j["heap_samples"] = 6;
  j["heap_sample_range"] = {0.0, 0.84};
  j["heap_small_large_samples"] = 30;
  j["flow_snapshot_fraction"] = 0.5;
  j["blade_force_points"] = 400;
  j["removal_interval_steps"] = 200;
  auto level = [&](double L_supply, double L_spread, double blind, double analysis_len,
                   double width, double d_min, double E, double dt_fraction, double rest_ms,
                   double settle_ms) {
    j["supply_length_mm"] = L_supply;
    j["spreading_length_mm"] = L_spread;
    j["blind_length_mm"] = blind;
    j["analysis_length_mm"] = analysis_len;
    j["width_um"] = width;
    j["powder"]["d_min_um"] = d_min;
    j["material"]["E_Pa"] = E;  // surface energy scales with (E / 2e8)^(2/5)
    j["dt_fraction"] = dt_fraction;
    j["rest_time_ms"] = rest_ms;
    j["settle_time_ms"] = settle_ms;
  };
  // Short plates (up to about 1 mm): fewer samples, and the heap (about 0.3 mm long) must still
  // end on the plate.
  auto short_plate = [&](double d_max) {
    j["powder"]["d_max_um"] = d_max;
    j["heap_samples"] = 4;
    j["heap_sample_range"] = {0.0, 0.4};
    j["heap_small_large_samples"] = 10;
    j["blade_force_points"] = 100;
  };
  if (name == "spreading-smoke") {
    // CI: seconds. Large, few particles, a soft modulus and the shortest rest that covers the
    // release; four recoating-angle samples.
    level(0.6, 0.6, 0.15, 0.4, 200.0, 15.0, 2e6, 0.2, 6.0, 3.0);
    short_plate(40.0);
  } else if (name == "spreading-quick") {
    // From the fidelity study (experiments/accuracy, README "Accuracy against time"): per knob
    // the cheapest setting whose metrics stay within 2 replicate spreads of the finest one
    // measured, with the overlap criterion of physics.md (< 0.01) met: E 2e7 (2e6 broke the
    // criterion, 0.024, and changed the OAT conclusions), dt 0.3, a 0.9 mm supply (0.6 moved
    // D43), d_min 12 um (15 moved RA_attack), the smoke plate, width, d_max, rest and settle.
    level(0.9, 0.6, 0.15, 0.4, 200.0, 12.0, 2e7, 0.3, 6.0, 3.0);
    short_plate(40.0);
  } else if (name == "spreading-standard") {
    // Every knob at the finest setting the fidelity study's ladder measured (README "Accuracy
    // against time"), so that a campaign here is the study's finest affordable level: width
    // 300 um, supply and plate 0.9 mm, d_min 12 um, d_max 50 um, rest 10 ms, settle 6 ms; and
    // E 6e7 with dt 0.2 instead of the ladder's 2e8 and 0.05, both within 2 spreads of those at
    // a sixth of their cost, with the overlap criterion met with margin (0.0059 at 6e7 against
    // 0.0081 at 2e7). The previous standard (3 mm supply and plate, d_min 10, d_max 60, E 2e7,
    // dt 0.3; 26 CPU-min a run) went unstable in 1 of 2 runs (overlap 0.05).
    level(0.9, 0.9, 0.15, 0.4, 300.0, 12.0, 6e7, 0.2, 10.0, 6.0);
    short_plate(50.0);
  } else if (name != "spreading-paper") {
    throw InputError("preset", "unknown spreading preset \"" + name + "\"");
  }
  return j;
}

}  // namespace ss
