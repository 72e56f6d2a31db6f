// The sobol design: Saltelli sampling, N (D + 2) points. Its analysis gives first-order and
// total Sobol indices with bootstrap confidence intervals.
#include "orchestrator/sensitivity/analyze_sobol.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/design_entries.hpp"
#include "orchestrator/designs/sobol_sampler.hpp"
#include "engine/util/json_number.hpp"

namespace ss::campaign {

namespace {

std::size_t rows(const DesignSpec& d, const doe::Problem& p) { return d.n * (p.dim() + 2); }

void expand(CampaignPlan& plan) {
  auto s = doe::saltelli(plan.problem, plan.spec.design.n, plan.spec.design.seed);
  plan.sobol = s.layout;
  plan.points = std::move(s.points);
}

json analyse(const CampaignPlan& plan, const PointValues& values, const std::string& metric,
             std::vector<std::string>& notes) {
  const auto y = means_or_note(values, metric, "sobol", notes);
  if (y.empty()) return nullptr;
  const auto r = sa::analyze_sobol(plan.problem, *plan.sobol, y, plan.spec.design.seed);
  json m = json::object();
  for (std::size_t i = 0; i < r.names.size(); ++i)
    m[r.names[i]] = {{"S1", json_number_or_null(r.S1[i])},
                     {"S1_conf", json_number_or_null(r.S1_conf[i])},
                     {"ST", json_number_or_null(r.ST[i])},
                     {"ST_conf", json_number_or_null(r.ST_conf[i])}};
  return m;
}

}  // namespace

DesignEntry sobol_design() {
  DesignEntry e;
  e.name = "sobol";
  e.fields = {sample_count_field("n (base samples)", 2), seed_field()};
  e.rows = rows;
  e.expand = expand;
  e.report_section = "sobol";
  e.analyse = analyse;
  e.columns = {{"ST", "ST"}, {"ST_conf", "ST_conf"}, {"S1", "S1"}, {"S1_conf", "S1_conf"}};
  e.plots = {"scatter", "sobol"};
  return e;
}

}  // namespace ss::campaign
