// The table of designs, and what reads it generically: the design object's parser, the
// lookups and the dashboard's description.
#include "orchestrator/designs/registry.hpp"

#include <stdexcept>

#include "orchestrator/designs/design_entries.hpp"

namespace ss::campaign {

const std::vector<DesignEntry>& designs() {
  static const std::vector<DesignEntry> table = {
      oat_design(), full_factorial_design(), lhs_design(), sobol_design(), morris_design(),
  };
  return table;
}

std::vector<std::string> design_names() {
  std::vector<std::string> names;
  for (const auto& d : designs()) names.push_back(d.name);
  return names;
}

const DesignEntry& design(const std::string& name) {
  for (const auto& d : designs())
    if (d.name == name) return d;
  throw std::invalid_argument("unknown design type '" + name + "'");
}

DesignSpec parse_design_spec(ObjectReader d) {
  DesignSpec s;
  s.type = d.string("type", design_names());
  for (const auto& f : design(s.type).fields) {
    const long long v = f.fallback ? d.integer_or(f.name, *f.fallback, f.min, f.max)
                                   : d.integer(f.name, f.min, f.max);
    if (f.even_reason && v % 2 != 0)
      throw InputError(d.path_of(f.name), std::string("must be even (") + f.even_reason + ")");
    f.store(s, v);
  }
  d.finish();
  return s;
}

std::vector<double> means_or_note(const PointValues& values, const std::string& metric,
                                  const std::string& section, std::vector<std::string>& notes) {
  auto y = point_means(values);
  if (y.empty())
    notes.push_back(metric + ": some design points have no value; " + section + " skipped");
  return y;
}

json designs_json() {
  json all = json::array();
  for (const auto& d : designs()) {
    json fields = json::array();
    for (const auto& f : d.fields) {
      json fj = {{"name", f.name}, {"label", f.label}, {"min", f.min}, {"max", f.max}};
      if (f.fallback) {
        fj["default"] = *f.fallback;
      } else {
        fj["required"] = true;
      }
      if (f.suggested) fj["suggested"] = *f.suggested;
      if (f.even_reason) fj["even"] = true;
      fields.push_back(std::move(fj));
    }
    all.push_back({{"name", d.name},
                   {"factors", d.factor_values == FactorValues::levels ? "levels" : "bounds"},
                   {"around_reference", d.around_reference},
                   {"fields", fields},
                   {"report_section", d.report_section},
                   {"plots", d.plots}});
  }
  return all;
}

}  // namespace ss::campaign
