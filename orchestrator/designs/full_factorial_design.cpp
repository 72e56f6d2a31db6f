// The full_factorial design: every combination of the factors' levels. Its analysis gives main
// effects, their noise from the replicates, and the share of the variance left to interactions.
#include "orchestrator/sensitivity/analyze_factorial.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/design_entries.hpp"
#include "orchestrator/designs/full_factorial_sampler.hpp"

namespace ss::campaign {

namespace {

std::size_t rows(const DesignSpec&, const doe::Problem& p) {
  double n = 1;
  for (const auto& f : p.factors) n *= static_cast<double>(f.levels.size());
  return n > 1e12 ? static_cast<std::size_t>(1e12) : static_cast<std::size_t>(n);
}

void expand(CampaignPlan& plan) {
  plan.points = doe::full_factorial(plan.problem, plan.spec.limits.max_runs);
}

json analyse(const CampaignPlan& plan, const PointValues& values, const std::string& metric,
             std::vector<std::string>& notes) {
  const auto y = means_or_note(values, metric, "factorial", notes);
  if (y.empty()) return nullptr;
  const Pooled noise = pooled(values);
  const auto r = sa::analyze_factorial(plan.problem, plan.points, y, noise.std);
  json m = json::object();
  for (const auto& f : r.factors)
    m[f.name] = {{"levels", f.levels},
                 {"mean", f.mean},
                 {"main_effect", f.main_effect},
                 {"effect", f.effect},
                 {"noise_std", noise.runs ? json(f.effect_noise_std) : json(nullptr)},
                 {"within_noise", noise.runs ? json(f.within_noise) : json(nullptr)},
                 {"interaction_share", r.interaction_share}};
  return m;
}

}  // namespace

DesignEntry full_factorial_design() {
  DesignEntry e;
  e.name = "full_factorial";
  e.factor_values = FactorValues::levels;
  e.rows = rows;
  e.expand = expand;
  e.report_section = "factorial";
  e.analyse = analyse;
  e.columns = {{"effect", "effect"}, {"noise_std", "noise_std"}, {"in noise", "within_noise"}};
  e.plots = {"scatter", "main_effect_rank"};
  return e;
}

}  // namespace ss::campaign
