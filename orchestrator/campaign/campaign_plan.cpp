// Expansion of a campaign into runs: the design's points (through its registry entry), then
// the replicates, each run a resolved scene checked by parse_scene and keyed by its hash.
#include "orchestrator/campaign/campaign_plan.hpp"

#include <stdexcept>

#include "engine/scene.hpp"
#include "orchestrator/designs/registry.hpp"
#include "engine/util/sha256.hpp"

namespace ss::campaign {

namespace {

doe::Problem make_problem(const CampaignSpec& spec) {
  doe::Problem p;
  for (const auto& f : spec.factors) {
    doe::Factor df;
    df.name = f.name();
    if (f.bounds) {
      df.lo = (*f.bounds)[0];
      df.hi = (*f.bounds)[1];
    }
    df.levels = f.levels;
    df.reference = base_value(spec.base_scene, f);
    p.factors.push_back(std::move(df));
  }
  return p;
}

std::size_t total_runs(const CampaignSpec& spec, std::size_t rows) {
  const auto& r = spec.replicates;
  const std::size_t extra = static_cast<std::size_t>(r.same_initial_state - 1) +
                            static_cast<std::size_t>(r.new_generation);
  return r.every_point ? rows * (1 + extra) : rows + extra;
}

PlannedRun make_run(const json& scene, std::int64_t point, const std::string& kind,
                    std::int64_t index, const json& factors) {
  PlannedRun run;
  run.point_index = point;
  run.replicate_kind = kind;
  run.replicate_index = index;
  run.factors = factors;
  run.scene = scene;
  run.hash = scene_hash(scene);
  const auto seed = scene.find("seed");
  run.seed = seed != scene.end() && seed->is_number_unsigned() ? seed->get<std::uint64_t>() : 0;
  return run;
}

// The point's run and its replicates, each checked by parse_scene.
void add_point(CampaignPlan& plan, std::int64_t point, const json& scene, const json& factors,
               bool replicated) {
  auto check = [&](const json& s, const std::string& field, const std::string& what) {
    try {
      parse_scene(s);
    } catch (const InputError& e) {
      throw InputError(field, what + " is not a valid scene: " + std::string(e.what()));
    }
  };
  check(scene, "design", "point " + std::to_string(point) + " " + factors.dump());
  plan.runs.push_back(make_run(scene, point, kPointRun, 0, factors));
  if (!replicated) return;
  const auto& rep = plan.spec.replicates;
  const std::int64_t base_replicate = scene.value("replicate", std::int64_t{0});
  for (int k = 1; k < rep.same_initial_state; ++k) {
    json s = scene;
    s["replicate"] = base_replicate + k;
    check(s, "replicates.same_initial_state",
          "replicate " + std::to_string(k) + " of point " + std::to_string(point));
    plan.runs.push_back(make_run(s, point, kSameState, k, factors));
  }
  const std::uint64_t base_seed = scene.value("seed", std::uint64_t{1});
  for (int k = 1; k <= rep.new_generation; ++k) {
    json s = scene;
    s["seed"] = base_seed + kGenerationSeedStep * static_cast<std::uint64_t>(k);
    check(s, "replicates.new_generation",
          "new generation " + std::to_string(k) + " of point " + std::to_string(point));
    plan.runs.push_back(make_run(s, point, kNewGeneration, k, factors));
  }
}

}  // namespace

std::string scene_hash(const json& scene) { return sha256_hex(scene.dump()); }

std::vector<db::PointRun> CampaignPlan::point_runs() const {
  std::vector<db::PointRun> out;
  out.reserve(runs.size());
  for (const auto& r : runs) {
    db::PointRun p;
    p.point_index = r.point_index;
    p.replicate_kind = r.replicate_kind;
    p.replicate_index = r.replicate_index;
    p.factors_json = r.factors.dump();
    p.run_hash = r.hash;
    p.scene_json = r.scene.dump();
    p.seed = r.seed;
    out.push_back(std::move(p));
  }
  return out;
}

CampaignPlan plan_campaign(const CampaignSpec& spec) {
  CampaignPlan plan;
  plan.spec = spec;
  plan.problem = make_problem(spec);
  const auto& d = spec.design;
  const DesignEntry& design_entry = design(d.type);

  const std::size_t rows = design_entry.rows(d, plan.problem);
  const std::size_t runs = total_runs(spec, rows);
  if (runs > spec.limits.max_runs)
    throw InputError("design", "the " + d.type + " design makes " + std::to_string(runs) +
                                   " runs (" + std::to_string(rows) +
                                   " points with their replicates), more than limits.max_runs = " +
                                   std::to_string(spec.limits.max_runs));
  try {
    design_entry.expand(plan);
  } catch (const std::invalid_argument& e) {
    throw InputError("design", e.what());
  } catch (const std::length_error& e) {
    throw InputError("design", e.what());
  }

  const auto names = plan.problem.names();
  for (std::size_t k = 0; k < plan.points.size(); ++k) {
    const auto& x = plan.points[k];
    json scene = spec.base_scene;
    json factors = json::object();
    for (std::size_t i = 0; i < x.size(); ++i) {
      // oat moves one factor; the others keep the base scene's text exactly (same hash).
      const bool moved = !plan.oat || plan.oat->varied[k] == static_cast<int>(i);
      if (moved) scene = apply_factor(std::move(scene), spec.factors[i], x[i]);
      factors[names[i]] = x[i];
    }
    // Replicates of the reference (oat's row 0), or of every point if asked.
    const bool replicated =
        spec.replicates.every_point || (design_entry.around_reference && k == 0);
    add_point(plan, static_cast<std::int64_t>(k), scene, factors, replicated);
  }
  return plan;
}

CampaignPlan load_campaign(const json& campaign_file) {
  return plan_campaign(parse_campaign_spec(campaign_file));
}

std::optional<std::int64_t> find_live_campaign(db::Store& store, const CampaignSpec& spec) {
  for (const auto& c : store.list_campaigns()) {
    if (c.name != spec.name || c.status == db::CampaignStatus::cancelled) continue;
    const auto stored = json::parse(c.spec_json, nullptr, false);
    if (!stored.is_discarded() && sha256_hex(stored.dump()) == spec.spec_hash) return c.id;
  }
  return std::nullopt;
}

}  // namespace ss::campaign
