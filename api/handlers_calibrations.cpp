// Handlers of the calibrations: list, submit, one calibration with what the dashboard draws
// (free parameters, targets, result, history), cancel.
#include "api/handlers.hpp"
#include "api/request_checks.hpp"
#include "orchestrator/calibration/service.hpp"
#include "orchestrator/calibration/calibration_spec.hpp"

namespace ss::api {

namespace {

bool is_active(Services& s, std::int64_t id) {
  return s.runner.active_calibration && s.runner.active_calibration() == id;
}

// The free parameters with their bounds and the targets, named as in the result (parsed again
// from the stored file: the names are the parser's).
void add_free_and_targets(json& j) {
  json free = json::array(), targets = json::array();
  try {
    const auto spec = calibration::parse_calibration_spec(j["spec"]);
    for (const auto& f : spec.free) {
      free.push_back({{"name", f.name()},
                      {"param", f.factor.param},
                      {"contact", f.factor.contact},
                      {"bounds", {f.lo, f.hi}},
                      {"start", f.start ? json(*f.start) : json(nullptr)}});
    }
    for (const auto& t : spec.targets) {
      json tj = {{"name", t.name}, {"metric", t.metric}, {"value", t.value}};
      tj[t.has_sigma ? "sigma" : "weight"] = t.has_sigma ? t.scale : 1 / (t.scale * t.scale);
      targets.push_back(tj);
    }
  } catch (const InputError&) {
    // A stored file this build reads differently: the rest of the answer still stands.
  }
  j["free"] = free;
  j["targets"] = targets;
}

// A calibration as `calibrate show --json` lists it, with `active`; with `detail`, also what
// the dashboard draws against.
json calibration_summary(Services& s, std::int64_t id, bool detail) {
  json j = calibration::calibration_json(s.store, id, detail);
  j["active"] = is_active(s, id);
  if (!detail) {
    j.erase("result");
    return j;
  }
  add_free_and_targets(j);
  // The CLI's --json keys at the top (null until the fit is done); the full result under
  // "result", whose history is the top-level "history" (which also grows during the fit).
  json& r = j["result"];
  for (const char* k : {"best", "residuals", "uncertainty", "identifiable"})
    j[k] = r.is_object() && r.contains(k) ? r[k] : json(nullptr);
  if (r.is_object()) r.erase("history");
  return j;
}

void wake(Services& s) {
  if (s.runner.wake_calibrations) s.runner.wake_calibrations();
}

}  // namespace

Reply list_calibrations(Services& s, const Call&) {
  json out = calibration::list_calibrations_json(s.store);
  const std::int64_t active = s.runner.active_calibration ? s.runner.active_calibration() : 0;
  for (auto& c : out) c["active"] = active != 0 && c["id"].get<std::int64_t>() == active;
  return {.body = std::move(out)};
}

Reply get_calibration(Services& s, const Call& call) {
  if (!s.store.get_calibration(call.id))
    fail(404, "not_found", "no calibration with id " + std::to_string(call.id), "id");
  return {.body = calibration_summary(s, call.id, true)};
}

Reply create_calibration(Services& s, const Call& call) {
  if (!call.body.is_object())
    fail(422, "invalid_calibration", "the body must be a JSON object (a calibration file)");
  calibration::CalibrationSpec spec;
  calibration::Submitted sub;
  try {
    spec = calibration::parse_calibration_spec(call.body);
    // Checks what needs the store (a surrogate's campaign_id) before storing anything.
    sub = calibration::submit_calibration(s.store, spec);
  } catch (const InputError& e) {
    fail(422, "invalid_calibration", e.what(), e.field());
  }
  if (sub.resumed) {
    // The same file again: that calibration. One that failed is tried again (as the CLI does).
    const auto c = s.store.get_calibration(sub.id);
    if (c && c->status == db::CalibrationStatus::failed) {
      s.store.set_calibration_status(sub.id, db::CalibrationStatus::queued,
                                     "submitted again after: " + c->reason);
      wake(s);
    }
  } else {
    s.store.add_event("calibration_created",
                      "calibration " + std::to_string(sub.id) + " \"" + spec.name + "\" (API)");
    wake(s);
  }
  json j = calibration_summary(s, sub.id, false);
  j["created"] = !sub.resumed;
  return {.status = sub.resumed ? 200 : 201,
          .body = std::move(j),
          .headers = {{"Location", "/api/calibrations/" + std::to_string(sub.id)}}};
}

Reply cancel_calibration(Services& s, const Call& call) {
  const auto c = s.store.get_calibration(call.id);
  if (!c) fail(404, "not_found", "no calibration with id " + std::to_string(call.id), "id");
  if (!calibration::cancel_calibration(s.store, call.id))
    fail(409, "conflict",
         "calibration " + std::to_string(call.id) + " is already " +
             std::string(db::to_string(c->status)));
  s.store.add_event("calibration_cancelled", "calibration " + std::to_string(call.id) + " (API)",
                    c->campaign_id);
  wake(s);
  return {.body = calibration_summary(s, call.id, false)};
}

}  // namespace ss::api
