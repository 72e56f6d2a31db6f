// The campaign report's sections for every design, from metric rows with values known in
// closed form (the runs themselves are exercised in test_campaign_run.cpp).
#include <gtest/gtest.h>

#include <cmath>

#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/campaign/report.hpp"

using namespace ss;
using namespace ss::campaign;

namespace {

json linear_campaign(const json& factors, const json& design, const json& coefficients) {
  json j;
  j["name"] = "report-test";
  j["base"]["preset"] = "function";
  // null removes the Ishigami constants (JSON merge patch) that `linear` does not take.
  json o = {{"name", "linear"}, {"coefficients", coefficients}, {"noise_std", 0.0},
            {"a", nullptr},     {"b", nullptr}};
  // One input x_i per coefficient; the preset's others removed.
  for (std::size_t i = 1; i <= 3; ++i)
    o["x" + std::to_string(i)] = i <= coefficients.size() ? json(0.0) : json(nullptr);
  j["base"]["overrides"] = o;
  j["factors"] = factors;
  j["design"] = design;
  j["limits"] = {{"max_runs", 5000}, {"run_timeout_s", 60}};
  return j;
}

db::MetricRow row(const PlannedRun& r, double value) {
  db::MetricRow m;
  m.point_index = r.point_index;
  m.replicate_kind = r.replicate_kind;
  m.replicate_index = r.replicate_index;
  m.run_hash = r.hash;
  m.key = "y";
  m.value = value;
  return m;
}

// y = sum c_i x_i at each planned run's point.
std::vector<db::MetricRow> linear_rows(const CampaignPlan& plan, const std::vector<double>& c) {
  std::vector<db::MetricRow> rows;
  for (const auto& r : plan.runs) {
    double y = 0;
    for (std::size_t i = 0; i < c.size(); ++i)
      y += c[i] * plan.points[static_cast<std::size_t>(r.point_index)][i];
    rows.push_back(row(r, y));
  }
  return rows;
}

}  // namespace

TEST(Report, NoiseIsBrokenDownByReplicateKind) {
  json spec = linear_campaign({{{"param", "x1"}, {"levels", {-1, 1}}}}, {{"type", "oat"}}, {5.0});
  spec["replicates"] = {{"same_initial_state", 3}, {"new_generation", 2}};
  const auto plan = load_campaign(spec);
  // The reference: its own run, 2 same-state replicates, 2 new generations; then 2 levels.
  ASSERT_EQ(plan.runs.size(), 5u + 2u);
  std::vector<db::MetricRow> rows;
  for (const auto& r : plan.runs) {
    double y = 0;
    if (r.point_index == 0) {
      if (r.replicate_kind == kSameState) y = r.replicate_index == 1 ? 0.1 : -0.1;
      if (r.replicate_kind == kNewGeneration) y = r.replicate_index == 1 ? 1.0 : -1.0;
    } else {
      y = 5.0 * plan.points[static_cast<std::size_t>(r.point_index)][0];
    }
    rows.push_back(row(r, y));
  }
  const json noise = report_from_rows(plan, rows)["noise"]["y"];
  // Same state: {0, 0.1, -0.1}, std 0.1. New generations: {0, 1, -1}, std 1.
  // All five: {0, 0.1, -0.1, 1, -1}: sum of squares 2.02 over 4.
  EXPECT_NEAR(noise["same_initial_state"]["std"].get<double>(), 0.1, 1e-12);
  EXPECT_EQ(noise["same_initial_state"]["runs"], 3);
  EXPECT_NEAR(noise["new_generation"]["std"].get<double>(), 1.0, 1e-12);
  EXPECT_EQ(noise["new_generation"]["runs"], 3);
  EXPECT_NEAR(noise["all"]["std"].get<double>(), std::sqrt(2.02 / 4), 1e-12);
  EXPECT_NEAR(noise["generation_to_state_ratio"].get<double>(), 10.0, 1e-9);
  // The OAT noise is that of every reference run together.
  const json oat = report_from_rows(plan, rows)["oat"]["y"]["x1"];
  EXPECT_NEAR(oat["noise_std"].get<double>(), std::sqrt(2.02 / 4), 1e-12);
}

