#pragma once
// The campaign designs, declared once. Each entry says what the design's object holds, what its
// factors must give, how many points it makes and how it expands into them, how its report
// section is computed and printed, and which dashboard figures apply. Spec parsing, planning,
// the report and the API's design list all go through this table: adding a design is one file
// (<name>_design.cpp, next to its sampler) and one line in registry.cpp.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "engine/input_error.hpp"
#include "orchestrator/campaign/campaign_spec.hpp"
#include "orchestrator/designs/point_values.hpp"
#include "orchestrator/designs/problem.hpp"

namespace ss::campaign {

struct CampaignPlan;

// One integer field of the design object besides "type" ("n", "r", "levels", "seed").
struct DesignField {
  const char* name;
  const char* label;  // what the dashboard's form calls it, e.g. "r (trajectories)"
  long long min = 0, max = 0;
  std::optional<long long> fallback;  // the default; none: the field is required
  // The value the dashboard's form starts with; none: the default.
  std::optional<long long> suggested = std::nullopt;
  void (*store)(DesignSpec& spec, long long value) = nullptr;
  const char* even_reason = nullptr;  // set: the value must be even, for this reason
};

// A column of the ranked text table: its title and the key of a factor's entry it prints.
struct ReportColumn {
  const char* title;
  const char* key;
};

enum class FactorValues { levels, bounds };  // what each factor of the design must give

struct DesignEntry {
  std::string name;  // the design object's "type"
  FactorValues factor_values = FactorValues::bounds;
  // Varies one factor at a time around the base scene: every factor needs a base value, factors
  // may overlap (`all` and one of its types), and the replicates apply to the reference point.
  bool around_reference = false;
  std::vector<DesignField> fields;  // read in this order
  // Design points before any sample is drawn, so a typo cannot allocate millions of points.
  std::size_t (*rows)(const DesignSpec& design, const doe::Problem& problem) = nullptr;
  // Sets plan.points (and what the analysis needs besides them). May throw
  // std::invalid_argument or std::length_error (the sampler refuses).
  void (*expand)(CampaignPlan& plan) = nullptr;
  std::string report_section;  // the report's key of its analysis; empty: none
  // One metric's entry of that section, {FACTOR: {...}}, or null to leave the metric out
  // (having said why in `notes`).
  json (*analyse)(const CampaignPlan& plan, const PointValues& values, const std::string& metric,
                  std::vector<std::string>& notes) = nullptr;
  std::vector<ReportColumn> columns;  // the text table's; the first ranks the factors
  // The dashboard figures that apply to its campaigns, each drawn from the runs and this
  // design's report section: oat_effects, oat_rank, main_effect_rank, fidelity, scatter,
  // regression, morris, sobol (the kinds PLOT_KINDS of web_static/plots.js draws).
  std::vector<std::string> plots;
};

// Every design, in the order error messages and the API list them.
const std::vector<DesignEntry>& designs();
std::vector<std::string> design_names();
// The entry of a known design; throws std::invalid_argument for another name.
const DesignEntry& design(const std::string& name);

// The design object: "type" one of design_names(), then the type's fields. Throws InputError
// with the field's path.
DesignSpec parse_design_spec(ObjectReader design_object);

// For the dashboard (GET /api/designs): [{"name", "factors": "levels" | "bounds",
// "around_reference", "fields": [{"name", "label", "min", "max", "default" | "required": true,
// "suggested", "even"}], "report_section", "plots"}], in the order of designs(). Each plot
// reads the runs and the report's `report_section`.
json designs_json();

}  // namespace ss::campaign
