// The design registry: the table every design-dependent step reads. For each design, the
// campaign file's promises hold (the design names and their order, each field's range and
// default), the point count known before sampling equals the expansion, and the report section
// holds every column the text table prints.
#include <gtest/gtest.h>

#include <set>

#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/registry.hpp"
#include "orchestrator/campaign/report.hpp"

using namespace ss;
using namespace ss::campaign;

namespace {

// A file for `design` on the function preset's y = x1 + 2 x2 (two factors, levels and bounds).
json campaign_for(const DesignEntry& d) {
  json j;
  j["name"] = "registry-" + d.name;
  j["base"] = {{"preset", "function"},
               {"overrides",
                {{"name", "linear"},
                 {"coefficients", {1.0, 2.0}},
                 {"noise_std", 0.0},
                 {"a", nullptr},
                 {"b", nullptr},
                 {"x1", 0.0},
                 {"x2", 0.0},
                 {"x3", nullptr}}}};
  j["factors"] = json::array();
  for (const char* x : {"x1", "x2"}) {
    json f = {{"param", x}};
    if (d.factor_values == FactorValues::levels) {
      f["levels"] = {-1.0, 0.0, 1.0};
    } else {
      f["bounds"] = {-1.0, 1.0};
    }
    j["factors"].push_back(f);
  }
  j["design"] = {{"type", d.name}};
  for (const auto& field : d.fields)
    if (!field.fallback) j["design"][field.name] = 8;
  return j;
}

std::vector<db::MetricRow> linear_rows(const CampaignPlan& plan) {
  std::vector<db::MetricRow> rows;
  for (const auto& r : plan.runs) {
    const auto& x = plan.points[static_cast<std::size_t>(r.point_index)];
    db::MetricRow m;
    m.point_index = r.point_index;
    m.replicate_kind = r.replicate_kind;
    m.replicate_index = r.replicate_index;
    m.run_hash = r.hash;
    m.key = "y";
    m.value = x[0] + 2 * x[1];
    rows.push_back(m);
  }
  return rows;
}

}  // namespace

TEST(DesignRegistry, NamesTheFiveDesignsInTheFilesOrder) {
  EXPECT_EQ(design_names(),
            (std::vector<std::string>{"oat", "full_factorial", "lhs", "sobol", "morris"}));
  EXPECT_THROW(design("taguchi"), std::invalid_argument);
  EXPECT_TRUE(design("oat").around_reference);
  EXPECT_EQ(design("full_factorial").factor_values, FactorValues::levels);
  EXPECT_EQ(design("sobol").factor_values, FactorValues::bounds);
}

TEST(DesignRegistry, UnknownTypeIsRefusedWithTheChoices) {
  const json bad = {{"type", "taguchi"}};
  try {
    parse_design_spec(ObjectReader(bad, "design"));
    FAIL() << "accepted an unknown design";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "design.type");
    for (const auto& name : design_names())
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

TEST(DesignRegistry, FieldsAreReadWithTheirRangesAndDefaults) {
  const auto m = parse_design_spec(ObjectReader(json{{"type", "morris"}, {"r", 5}}, "design"));
  EXPECT_EQ(m.r, 5u);
  EXPECT_EQ(m.levels, 4u);  // the documented default
  EXPECT_EQ(m.seed, 0u);
  const auto odd = json{{"type", "morris"}, {"r", 5}, {"levels", 5}};
  EXPECT_THROW(parse_design_spec(ObjectReader(odd, "design")), InputError);
  const auto zero = json{{"type", "lhs"}, {"n", 0}};
  EXPECT_THROW(parse_design_spec(ObjectReader(zero, "design")), InputError);
  const auto extra = json{{"type", "oat"}, {"n", 4}};  // oat takes no n
  EXPECT_THROW(parse_design_spec(ObjectReader(extra, "design")), InputError);
}

TEST(DesignRegistry, DashboardHintsDescribeEveryDesign) {
  const json all = designs_json();
  ASSERT_EQ(all.size(), designs().size());
  std::set<std::string> sections;
  for (const auto& d : all) {
    EXPECT_FALSE(d["plots"].empty()) << d["name"];
    EXPECT_TRUE(sections.insert(d["report_section"].get<std::string>()).second) << d["name"];
  }
  EXPECT_EQ(all[0]["factors"], "levels");
  EXPECT_EQ(all[4]["name"], "morris");
  const json& levels = all[4]["fields"][1];
  EXPECT_EQ(levels["name"], "levels");
  EXPECT_EQ(levels["default"], 4);
  EXPECT_EQ(levels["even"], true);
  EXPECT_EQ(all[2]["fields"][0]["required"], true);  // lhs needs n
}

TEST(DesignRegistry, EveryDesignPlansAndReportsWhatItsTablePrints) {
  for (const auto& d : designs()) {
    SCOPED_TRACE(d.name);
    const auto plan = load_campaign(campaign_for(d));
    // The count known before sampling (the max_runs guard) is the expansion's.
    EXPECT_EQ(d.rows(plan.spec.design, plan.problem), plan.points.size());
    const json report = report_from_rows(plan, linear_rows(plan));
    ASSERT_TRUE(report.contains(d.report_section)) << report.dump();
    const json& by_factor = report[d.report_section]["y"];
    ASSERT_EQ(by_factor.size(), 2u) << report.dump();
    for (const auto& [factor, entry] : by_factor.items())
      for (const auto& c : d.columns) EXPECT_TRUE(entry.contains(c.key)) << factor << " " << c.key;
    EXPECT_NE(report_table(report).find(d.report_section + ": y"), std::string::npos);
  }
}
