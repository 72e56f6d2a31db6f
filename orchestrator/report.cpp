#include "orchestrator/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "orchestrator/analyze_factorial.hpp"
#include "orchestrator/analyze_morris.hpp"
#include "orchestrator/analyze_regression.hpp"
#include "orchestrator/analyze_oat.hpp"
#include "orchestrator/analyze_sobol.hpp"

namespace ss::campaign {

namespace {

using Values = std::vector<std::vector<double>>;  // per design point, the finite values

double stdev(const std::vector<double>& v) {
  if (v.size() < 2) return 0;
  double m = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json oat_section(const CampaignPlan& plan, const Values& values, const std::string& metric,
                 std::vector<std::string>& notes) {
  const auto& design = *plan.oat;
  if (values[0].empty()) {
    notes.push_back(metric + ": the reference point has no value; oat skipped");
    return nullptr;
  }
  // Levels whose runs gave no value drop out; the rest are still compared with the reference.
  doe::OatDesign reduced;
  Values y;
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
  const double noise = stdev(values[0]);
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

// Pooled standard deviation of groups of repeated values: sqrt(sum (n_g - 1) s_g^2 /
// sum (n_g - 1)) over the groups with at least 2 values. {std, runs, groups}; runs = 0 if none.
struct Pooled {
  double std = 0;
  std::size_t runs = 0, groups = 0;
};
Pooled pooled(const std::vector<std::vector<double>>& groups) {
  Pooled p;
  double ss = 0;
  std::size_t dof = 0;
  for (const auto& g : groups) {
    if (g.size() < 2) continue;
    const double s = stdev(g);
    ss += static_cast<double>(g.size() - 1) * s * s;
    dof += g.size() - 1;
    p.runs += g.size();
    ++p.groups;
  }
  if (dof) p.std = std::sqrt(ss / static_cast<double>(dof));
  return p;
}

json pooled_json(const Pooled& p) {
  return {{"std", p.runs ? json(p.std) : json(nullptr)}, {"runs", p.runs}, {"points", p.groups}};
}

// The numerical noise of one metric by replicate kind: at each replicated point, its own run
// with its same-initial-state replicates (the spread from the integration alone), and its own
// run with its new-generation replicates (plus the spread of the random packing).
json noise_section(const std::vector<db::MetricRow>& rows, const std::string& metric,
                   std::size_t n_points) {
  std::vector<std::vector<double>> same(n_points), fresh(n_points), all(n_points);
  bool any_replicate = false;
  for (const auto& row : rows) {
    if (row.key != metric || !std::isfinite(row.value)) continue;
    if (row.point_index < 0 || static_cast<std::size_t>(row.point_index) >= n_points) continue;
    const auto k = static_cast<std::size_t>(row.point_index);
    all[k].push_back(row.value);
    if (row.replicate_kind == kSameState) {
      same[k].push_back(row.value), any_replicate = true;
    } else if (row.replicate_kind == kNewGeneration) {
      fresh[k].push_back(row.value), any_replicate = true;
    } else {
      same[k].push_back(row.value), fresh[k].push_back(row.value);
    }
  }
  if (!any_replicate) return nullptr;
  const Pooled s = pooled(same), f = pooled(fresh), a = pooled(all);
  json out = {{"same_initial_state", pooled_json(s)},
              {"new_generation", pooled_json(f)},
              {"all", pooled_json(a)}};
  out["generation_to_state_ratio"] =
      s.runs && f.runs && s.std > 0 ? json(f.std / s.std) : json(nullptr);
  return out;
}

// One value per point, the mean of its replicates; empty if a point has none.
std::vector<double> point_means(const Values& values) {
  std::vector<double> y;
  for (const auto& v : values) {
    if (v.empty()) return {};
    double m = 0;
    for (double x : v) m += x;
    y.push_back(m / static_cast<double>(v.size()));
  }
  return y;
}

std::string fmt(const json& v, int width) {
  char buf[64];
  if (v.is_number()) {
    std::snprintf(buf, sizeof buf, "%*.4g", width, v.get<double>());
  } else if (v.is_string()) {
    std::snprintf(buf, sizeof buf, "%*s", width, v.get<std::string>().c_str());
  } else if (v.is_boolean()) {
    std::snprintf(buf, sizeof buf, "%*s", width, v.get<bool>() ? "yes" : "no");
  } else {
    std::snprintf(buf, sizeof buf, "%*s", width, "-");
  }
  return buf;
}

}  // namespace

json report_from_rows(const CampaignPlan& plan, const std::vector<db::MetricRow>& rows) {
  const std::size_t n_points = plan.points.size();
  std::map<std::string, Values> by_metric;
  for (const auto& row : rows) {
    if (row.point_index < 0 || static_cast<std::size_t>(row.point_index) >= n_points) continue;
    auto& values = by_metric[row.key];
    values.resize(n_points);
    if (std::isfinite(row.value))
      values[static_cast<std::size_t>(row.point_index)].push_back(row.value);
  }
  std::vector<std::string> notes;
  std::vector<std::string> metrics = plan.spec.metrics;
  if (metrics.empty()) {
    for (const auto& [key, v] : by_metric) metrics.push_back(key);
  }

  const std::string& type = plan.spec.design.type;
  const std::string section = plan.oat      ? "oat"
                              : plan.morris ? "morris"
                              : plan.sobol  ? "sobol"
                              : type == "full_factorial" ? "factorial"
                              : type == "lhs"            ? "regression"
                                                         : "";
  json out = json::object();
  if (section.empty()) {
    notes.push_back("the " + plan.spec.design.type +
                    " design has no sensitivity analysis; its values are in the store");
  } else {
    out[section] = json::object();
  }
  for (const auto& metric : metrics) {
    if (section.empty()) break;
    const auto it = by_metric.find(metric);
    if (it == by_metric.end()) {
      notes.push_back(metric + ": no run reported this metric");
      continue;
    }
    const Values& values = it->second;
    if (const json noise = noise_section(rows, metric, n_points); !noise.is_null())
      out["noise"][metric] = noise;
    if (plan.oat) {
      const json s = oat_section(plan, values, metric, notes);
      if (!s.is_null()) out["oat"][metric] = s;
      continue;
    }
    const auto y = point_means(values);
    if (y.empty()) {
      notes.push_back(metric + ": some design points have no value; " + section + " skipped");
      continue;
    }
    json m = json::object();
    if (section == "factorial") {
      const Pooled noise = pooled(values);
      const auto r = sa::analyze_factorial(plan.problem, plan.points, y, noise.std);
      for (const auto& f : r.factors)
        m[f.name] = {{"levels", f.levels},
                     {"mean", f.mean},
                     {"main_effect", f.main_effect},
                     {"effect", f.effect},
                     {"noise_std", noise.runs ? json(f.effect_noise_std) : json(nullptr)},
                     {"within_noise", noise.runs ? json(f.within_noise) : json(nullptr)},
                     {"interaction_share", r.interaction_share}};
    } else if (section == "regression") {
      try {
        const auto r = sa::analyze_regression(plan.problem, plan.points, y);
        for (std::size_t i = 0; i < r.names.size(); ++i)
          m[r.names[i]] = {{"SRC", r.src[i]},
                           {"abs_SRC", std::abs(r.src[i])},
                           {"spearman", r.spearman[i]},
                           {"R2", r.r2}};
      } catch (const std::invalid_argument& e) {
        notes.push_back(metric + ": " + e.what());
        continue;
      }
    } else if (plan.morris) {
      const auto r = sa::analyze_morris(plan.problem, *plan.morris, y, plan.spec.design.seed);
      for (std::size_t i = 0; i < r.names.size(); ++i)
        m[r.names[i]] = {{"mu", number_or_null(r.mu[i])},
                         {"mu_star", number_or_null(r.mu_star[i])},
                         {"mu_star_conf", number_or_null(r.mu_star_conf[i])},
                         {"sigma", number_or_null(r.sigma[i])}};
    } else {
      const auto r = sa::analyze_sobol(plan.problem, *plan.sobol, y, plan.spec.design.seed);
      for (std::size_t i = 0; i < r.names.size(); ++i)
        m[r.names[i]] = {{"S1", number_or_null(r.S1[i])},
                         {"S1_conf", number_or_null(r.S1_conf[i])},
                         {"ST", number_or_null(r.ST[i])},
                         {"ST_conf", number_or_null(r.ST_conf[i])}};
    }
    out[section][metric] = m;
  }
  if (!notes.empty()) out["notes"] = notes;
  return out;
}

json campaign_report(db::Store& store, std::int64_t campaign_id) {
  const auto campaign = store.get_campaign(campaign_id);
  if (!campaign) throw InputError("id", "no campaign with id " + std::to_string(campaign_id));
  const CampaignPlan plan = load_campaign(json::parse(campaign->spec_json));
  return report_from_rows(plan, store.campaign_metrics(campaign_id));
}

std::string report_table(const json& report) {
  struct Column {
    const char* title;
    const char* key;
  };
  const std::vector<std::pair<std::string, std::vector<Column>>> sections = {
      {"oat", {{"effect", "effect"}, {"noise_std", "noise_std"}, {"in noise", "within_noise"}}},
      {"morris",
       {{"mu_star", "mu_star"}, {"conf", "mu_star_conf"}, {"mu", "mu"}, {"sigma", "sigma"}}},
      {"sobol", {{"ST", "ST"}, {"ST_conf", "ST_conf"}, {"S1", "S1"}, {"S1_conf", "S1_conf"}}},
      {"factorial",
       {{"effect", "effect"}, {"noise_std", "noise_std"}, {"in noise", "within_noise"}}},
      {"regression", {{"|SRC|", "abs_SRC"}, {"SRC", "SRC"}, {"spearman", "spearman"}, {"R2", "R2"}}}};
  std::ostringstream out;
  for (const auto& [name, columns] : sections) {
    if (!report.contains(name)) continue;
    for (const auto& [metric, factors] : report[name].items()) {
      out << name << ": " << metric << "\n";
      std::vector<std::pair<double, std::string>> ranked;
      for (const auto& [factor, v] : factors.items()) {
        const json& key = v[columns[0].key];
        ranked.emplace_back(key.is_number() ? key.get<double>() : -INFINITY, factor);
      }
      std::sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
        return a.first != b.first ? a.first > b.first : a.second < b.second;
      });
      std::size_t width = 6;
      for (const auto& r : ranked) width = std::max(width, r.second.size());
      out << "  rank  " << std::string(width - 6, ' ') << "factor";
      for (const auto& c : columns) out << fmt(json(c.title), 11);
      out << "\n";
      int rank = 1;
      for (const auto& [value, factor] : ranked) {
        char head[32];
        std::snprintf(head, sizeof head, "  %4d  ", rank++);
        out << head << std::string(width - factor.size(), ' ') << factor;
        for (const auto& c : columns) out << fmt(factors[factor][c.key], 11);
        out << "\n";
      }
      out << "\n";
    }
  }
  if (report.contains("notes")) {
    for (const auto& n : report["notes"]) out << "note: " << n.get<std::string>() << "\n";
  }
  return out.str();
}

}  // namespace ss::campaign
