// Handlers of the campaigns themselves: list, submit, one campaign's state, cancel.
#include <cmath>
#include <optional>

#include "api/handlers.hpp"
#include "api/request_checks.hpp"
#include "orchestrator/calibration/service.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"

namespace ss::api {

namespace {


// A campaign's state as `campaign status --json`, with what the dashboard lists it by.
json campaign_json(Services& s, const db::Campaign& c) {
  const auto state = campaign::campaign_state(s.store, c.id);
  json j = state.to_json();
  const auto summary = summarise_spec(json::parse(c.spec_json, nullptr, false));
  j["design"] = summary.design;
  j["factors"] = summary.factors;
  j["base_preset"] = summary.base_preset;
  j["created_at"] = c.created_at;
  j["updated_at"] = c.updated_at;
  j["mean_run_wall_s"] = state.mean_run_wall_s;
  j["active"] = s.runner.active_campaign && s.runner.active_campaign() == c.id;
  // A calibration's runs: the calibration runner grows and runs this campaign.
  const auto calibration = calibration::calibration_of_campaign(c);
  j["calibration_id"] = calibration ? json(*calibration) : json(nullptr);
  return j;
}

// The answer to a submission: the campaign, where it lives, and whether it is new.
Reply submitted(Services& s, std::int64_t id, bool created) {
  json j = campaign_json(s, *s.store.get_campaign(id));
  j["created"] = created;
  return {.status = created ? 201 : 200,
          .body = std::move(j),
          .headers = {{"Location", "/api/campaigns/" + std::to_string(id)}}};
}

}  // namespace


SpecSummary summarise_spec(const json& spec) {
  SpecSummary s;
  if (!spec.is_object()) return s;
  if (auto d = spec.find("design"); d != spec.end() && d->is_object())
    s.design = d->value("type", "");
  if (auto f = spec.find("factors"); f != spec.end() && f->is_array()) {
    for (const auto& factor : *f) {
      if (!factor.is_object()) continue;
      const std::string param = factor.value("param", "");
      const std::string contact = factor.value("contact", "");
      s.factors.push_back(contact.empty() ? param : param + "@" + contact);
    }
  }
  if (auto m = spec.find("metrics"); m != spec.end() && m->is_array())
    for (const auto& k : *m)
      if (k.is_string()) s.metrics.push_back(k.get<std::string>());
  if (auto b = spec.find("base"); b != spec.end() && b->is_object())
    s.base_preset = b->value("preset", "");
  return s;
}

db::Campaign require_campaign(Services& s, std::int64_t id) {
  auto c = s.store.get_campaign(id);
  if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
  return std::move(*c);
}

Reply list_campaigns(Services& s, const Call&) {
  json out = json::array();
  for (const auto& c : s.store.list_campaigns()) out.push_back(campaign_json(s, c));
  return {.body = std::move(out)};
}

Reply get_campaign(Services& s, const Call& call) {
  const auto c = require_campaign(s, call.id);
  json j = campaign_json(s, c);
  j["spec"] = json::parse(c.spec_json, nullptr, false);
  j["metrics"] = summarise_spec(j["spec"]).metrics;
  json events = json::array();
  const auto all = s.store.list_events(call.id, 0, 100000);
  const std::size_t from = all.size() > 20 ? all.size() - 20 : 0;
  for (std::size_t i = from; i < all.size(); ++i) {
    events.push_back({{"ts", all[i].ts},
                      {"kind", all[i].kind},
                      {"message", all[i].message},
                      {"run_hash", all[i].run_hash ? json(*all[i].run_hash) : json(nullptr)}});
  }
  j["events"] = events;
  return {.body = std::move(j)};
}

Reply create_campaign(Services& s, const Call& call) {
  if (!call.body.is_object())
    fail(422, "invalid_campaign", "the body must be a JSON object (a campaign file)");
  campaign::CampaignPlan plan;
  try {
    plan = campaign::load_campaign(call.body);
  } catch (const InputError& e) {
    fail(422, "invalid_campaign", e.what(), e.field());
  }
  // The same file again: the campaign it made, not a second one (runs are shared anyway).
  if (const auto existing = campaign::find_live_campaign(s.store, plan.spec))
    return submitted(s, *existing, false);
  std::int64_t id = 0;
  try {
    id = s.store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  } catch (const db::DbError& e) {
    if (e.is_busy() || e.is_full()) throw;
    fail(409, "conflict", std::string("the store refused the campaign: ") + e.what());
  }
  s.store.add_event("campaign_created", std::to_string(plan.runs.size()) + " runs (API)", id);
  if (s.runner.wake) s.runner.wake();
  return submitted(s, id, true);
}

Reply cancel_campaign(Services& s, const Call& call) {
  const auto c = require_campaign(s, call.id);
  if (c.status == db::CampaignStatus::done || c.status == db::CampaignStatus::failed ||
      c.status == db::CampaignStatus::cancelled)
    fail(409, "conflict",
         "campaign " + std::to_string(call.id) + " is already " +
             std::string(db::to_string(c.status)));
  const auto n = s.store.cancel_campaign(call.id);
  s.store.add_event("campaign_cancelled", std::to_string(n) + " queued runs cancelled (API)",
                    call.id);
  if (s.runner.wake) s.runner.wake();
  json j = campaign_json(s, *s.store.get_campaign(call.id));
  j["runs_cancelled"] = n;
  return {.body = std::move(j)};
}

}  // namespace ss::api
