// Scene JSON shared by every kind (materials, contact tables, dt), the kind registry, presets,
// result timings and the throttled progress reporter.
#include "engine/scene.hpp"

#include "engine/dem/contact_batch.hpp"

#include <sys/resource.h>

#include <cmath>

namespace ss {

json Result::to_json() const {
  json j;
  j["status"] = run_outcome_name(status);
  j["reason"] = reason;
  j["metrics"] = metrics;
  j["series"] = series;
  j["timings"] = timings;
  return j;
}

namespace {

ContactParams parse_contact_params(ObjectReader& r, const ContactParams* base) {
  ContactParams p;
  auto get = [&](const char* key, double lo, double hi, double fallback_val, bool have_fallback) {
    if (r.has(key)) return r.number(key, lo, hi);
    if (!have_fallback) throw InputError(r.path_of(key), "is required (or give it under contact.all)");
    return fallback_val;
  };
  const bool fb = base != nullptr;
  p.surface_energy = get("surface_energy", 0.0, 1.0, fb ? base->surface_energy : 0, fb);
  p.sliding_friction = get("sliding_friction", 0.0, 10.0, fb ? base->sliding_friction : 0, fb);
  p.rolling_friction = get("rolling_friction", 0.0, 10.0, fb ? base->rolling_friction : 0, fb);
  p.restitution = get("restitution", 0.0, 1.0, fb ? base->restitution : 0, fb);
  r.finish();
  return p;
}

}  // namespace

CommonScene parse_common(ObjectReader& r, double default_gravity) {
  CommonScene c;
  c.kind = r.string("kind");
  {
    ObjectReader m = r.object("material");
    c.material.E = m.number_excl("E_Pa", 0, true, 1e13, false);
    c.material.nu = m.number_excl("nu", -1, true, 0.5, true);
    c.material.rho = m.number_excl("rho_kg_m3", 0, true, 1e5, false);
    m.finish();
  }
  {
    ObjectReader ct = r.object("contact");
    std::optional<ContactParams> all;
    if (ct.has("all")) {
      ObjectReader a = ct.object("all");
      all = parse_contact_params(a, nullptr);
    }
    for (int t = 0; t < 3; ++t) {
      const char* name = kContactTypeNames[static_cast<size_t>(t)];
      if (ct.has(name)) {
        ObjectReader one = ct.object(name);
        c.contact_input[static_cast<size_t>(t)] = parse_contact_params(one, all ? &*all : nullptr);
      } else if (all) {
        c.contact_input[static_cast<size_t>(t)] = *all;
      } else {
        throw InputError(ct.path_of(name), "is required (or give contact.all)");
      }
    }
    ct.finish();
  }
  if (r.has("dt_s")) c.dt_s = r.number_excl("dt_s", 0, true, 1e-3, false);
  c.dt_fraction = r.number_excl("dt_fraction", 0, true, 1.0, false, &c.dt_fraction);
  c.seed = static_cast<uint64_t>(r.integer_or("seed", 1, 0, (1LL << 53)));
  c.replicate = r.integer_or("replicate", 0, 0, 1000000);
  c.gamma_reference_E =
      r.number_excl("surface_energy_reference_E_Pa", 0, true, 1e13, false, &c.gamma_reference_E);
  c.overlap_abort = r.number_excl("overlap_abort", 0, true, 1.0, false, &c.overlap_abort);
  c.max_speed = r.number_excl("max_speed_m_s", 0, true, 1e4, false, &c.max_speed);
  c.gravity = r.number_or("gravity_m_s2", default_gravity, 0.0, 1e4);
  c.general_kernel = r.string_or("kernel", "auto", {"auto", "general"}) == "general";
  // physics.md: gamma is stated at the reference modulus; keep adhesion equivalent at E_sim.
  c.contact = c.contact_input;
  for (auto& p : c.contact)
    p.surface_energy = scaled_surface_energy(p.surface_energy, c.material.E, c.gamma_reference_E);
  return c;
}

json common_to_json(const CommonScene& c) {
  json j;
  j["kind"] = c.kind;
  j["material"] = {{"E_Pa", c.material.E}, {"nu", c.material.nu}, {"rho_kg_m3", c.material.rho}};
  json ct = json::object();
  for (size_t t = 0; t < 3; ++t) {
    const auto& p = c.contact_input[t];
    ct[kContactTypeNames[t]] = {{"surface_energy", p.surface_energy},
                                {"sliding_friction", p.sliding_friction},
                                {"rolling_friction", p.rolling_friction},
                                {"restitution", p.restitution}};
  }
  j["contact"] = ct;
  j["dt_fraction"] = c.dt_fraction;
  if (c.dt_s) j["dt_s"] = *c.dt_s;
  j["seed"] = c.seed;
  j["replicate"] = c.replicate;
  j["surface_energy_reference_E_Pa"] = c.gamma_reference_E;
  j["overlap_abort"] = c.overlap_abort;
  j["max_speed_m_s"] = c.max_speed;
  j["gravity_m_s2"] = c.gravity;
  j["kernel"] = c.general_kernel ? "general" : "auto";
  return j;
}

SystemConfig make_config(const CommonScene& c, int threads) {
  SystemConfig cfg;
  cfg.material = c.material;
  cfg.contact = c.contact;
  cfg.gravity = c.gravity;
  cfg.overlap_abort = c.overlap_abort;
  cfg.max_speed = c.max_speed;
  cfg.threads = threads;
  cfg.force_general_kernel = c.general_kernel;
  return cfg;
}

double resolve_dt(const CommonScene& c, const System& sys) {
  return c.dt_s ? *c.dt_s : c.dt_fraction * sys.rayleigh_dt();
}

std::unique_ptr<Scene> parse_scene(const json& j) {
  ObjectReader r(j, "");
  const std::string kind =
      r.string("kind", {"collision", "pull_off", "rolling", "packing", "function", "spreading"});
  if (kind == "function") return parse_function(r);
  if (kind == "spreading") return parse_spreading(r);
  if (kind == "collision") return parse_collision(r);
  if (kind == "pull_off") return parse_pull_off(r);
  if (kind == "rolling") return parse_rolling(r);
  return parse_packing(r);
}

std::vector<std::string> preset_names() {
  return {"collision",       "pull_off",        "rolling",           "packing",
          "function",        "spreading-smoke", "spreading-quick",   "spreading-standard",
          "spreading-paper"};
}

json preset_scene(const std::string& name) {
  if (name == "collision") return preset_collision();
  if (name == "pull_off") return preset_pull_off();
  if (name == "rolling") return preset_rolling();
  if (name == "packing") return preset_packing();
  if (name == "function") return preset_function();
  if (name.rfind("spreading-", 0) == 0)
    for (const auto& n : preset_names())
      if (n == name) return preset_spreading(name);
  std::string list;
  for (const auto& n : preset_names()) list += (list.empty() ? "" : ", ") + n;
  throw InputError("preset", "unknown preset \"" + name + "\"; known: " + list);
}

void finish_result(Result& res, const System& sys, double wall_s, int64_t steps) {
  res.status = sys.status();
  res.reason = sys.reason();
  const double n = static_cast<double>(sys.particles().size());
  res.timings["wall_time_s"] = wall_s;
  // Processor time of the whole process (all threads, generation included): on a shared
  // machine a single-threaded run's CPU time is the cost that other load does not inflate.
  rusage ru{};
  ::getrusage(RUSAGE_SELF, &ru);
  res.timings["cpu_time_s"] = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
                              1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  res.timings["steps"] = steps;
  res.timings["particles"] = sys.particles().size();
  res.timings["dt_s"] = sys.dt();
  res.timings["particle_steps_per_s"] = wall_s > 0 ? n * static_cast<double>(steps) / wall_s : 0.0;
  res.timings["kernel"] = sys.kernel_name();
  res.timings["simd"] = pair_batch_isa();
  res.timings["threads"] = sys.config().threads;
  res.metrics["max_overlap_ratio"] = sys.max_overlap_ratio_seen();
  // Where the overlap criterion is strained: per contact kind, and when (a diagnostic, so a
  // series rather than metrics that campaigns would analyse).
  json by_kind = json::object();
  for (const auto& [kind, ratio] : sys.max_overlap_by_contact()) by_kind[kind] = ratio;
  res.series["overlap"] = {{"max_ratio_by_contact", by_kind},
                           {"time_of_max_ms", sys.max_overlap_time() * 1e3}};
  if (res.status != RunOutcome::Ok) {
    // physics.md: the partial metrics of an unstable run are not reported as valid.
    res.series["partial_metrics"] = res.metrics;
    res.metrics = json::object();
  }
}

ProgressReporter::ProgressReporter(const RunOptions& opts, size_t particles)
    : opts_(opts), particles_(particles), start_(monotonic_seconds()) {}

void ProgressReporter::update(const std::string& phase, double sim_time, double fraction,
                              int64_t steps_done) {
  if (!opts_.progress) return;
  const double now = monotonic_seconds();
  // Throttled, except that a new phase is always reported.
  if (last_ >= 0 && now - last_ < 0.25 && fraction < 1.0 && phase == last_phase_) return;
  last_ = now;
  last_phase_ = phase;
  RunProgress p;
  p.phase = phase;
  p.sim_time_s = sim_time;
  p.fraction = std::clamp(fraction, 0.0, 1.0);
  const double el = now - start_;
  p.particle_steps_per_s = el > 0 ? static_cast<double>(particles_) * static_cast<double>(steps_done) / el : 0;
  p.eta_s = p.fraction > 1e-6 ? el * (1.0 - p.fraction) / p.fraction : -1;
  opts_.progress(p);
}

}  // namespace ss
