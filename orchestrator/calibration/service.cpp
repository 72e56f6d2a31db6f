// The calibration service over the store: submit, run (fit, then store the result), show,
// list, cancel.
#include "orchestrator/calibration/service.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "orchestrator/campaign/campaign_plan.hpp"
#include "engine/util/sha256.hpp"
#include "engine/util/json_number.hpp"

namespace ss::calibration {

namespace {

// The campaign that holds calibration `id`'s runs, created on its first run.
std::int64_t campaign_of(db::Store& store, const db::Calibration& cal,
                         const CalibrationSpec& spec) {
  if (cal.campaign_id) return *cal.campaign_id;
  const json cspec = {{"calibration_id", cal.id}, {"name", spec.name}};
  const std::int64_t campaign_id = store.create_campaign(
      "calibration " + std::to_string(cal.id) + ": " + spec.name, cspec.dump(), {});
  store.set_calibration_campaign(cal.id, campaign_id);
  return campaign_id;
}

// Once every run of the campaign has ended, its status says whether any failed.
void finish_campaign(db::Store& store, std::int64_t campaign_id) {
  const auto c = store.get_campaign(campaign_id);
  if (!c || c->status == db::CampaignStatus::cancelled) return;
  const auto p = store.campaign_progress(campaign_id);
  if (p.finished())
    store.set_campaign_status(campaign_id,
                              p.failed > 0 ? db::CampaignStatus::failed : db::CampaignStatus::done);
}

void record_evaluation(db::Store& store, std::int64_t id, const CalibrationSpec& spec,
                       const Evaluation& e) {
  db::CalibrationEvaluation row;
  row.seq = e.seq;
  row.phase = e.phase;
  row.params_json = params_json(spec, e.params).dump();
  row.outputs_json = outputs_json(spec, e.outputs).dump();
  if (std::isfinite(e.misfit)) row.misfit = e.misfit;
  store.record_calibration_evaluation(id, row);
}

// The fit on runs, its evaluations recorded as they come; the status it ends with.
db::CalibrationStatus fit_and_store(db::Store& store, std::int64_t id, std::int64_t campaign_id,
                                    const CalibrationSpec& spec, ExecutionOptions options,
                                    CalibrationResult* out) {
  RunModel model(store, spec, campaign_id, std::move(options));
  CalibrateOptions co;
  if (spec.method.type == "surrogate" && spec.method.surrogate.campaign_id)
    co.initial_design = campaign_design(store, spec, *spec.method.surrogate.campaign_id);
  co.on_evaluation = [&](const Evaluation& e) { record_evaluation(store, id, spec, e); };
  CalibrationResult result = calibrate(spec, model, co);
  json j = result.to_json(spec);
  j["id"] = id;
  finish_campaign(store, campaign_id);
  const auto now = store.get_calibration(id);
  if (now && now->status == db::CalibrationStatus::cancelled) return now->status;
  store.set_calibration_status(id, db::CalibrationStatus::done, result.stop_reason, j.dump());
  if (out) *out = std::move(result);
  return db::CalibrationStatus::done;
}

}  // namespace

std::vector<std::vector<double>> campaign_design(db::Store& store, const CalibrationSpec& spec,
                                                 std::int64_t campaign_id) {
  const std::string field = "method.surrogate.campaign_id";
  if (!store.get_campaign(campaign_id))
    throw InputError(field, "no campaign with id " + std::to_string(campaign_id));
  std::vector<std::vector<double>> out;
  for (const auto& link : store.campaign_runs(campaign_id)) {
    if (link.replicate_kind != campaign::kPointRun) continue;
    const auto f = json::parse(link.factors_json, nullptr, false);
    std::vector<double> u;
    for (const auto& fp : spec.free) {
      const auto it = f.is_object() ? f.find(fp.name()) : f.end();
      if (it == f.end() || !it->is_number()) break;
      const double v = it->get<double>();
      if (v < fp.lo || v > fp.hi) break;
      u.push_back((v - fp.lo) / (fp.hi - fp.lo));
    }
    if (u.size() == spec.free.size() && std::find(out.begin(), out.end(), u) == out.end())
      out.push_back(std::move(u));
  }
  if (out.empty()) {
    std::string names;
    for (const auto& fp : spec.free) names += (names.empty() ? "" : ", ") + fp.name();
    throw InputError(field, "campaign " + std::to_string(campaign_id) +
                                " has no point that sets every free parameter (" + names +
                                ") within its bounds");
  }
  return out;
}

Submitted submit_calibration(db::Store& store, const CalibrationSpec& spec) {
  if (spec.method.surrogate.campaign_id && spec.method.type == "surrogate")
    campaign_design(store, spec, *spec.method.surrogate.campaign_id);
  for (const auto& c : store.list_calibrations()) {
    if (c.name != spec.name || c.status == db::CalibrationStatus::cancelled) continue;
    const auto stored = json::parse(c.spec_json, nullptr, false);
    if (!stored.is_discarded() && sha256_hex(stored.dump()) == spec.spec_hash)
      return {c.id, true};
  }
  return {store.create_calibration(spec.name, spec.source.dump()), false};
}

db::CalibrationStatus run_calibration(db::Store& store, std::int64_t id,
                                      const CalibrationSpec& spec, ExecutionOptions options,
                                      CalibrationResult* out) {
  auto cal = store.get_calibration(id);
  if (!cal) throw InputError("id", "no calibration with id " + std::to_string(id));
  if (cal->status == db::CalibrationStatus::done || cal->status == db::CalibrationStatus::cancelled)
    return cal->status;
  const std::int64_t campaign_id = campaign_of(store, *cal, spec);
  const auto campaign = store.get_campaign(campaign_id);
  if (campaign->status == db::CampaignStatus::cancelled) {
    store.set_calibration_status(id, db::CalibrationStatus::cancelled,
                                 "its campaign was cancelled");
    return db::CalibrationStatus::cancelled;
  }
  store.set_campaign_status(campaign_id, db::CampaignStatus::running);
  store.set_calibration_status(id, db::CalibrationStatus::running);
  try {
    return fit_and_store(store, id, campaign_id, spec, std::move(options), out);
  } catch (const Interrupted& e) {
    if (e.status() == db::CalibrationStatus::queued) {
      store.set_calibration_status(id, e.status(), e.what());
    } else {
      store.set_calibration_status(id, db::CalibrationStatus::cancelled, e.what());
    }
    return e.status();
  } catch (const std::exception& e) {
    finish_campaign(store, campaign_id);
    store.set_calibration_status(id, db::CalibrationStatus::failed, e.what());
    throw;
  }
}

json calibration_json(db::Store& store, std::int64_t id, bool with_history) {
  const auto c = store.get_calibration(id);
  if (!c) throw InputError("id", "no calibration with id " + std::to_string(id));
  const auto evals = store.calibration_evaluations(id);
  double best = std::numeric_limits<double>::quiet_NaN();
  for (const auto& e : evals)
    if (e.misfit && (!std::isfinite(best) || *e.misfit < best)) best = *e.misfit;
  json j = {{"id", c->id},
            {"name", c->name},
            {"status", std::string(db::to_string(c->status))},
            {"reason", c->reason},
            {"created_at", c->created_at},
            {"updated_at", c->updated_at},
            {"evaluations", evals.size()},
            {"best_misfit", json_number_or_null(best)}};
  j["campaign_id"] = c->campaign_id ? json(*c->campaign_id) : json(nullptr);
  j["result"] = c->result_json ? json::parse(*c->result_json) : json(nullptr);
  if (with_history) {
    j["spec"] = json::parse(c->spec_json);
    json h = json::array();
    for (const auto& e : evals) {
      h.push_back({{"seq", e.seq},
                   {"phase", e.phase},
                   {"params", json::parse(e.params_json)},
                   {"outputs", json::parse(e.outputs_json)},
                   {"misfit", e.misfit ? json(*e.misfit) : json(nullptr)}});
    }
    j["history"] = h;
  }
  return j;
}

json list_calibrations_json(db::Store& store) {
  json all = json::array();
  for (const auto& c : store.list_calibrations()) {
    json j = calibration_json(store, c.id, false);
    j.erase("result");  // a listing stays small; GET one calibration for its result
    all.push_back(j);
  }
  return all;
}

bool cancel_calibration(db::Store& store, std::int64_t id) {
  const auto c = store.get_calibration(id);
  if (!c) throw InputError("id", "no calibration with id " + std::to_string(id));
  if (c->status == db::CalibrationStatus::done || c->status == db::CalibrationStatus::failed ||
      c->status == db::CalibrationStatus::cancelled)
    return false;
  store.set_calibration_status(id, db::CalibrationStatus::cancelled, "cancelled");
  if (c->campaign_id) {
    const auto camp = store.get_campaign(*c->campaign_id);
    if (camp && camp->status != db::CampaignStatus::cancelled) {
      if (camp->status == db::CampaignStatus::done || camp->status == db::CampaignStatus::failed)
        store.set_campaign_status(*c->campaign_id, db::CampaignStatus::running);
      store.cancel_campaign(*c->campaign_id);
    }
  }
  return true;
}

std::optional<std::int64_t> calibration_of_campaign(const db::Campaign& c) {
  const auto spec = json::parse(c.spec_json, nullptr, false);
  if (!spec.is_object()) return std::nullopt;
  const auto it = spec.find("calibration_id");
  if (it == spec.end() || !it->is_number_integer()) return std::nullopt;
  return it->get<std::int64_t>();
}

}  // namespace ss::calibration
