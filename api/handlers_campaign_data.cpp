// Handlers of what campaigns produced: a campaign's runs (with series on request), its
// sensitivity report and results CSV, and one run with its scene, metrics and series.
#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include "api/handlers.hpp"
#include "api/request_checks.hpp"
#include "orchestrator/calibration/service.hpp"
#include "orchestrator/campaign/report.hpp"
#include "engine/util/json_number.hpp"

namespace ss::api {

namespace {

constexpr std::size_t kMaxSeriesKeys = 16;

using PointKey = std::tuple<std::int64_t, std::string, std::int64_t>;

// The factor names of a campaign's points: its spec's, or for a calibration's campaign (which
// has no factor list) the free parameters its points name.
std::vector<std::string> point_factors(Services& s, const db::Campaign& c) {
  if (!calibration::calibration_of_campaign(c))
    return summarise_spec(json::parse(c.spec_json, nullptr, false)).factors;
  std::set<std::string> names;
  for (const auto& link : s.store.campaign_runs(c.id)) {
    const auto f = json::parse(link.factors_json, nullptr, false);
    if (f.is_object())
      for (auto it = f.begin(); it != f.end(); ++it) names.insert(it.key());
  }
  return {names.begin(), names.end()};
}

// {"campaign_id", "factors", "metric_keys", "runs"}: every point run with its numeric metrics.
json runs_json(Services& s, const db::Campaign& c) {
  const std::int64_t id = c.id;
  const auto factors = point_factors(s, c);
  std::map<PointKey, json> metrics;
  std::set<std::string> keys;
  for (const auto& row : s.store.campaign_metrics(id)) {
    json& m = metrics[{row.point_index, row.replicate_kind, row.replicate_index}];
    if (m.is_null()) m = json::object();
    m[row.key] = json_number_or_null(row.value);
    keys.insert(row.key);
  }
  json runs = json::array();
  for (const auto& link : s.store.campaign_runs(id)) {
    json r = {{"point_index", link.point_index},
              {"replicate_kind", link.replicate_kind},
              {"replicate_index", link.replicate_index},
              {"run_hash", link.run_hash},
              {"status", std::string(db::to_string(link.status))},
              {"attempts", link.attempts}};
    r["factors"] = json::parse(link.factors_json, nullptr, false);
    const auto it = metrics.find({link.point_index, link.replicate_kind, link.replicate_index});
    r["metrics"] = it == metrics.end() ? json::object() : it->second;
    if (link.status == db::RunState::failed || link.status == db::RunState::unstable ||
        link.status == db::RunState::cancelled) {
      const auto rec = s.store.get_run(link.run_hash);
      r["reason"] = rec ? rec->run.reason : "";
    }
    runs.push_back(std::move(r));
  }
  return {{"campaign_id", id},
          {"factors", factors},
          {"metric_keys", std::vector<std::string>(keys.begin(), keys.end())},
          {"runs", runs}};
}

// The keys of ?series=K1,K2: metric keys ([A-Za-z0-9_.], at most 64 characters), at most 16.
std::vector<std::string> series_keys(const std::string& list) {
  std::vector<std::string> keys;
  std::string k;
  std::stringstream in(list);
  const auto add = [&](const std::string& key) {
    const bool ok =
        !key.empty() && key.size() <= 64 && std::all_of(key.begin(), key.end(), [](char c) {
          return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.';
        });
    if (!ok)
      fail(400, "invalid_parameter",
           "series must be a comma-separated list of metric keys ([A-Za-z0-9_.], at most 64 "
           "characters each), got " +
               quote_for_message(list),
           "series");
    keys.push_back(key);
  };
  while (std::getline(in, k, ',')) add(k);
  if (!list.empty() && list.back() == ',') add("");
  if (keys.size() > kMaxSeriesKeys)
    fail(400, "invalid_parameter",
         "series takes at most " + std::to_string(kMaxSeriesKeys) + " keys", "series");
  return keys;
}

// Each finished run's asked-for series (parsed), read once per run hash.
void attach_series(Services& s, json& runs, const std::vector<std::string>& keys) {
  std::map<std::string, json> picked_by_hash;
  for (auto& run : runs) {
    if (run["status"] != "done" && run["status"] != "unstable") continue;
    const std::string hash = run["run_hash"];
    auto [it, fresh] = picked_by_hash.try_emplace(hash, json::object());
    if (fresh) {
      if (const auto rec = s.store.get_run(hash)) {
        for (const auto& k : keys) {
          const auto found = rec->series.find(k);
          if (found != rec->series.end())
            it->second[k] = json::parse(found->second, nullptr, false);
        }
      }
    }
    run["series"] = it->second;
  }
}

// RFC 4180 field: quoted when it holds a comma, a quote, CR or LF (quotes doubled).
std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string csv_value(const json& v) {
  if (v.is_number()) {
    const double x = v.get<double>();
    return std::isfinite(x) ? json(x).dump() : "";  // shortest text that reads back the same
  }
  if (v.is_string()) return csv_field(v.get<std::string>());
  if (v.is_null()) return "";
  return csv_field(json_text(v));
}

}  // namespace

Reply campaign_runs(Services& s, const Call& call) {
  json body = runs_json(s, require_campaign(s, call.id));
  const auto series = call.request.query.find("series");
  if (series != call.request.query.end())
    attach_series(s, body["runs"], series_keys(series->second));
  return {.body = std::move(body)};
}

Reply campaign_sensitivity(Services& s, const Call& call) {
  const auto c = require_campaign(s, call.id);
  if (const auto cal = calibration::calibration_of_campaign(c)) {
    // Its points are where the optimiser went, not a design: no sensitivity analysis.
    const std::string where = "/api/calibrations/" + std::to_string(*cal);
    return {.body = {{"notes",
                      {"campaign " + std::to_string(call.id) + " holds the runs of calibration " +
                       std::to_string(*cal) + ": its result is at " + where}}}};
  }
  return {.body = campaign::campaign_report(s.store, call.id)};
}

Reply campaign_results_csv(Services& s, const Call& call) {
  const json runs = runs_json(s, require_campaign(s, call.id));
  const std::vector<std::string> factors = runs["factors"];
  const std::vector<std::string> metric_keys = runs["metric_keys"];
  std::ostringstream out;
  std::vector<std::string> header = {"point_index", "replicate_kind", "replicate_index", "run_hash",
                                     "status"};
  header.insert(header.end(), factors.begin(), factors.end());
  header.insert(header.end(), metric_keys.begin(), metric_keys.end());
  for (std::size_t i = 0; i < header.size(); ++i) out << (i ? "," : "") << csv_field(header[i]);
  out << "\r\n";
  for (const auto& r : runs["runs"]) {
    out << r["point_index"].get<std::int64_t>() << "," << csv_field(r["replicate_kind"]) << ","
        << r["replicate_index"].get<std::int64_t>() << "," << csv_field(r["run_hash"]) << ","
        << csv_field(r["status"]);
    for (const auto& f : factors) {
      out << ",";
      if (r["factors"].is_object() && r["factors"].contains(f)) out << csv_value(r["factors"][f]);
    }
    for (const auto& k : metric_keys) {
      out << ",";
      if (r["metrics"].contains(k)) out << csv_value(r["metrics"][k]);
    }
    out << "\r\n";
  }
  return {.headers = {{"Content-Disposition", "attachment; filename=\"campaign-" +
                                                  std::to_string(call.id) + "-results.csv\""}},
          .media_type = "text/csv; charset=utf-8; header=present",
          .text = out.str()};
}

Reply get_run(Services& s, const Call& call) {
  const auto rec = s.store.get_run(call.hash);
  if (!rec) fail(404, "not_found", "no run with hash " + call.hash, "hash");
  const auto& run = rec->run;
  json j = {{"hash", run.hash},
            {"status", std::string(db::to_string(run.status))},
            {"attempts", run.attempts},
            {"seed", run.seed},
            {"reason", run.reason}};
  j["started_at"] = run.started_at ? json(*run.started_at) : json(nullptr);
  j["ended_at"] = run.ended_at ? json(*run.ended_at) : json(nullptr);
  j["wall_time_s"] = run.wall_time_s ? json(*run.wall_time_s) : json(nullptr);
  j["scene"] = json::parse(run.scene_json, nullptr, false);
  json metrics = json::object();
  for (const auto& [k, v] : rec->metrics) metrics[k] = json_number_or_null(v);
  json series = json::object();
  for (const auto& [k, text] : rec->series) series[k] = json::parse(text, nullptr, false);
  j["metrics"] = metrics;
  j["series"] = series;
  return {.body = std::move(j)};
}

}  // namespace ss::api