TEST(Report, FullFactorialGetsMainEffects) {
  const json spec = linear_campaign(
      {{{"param", "x1"}, {"levels", {0, 1, 2}}}, {{"param", "x2"}, {"levels", {-1, 1}}}},
      {{"type", "full_factorial"}}, {3.0, -2.0});
  const auto plan = load_campaign(spec);
  ASSERT_EQ(plan.points.size(), 6u);
  const json rep = report_from_rows(plan, linear_rows(plan, {3.0, -2.0}));
  ASSERT_TRUE(rep.contains("factorial")) << rep.dump();
  const json f = rep["factorial"]["y"];
  EXPECT_NEAR(f["x1"]["effect"].get<double>(), 6.0, 1e-12);  // 3 * (2 - 0)
  EXPECT_NEAR(f["x2"]["effect"].get<double>(), 4.0, 1e-12);  // 2 * (1 - -1)
  EXPECT_NEAR(f["x2"]["main_effect"][0].get<double>(), 2.0, 1e-12);
  EXPECT_NEAR(f["x1"]["interaction_share"].get<double>(), 0.0, 1e-12);
  EXPECT_TRUE(f["x1"]["noise_std"].is_null());  // no replicates: noise unknown
  EXPECT_FALSE(rep.contains("notes"));
  const std::string table = report_table(rep);
  EXPECT_LT(table.find("x1"), table.find("x2"));  // ranked by effect, largest first
}

TEST(Report, LatinHypercubeGetsRegressionCoefficients) {
  const json spec = linear_campaign(
      {{{"param", "x1"}, {"bounds", {0, 1}}}, {{"param", "x2"}, {"bounds", {0, 1}}},
       {{"param", "x3"}, {"bounds", {0, 1}}}},
      {{"type", "lhs"}, {"n", 200}, {"seed", 4}}, {4.0, 1.0, 0.0});
  const auto plan = load_campaign(spec);
  const json rep = report_from_rows(plan, linear_rows(plan, {4.0, 1.0, 0.0}));
  ASSERT_TRUE(rep.contains("regression")) << rep.dump();
  const json g = rep["regression"]["y"];
  // The fit is exact, so b_i = c_i and SRC_i = c_i s(x_i) / s(y) over this very sample.
  auto sd = [&](auto f) {
    double m = 0, q = 0;
    for (const auto& x : plan.points) m += f(x);
    m /= static_cast<double>(plan.points.size());
    for (const auto& x : plan.points) q += (f(x) - m) * (f(x) - m);
    return std::sqrt(q / static_cast<double>(plan.points.size() - 1));
  };
  const double sy = sd([](const std::vector<double>& x) { return 4 * x[0] + x[1]; });
  const double s1 = sd([](const std::vector<double>& x) { return x[0]; });
  const double s2 = sd([](const std::vector<double>& x) { return x[1]; });
  EXPECT_NEAR(g["x1"]["SRC"].get<double>(), 4 * s1 / sy, 1e-9);
  EXPECT_NEAR(g["x2"]["SRC"].get<double>(), 1 * s2 / sy, 1e-9);
  // Population values for equal ranges, c_i / sqrt(sum c^2) = 4/sqrt(17), 1/sqrt(17); the
  // sample's column correlations (about 1/sqrt(200)) move them by a few hundredths.
  EXPECT_NEAR(g["x1"]["SRC"].get<double>(), 4 / std::sqrt(17.0), 0.08);
  EXPECT_NEAR(g["x2"]["SRC"].get<double>(), 1 / std::sqrt(17.0), 0.08);
  EXPECT_NEAR(g["x3"]["SRC"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(g["x1"]["R2"].get<double>(), 1.0, 1e-12);
  EXPECT_GT(g["x1"]["spearman"].get<double>(), 0.9);
  const std::string table = report_table(rep);
  EXPECT_LT(table.find("x1"), table.find("x2"));
  EXPECT_LT(table.find("x2"), table.find("x3"));
}
