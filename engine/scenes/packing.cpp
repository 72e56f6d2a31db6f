// `packing`: particles poured into a box with declared periodic axes onto a plate at z = 0
// and settled; or, with `initial_state`, a given state run for a number of steps (the
// benchmark bed). Metrics: packing fraction in the bulk of the bed and mean coordination.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <type_traits>
#include <utility>

#include "engine/generation.hpp"
#include "engine/scene.hpp"
#include "engine/scenes/common_presets.hpp"
#include "engine/io/lammps_data.hpp"
#include "engine/scenes/packing_state.hpp"
#include "engine/scenes/run_checkpoints.hpp"

namespace ss {
namespace {

struct PackingScene : Scene {
  CommonScene c;
  int64_t particles = 0;
  double d_min = 0, d_max = 0;  // uniform diameters, m
  Vec3 box;                      // m
  std::array<bool, 3> periodic{false, false, false};
  std::optional<int64_t> steps;
  double settle_time = 0;
  double ke_threshold = 0;  // J per particle; 0: run the full settle time
  std::string initial_state;
  Vec3 box_lo;  // lower corner of the box (the data file's, with an initial state)
  double skin = 0;

  double estimated_particle_steps() const override {
    return static_cast<double>(particles) * static_cast<double>(steps.value_or(0));
  }

  Result run(const RunOptions& opts) override {
    SystemConfig cfg = make_config(c, opts.threads);
    cfg.domain.periodic = periodic;
    cfg.domain.lo = {box_lo.x, box_lo.y, box_lo.z};
    cfg.domain.hi = {box_lo.x + box.x, box_lo.y + box.y, box_lo.z + box.z};
    cfg.skin = skin;
    System sys(cfg);
    if (!initial_state.empty()) {
      load_packing_state(initial_state, sys, c.material.rho);
    } else {
      Rng rng = Rng::for_scene(c.seed);
      std::vector<double> radii(static_cast<size_t>(particles));
      for (auto& r : radii) r = 0.5 * rng.uniform(d_min, d_max);
      std::sort(radii.begin(), radii.end(), std::greater<>());
      PlacementRegion reg;
      reg.lo = {0, 0, 0};
      reg.hi = box;
      reg.periodic = {periodic[0], periodic[1], false};
      const auto pos = place_without_overlap(radii, reg, rng);
      for (size_t i = 0; i < radii.size(); ++i) sys.add_particle(radii[i], pos[i], {}, {}, static_cast<int64_t>(i + 1));
    }
    perturb_velocities(sys, c.seed, c.replicate, 1e-4);
    add_box_walls(sys);
    sys.set_dt(resolve_dt(c, sys));
    sys.initialize();
    const int64_t total = steps ? *steps : static_cast<int64_t>(std::ceil(settle_time / sys.dt()));
    ProgressReporter prog(opts, sys.particles().size());
    const double t0 = monotonic_seconds();
    int64_t done = 0;
    const double n = static_cast<double>(sys.particles().size());
    // Checkpoints hold the System and the steps done; the loop's top is the pause point.
    RunCheckpoints checkpoints(opts);
    auto state = [&](auto& a, auto& s) {
      if constexpr (std::decay_t<decltype(a)>::kLoading)
        s.load_state(a);
      else
        s.save_state(a);
      a(done);
    };
    if (const auto c = checkpoints.newest()) {
      StateReader in(c->payload, "payload");
      state(in, sys);
      in.expect_end();
      checkpoints.resumed_at(sys.steps());
    }
    while (done < total && sys.status() == RunOutcome::Ok) {
      if (!checkpoints.pause_point(sys.steps(), [&](StateWriter& out) { state(out, std::as_const(sys)); })) {
        sys.set_status(RunOutcome::Cancelled, "cancelled");
        break;
      }
      const int64_t chunk = std::min<int64_t>(200, total - done);
      done += sys.run(chunk);
      prog.update("settle", sys.time(), static_cast<double>(done) / static_cast<double>(total), done);
      if (prog.cancelled() && !checkpoints.enabled()) {
        sys.set_status(RunOutcome::Cancelled, "cancelled");
        break;
      }
      if (!steps && ke_threshold > 0 && sys.kinetic_energy() / n < ke_threshold) break;
    }
    const double wall = monotonic_seconds() - t0;
    Result res;
    measure(sys, res);
    finish_result(res, sys, wall, done);
    if (checkpoints.enabled()) res.timings["checkpoints"] = checkpoints.summary();
    if (!opts.out_dir.empty()) save_packing_state(opts.out_dir + "/final_state.data", sys);
    return res;
  }

  void add_box_walls(System& sys) const {
    const double big = 1.0;
    BoxWall plate;
    plate.name = "plate";
    plate.lo = {-big, -big, -1e-3};
    plate.hi = {big, big, 0.0};
    plate.type = ContactType::PoPl;
    sys.add_wall(plate);
    for (int a = 0; a < 2; ++a) {
      if (periodic[static_cast<size_t>(a)]) continue;
      const double L = a == 0 ? box.x : box.y;
      for (int side = 0; side < 2; ++side) {
        BoxWall w;
        w.name = std::string(a == 0 ? "x" : "y") + (side ? "_hi" : "_lo");
        w.type = ContactType::PoPl;
        w.lo = {-big, -big, -1e-3};
        w.hi = {big, big, big};
        double& lo = a == 0 ? w.lo.x : w.lo.y;
        double& hi = a == 0 ? w.hi.x : w.hi.y;
        if (side == 0) lo = -1e-3, hi = 0.0;
        else lo = L, hi = L + 1e-3;
        sys.add_wall(w);
      }
    }
  }

