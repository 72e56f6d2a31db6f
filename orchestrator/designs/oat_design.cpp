// The oat design: the reference run, then each factor's levels with every other factor at the
// base scene's value. Its analysis compares each level with the reference and its noise.
#include "orchestrator/sensitivity/analyze_oat.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/design_entries.hpp"
#include "orchestrator/designs/oat_sampler.hpp"
#include "engine/util/statistics.hpp"

namespace ss::campaign {

namespace {

std::size_t rows(const DesignSpec&, const doe::Problem& p) {
  std::size_t n = 1;
  for (const auto& f : p.factors)
    for (double level : f.levels) n += level != *f.reference ? 1 : 0;
  return n;
}

void expand(CampaignPlan& plan) {
  plan.oat = doe::oat(plan.problem);
  plan.points = plan.oat->points;
}

// Levels whose runs gave no value drop out; the rest are still compared with the reference.
json analyse(const CampaignPlan& plan, const PointValues& values, const std::string& metric,
             std::vector<std::string>& notes) {
  const auto& design = *plan.oat;
  if (values[0].empty()) {
    notes.push_back(metric + ": the reference point has no value; oat skipped");
    return nullptr;
  }
  doe::OatDesign reduced;
  PointValues y;
  for (std::size_t k = 0; k < design.points.size(); ++k) {
    if (values[k].empty()) {
      notes.push_back(metric + ": point " + std::to_string(k) + " has no value; left out");
      continue;
    }
    reduced.points.push_back(design.points[k]);
    reduced.varied.push_back(design.varied[k]);
    y.push_back(values[k]);
  }
  const bool noise_known = values[0].size() >= 2;
  const double noise = sample_stdev(values[0]);
  const auto res = sa::analyze_oat(plan.problem, reduced, y, noise);
  json out = json::object();
  for (const auto& f : res.factors) {
    out[f.name] = {{"levels", f.levels},
                   {"mean", f.mean},
                   {"std", f.stdev},
                   {"n", f.n},
                   {"effect", f.effect},
                   {"noise_std", noise_known ? json(noise) : json(nullptr)},
                   {"within_noise", noise_known ? json(f.within_noise) : json(nullptr)}};
  }
  return out;
}

}  // namespace

DesignEntry oat_design() {
  DesignEntry e;
  e.name = "oat";
  e.factor_values = FactorValues::levels;
  e.around_reference = true;
  e.rows = rows;
  e.expand = expand;
  e.report_section = "oat";
  e.analyse = analyse;
  e.columns = {{"effect", "effect"}, {"noise_std", "noise_std"}, {"in noise", "within_noise"}};
  e.plots = {"oat_effects", "oat_rank", "fidelity"};
  return e;
}

}  // namespace ss::campaign
