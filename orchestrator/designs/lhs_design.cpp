// The lhs design: a Latin hypercube of n points over the factors' bounds. Its analysis is a
// linear regression: standardised coefficients, Spearman's rho and R^2.
#include <cmath>
#include <stdexcept>

#include "orchestrator/sensitivity/analyze_regression.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/design_entries.hpp"
#include "orchestrator/designs/lhs_sampler.hpp"

namespace ss::campaign {

namespace {

std::size_t rows(const DesignSpec& d, const doe::Problem&) { return d.n; }

void expand(CampaignPlan& plan) {
  plan.points = doe::lhs(plan.problem, plan.spec.design.n, plan.spec.design.seed);
}

json analyse(const CampaignPlan& plan, const PointValues& values, const std::string& metric,
             std::vector<std::string>& notes) {
  const auto y = means_or_note(values, metric, "regression", notes);
  if (y.empty()) return nullptr;
  json m = json::object();
  try {
    const auto r = sa::analyze_regression(plan.problem, plan.points, y);
    for (std::size_t i = 0; i < r.names.size(); ++i)
      m[r.names[i]] = {{"SRC", r.src[i]},
                       {"abs_SRC", std::abs(r.src[i])},
                       {"spearman", r.spearman[i]},
                       {"R2", r.r2}};
  } catch (const std::invalid_argument& e) {
    notes.push_back(metric + ": " + e.what());
    return nullptr;
  }
  return m;
}

}  // namespace

DesignEntry lhs_design() {
  DesignEntry e;
  e.name = "lhs";
  e.fields = {sample_count_field("n (points)", 1), seed_field()};
  e.rows = rows;
  e.expand = expand;
  e.report_section = "regression";
  e.analyse = analyse;
  e.columns = {{"|SRC|", "abs_SRC"}, {"SRC", "SRC"}, {"spearman", "spearman"}, {"R2", "R2"}};
  e.plots = {"scatter", "regression"};
  return e;
}

}  // namespace ss::campaign
