// Handlers of the service itself: health, the OpenAPI document, the presets, the designs.
#include <chrono>

#include "api/handlers.hpp"
#include "api/openapi.hpp"
#include "engine/scene.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/designs/registry.hpp"
#include "engine/util/clock.hpp"

namespace ss::api {

namespace {

// What each spreading level is for, from the fidelity study (README "Accuracy against time"):
// a level whose OAT conclusions disagreed with the finest level's is not a default for
// sensitivity campaigns.
json preset_use(const std::string& name) {
  if (name == "spreading-smoke")
    return {{"sensitivity_default", false},
            {"note", "plumbing and CI only: E 2e6 Pa breaks the 1 % overlap criterion"}};
  if (name == "spreading-quick")
    return {{"sensitivity_default", false},
            {"note",
             "quick looks: its OAT conclusions disagreed with spreading-standard's in the "
             "fidelity study (only the plate friction's lead on the bed held)"}};
  if (name == "spreading-standard")
    return {{"sensitivity_default", true},
            {"note",
             "the default for sensitivity campaigns: the fidelity study's finest level "
             "(about 2.6 CPU-min a run)"}};
  if (name == "spreading-paper")
    return {{"sensitivity_default", false},
            {"note", "the reference scene (about 3e13 particle-steps: weeks of CPU)"}};
  return json::object();
}

}  // namespace

Reply health(Services& s, const Call&) {
  const auto campaigns = s.store.list_campaigns();
  std::int64_t unfinished = 0;
  for (const auto& c : campaigns)
    if (c.status == db::CampaignStatus::queued || c.status == db::CampaignStatus::running)
      ++unfinished;
  const std::int64_t active = s.runner.active_campaign ? s.runner.active_campaign() : 0;
  const std::int64_t active_cal = s.runner.active_calibration ? s.runner.active_calibration() : 0;
  return {.body = {{"status", "ok"},
                   {"version", s.options.version},
                   {"schema_version", db::Store::schema_version()},
                   {"campaigns", campaigns.size()},
                   {"unfinished_campaigns", unfinished},
                   {"active_campaign", active ? json(active) : json(nullptr)},
                   {"active_calibration", active_cal ? json(active_cal) : json(nullptr)},
                   {"workers", s.options.workers},
                   {"auth_required", !s.options.token.empty()},
                   {"uptime_s", unix_seconds() - s.started_at}}};
}

Reply openapi(Services& s, const Call&) { return {.body = openapi_document(s.options.version)}; }

Reply presets(Services&, const Call&) {
  json list = json::array();
  for (const auto& name : preset_names()) {
    const json scene = preset_scene(name);
    json entry = {{"name", name}, {"kind", scene.value("kind", "")}, {"scene", scene}};
    if (const json use = preset_use(name); !use.empty()) entry["use"] = use;
    list.push_back(std::move(entry));
  }
  json contacts = json::array();
  for (const char* t : campaign::kContactTypes) contacts.push_back(t);
  contacts.push_back("all");
  json params = json::array();
  for (const char* p : campaign::kContactParams) params.push_back(p);
  return {.body = {{"presets", list},
                   {"contact_params", params},
                   {"contacts", contacts},
                   {"designs", campaign::design_names()}}};
}

Reply list_designs(Services&, const Call&) { return {.body = campaign::designs_json()}; }

}  // namespace ss::api
