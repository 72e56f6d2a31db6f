// The morris design: r elementary-effects trajectories of D + 1 points on a grid of `levels`
// levels. Its analysis gives mu, mu_star (with a bootstrap confidence interval) and sigma.
#include "orchestrator/sensitivity/analyze_morris.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/design_entries.hpp"
#include "orchestrator/designs/morris_sampler.hpp"
#include "engine/util/json_number.hpp"

namespace ss::campaign {

namespace {

std::size_t rows(const DesignSpec& d, const doe::Problem& p) { return d.r * (p.dim() + 1); }

void expand(CampaignPlan& plan) {
  const auto& d = plan.spec.design;
  plan.morris = doe::morris(plan.problem, d.r, d.levels, d.seed);
  plan.points = plan.morris->points;
}

json analyse(const CampaignPlan& plan, const PointValues& values, const std::string& metric,
             std::vector<std::string>& notes) {
  const auto y = means_or_note(values, metric, "morris", notes);
  if (y.empty()) return nullptr;
  const auto r = sa::analyze_morris(plan.problem, *plan.morris, y, plan.spec.design.seed);
  json m = json::object();
  for (std::size_t i = 0; i < r.names.size(); ++i)
    m[r.names[i]] = {{"mu", json_number_or_null(r.mu[i])},
                     {"mu_star", json_number_or_null(r.mu_star[i])},
                     {"mu_star_conf", json_number_or_null(r.mu_star_conf[i])},
                     {"sigma", json_number_or_null(r.sigma[i])}};
  return m;
}

}  // namespace

DesignEntry morris_design() {
  DesignEntry e;
  e.name = "morris";
  e.fields = {{.name = "r",
               .label = "r (trajectories)",
               .min = 2,
               .max = 1000000,
               .fallback = std::nullopt,
               .suggested = 10,
               .store = [](DesignSpec& s, long long v) { s.r = static_cast<std::size_t>(v); }},
              {.name = "levels",
               .label = "levels (grid)",
               .min = 2,
               .max = 1000,
               .fallback = 4,
               .store = [](DesignSpec& s, long long v) { s.levels = static_cast<std::size_t>(v); },
               .even_reason = "so the Morris step stays on the grid"},
              seed_field()};
  e.rows = rows;
  e.expand = expand;
  e.report_section = "morris";
  e.analyse = analyse;
  e.columns = {{"mu_star", "mu_star"}, {"conf", "mu_star_conf"}, {"mu", "mu"}, {"sigma", "sigma"}};
  e.plots = {"scatter", "morris"};
  return e;
}

}  // namespace ss::campaign
