// The sensitivity report: a campaign's metric rows grouped by design point, its design's
// section per metric (designs/registry.hpp), the replicate noise, and the ranked text tables.
#include "orchestrator/campaign/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "orchestrator/designs/registry.hpp"

namespace ss::campaign {

namespace {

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
  std::map<std::string, PointValues> by_metric;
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

  const DesignEntry& design_entry = design(plan.spec.design.type);
  const std::string& section = design_entry.report_section;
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
    if (const json noise = noise_section(rows, metric, n_points); !noise.is_null())
      out["noise"][metric] = noise;
    const json m = design_entry.analyse(plan, it->second, metric, notes);
    if (!m.is_null()) out[section][metric] = m;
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
  std::ostringstream out;
  for (const auto& d : designs()) {
    const std::string& name = d.report_section;
    const auto& columns = d.columns;
    if (name.empty() || !report.contains(name)) continue;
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