  void measure(const System& sys, Result& res) const {
    const auto& p = sys.particles();
    double top = 0, dmax = 0;
    for (size_t i = 0; i < p.size(); ++i) top = std::max(top, p.z[i] + p.r[i]), dmax = std::max(dmax, 2 * p.r[i]);
    // Bulk slab: one largest diameter above the plate to two below the free surface.
    double a = dmax, b = top - 2 * dmax;
    if (b - a < dmax) a = 0, b = top;
    double v = 0;
    for (size_t i = 0; i < p.size(); ++i) v += sphere_slab_volume(p.z[i], p.r[i], a, b);
    const double area = box.x * box.y;
    res.metrics["packing_fraction"] = b > a ? v / (area * (b - a)) : 0.0;
    res.metrics["packing_slab_um"] = {a * 1e6, b * 1e6};
    res.metrics["bed_height_um"] = top * 1e6;
    const auto cnt = sys.contact_counts();
    res.metrics["mean_coordination"] = p.size() ? 2.0 * static_cast<double>(cnt.pair_contacts) / static_cast<double>(p.size()) : 0.0;
    res.metrics["wall_contacts"] = cnt.wall_contacts;
    res.metrics["kinetic_energy_J"] = sys.kinetic_energy();
    res.metrics["memory_bytes_per_particle"] =
        p.size() ? static_cast<double>(sys.memory_bytes()) / static_cast<double>(p.size()) : 0.0;
    res.metrics["neighbour_rebuilds"] = sys.rebuilds();
    res.metrics["candidate_filters"] = sys.candidate_filters();
    const double np_ = p.size() ? static_cast<double>(p.size()) : 1.0;
    res.metrics["neighbour_entries_per_particle"] = static_cast<double>(sys.neighbour_entries()) / np_;
    res.metrics["candidate_pairs_per_particle"] = static_cast<double>(sys.candidate_pairs()) / np_;
  }
};

}  // namespace

std::unique_ptr<Scene> parse_packing(ObjectReader& r) {
  auto s = std::make_unique<PackingScene>();
  s->c = parse_common(r, 9.81);
  auto box = r.numbers("box_um", 3, 3, 1e-3, 1e6);
  s->box = {box[0] * 1e-6, box[1] * 1e-6, box[2] * 1e-6};
  if (r.has("periodic")) {
    const json& per = r.raw("periodic");
    if (!per.is_array()) throw InputError(r.path_of("periodic"), "must be an array of axis names \"x\", \"y\"");
    for (size_t k = 0; k < per.size(); ++k) {
      const std::string path = r.path_of("periodic") + "[" + std::to_string(k) + "]";
      if (!per[k].is_string() || (per[k] != "x" && per[k] != "y"))
        throw InputError(path, "must be \"x\" or \"y\" (z is bounded by the plate)");
      s->periodic[per[k] == "x" ? 0 : 1] = true;
    }
  }
  if (r.has("initial_state")) {
    ObjectReader is = r.object("initial_state");
    s->initial_state = is.string("lammps_data");
    is.finish();
  } else {
    s->particles = r.integer("particles", 1, 10000000);
    ObjectReader d = r.object("diameter_um");
    s->d_min = d.number_excl("min", 0, true, 1e5, false) * 1e-6;
    s->d_max = d.number_excl("max", 0, true, 1e5, false) * 1e-6;
    d.finish();
    if (s->d_max < s->d_min) throw InputError("diameter_um.max", "must be >= diameter_um.min");
  }
  if (r.has("steps")) s->steps = r.integer("steps", 0, 1000000000000LL);
  s->settle_time = r.number_or("settle_time_s", 0.0, 0.0, 100.0);
  if (!s->steps && !(s->settle_time > 0))
    throw InputError("settle_time_s", "give settle_time_s > 0 or steps");
  s->ke_threshold = r.number_or("ke_threshold_J", 0.0, 0.0, 1.0);
  s->skin = r.number_or("skin_um", 0.0, 0.0, 1e4) * 1e-6;
  r.finish();
  if (!s->initial_state.empty()) {
    // The periodic box must be the one the state was written in: a mismatch would make
    // particles overlap across the boundary at the first step.
    const LammpsBox fb = read_packing_state_box(s->initial_state);
    const double lo[2] = {fb.xlo, fb.ylo}, len[2] = {fb.xhi - fb.xlo, fb.yhi - fb.ylo};
    const double want[2] = {s->box.x, s->box.y};
    for (int a = 0; a < 2; ++a) {
      if (!s->periodic[static_cast<size_t>(a)]) continue;
      if (std::fabs(want[a] - len[a]) > 1e-6 * len[a])
        throw InputError("box_um[" + std::to_string(a) + "]",
                         "periodic length " + format_number(want[a] * 1e6) +
                             " um differs from the initial state's box (" +
                             format_number(len[a] * 1e6) + " um in " + s->initial_state + ")");
    }
    s->box_lo = {lo[0], lo[1], 0.0};
  }
  return s;
}

json preset_packing() {
  json j = reference_common("packing", 9.81);
  j["contact"] = reference_contact(0.0);
  j["particles"] = 400;
  j["diameter_um"] = {{"min", 10.0}, {"max", 30.0}};
  j["box_um"] = {200.0, 200.0, 400.0};
  j["periodic"] = {"x", "y"};
  j["settle_time_s"] = 0.01;
  j["ke_threshold_J"] = 0.0;
  j["skin_um"] = 0.0;
  return j;
}

}  // namespace ss
