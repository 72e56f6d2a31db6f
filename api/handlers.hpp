#pragma once
// The routes' handlers (one file per concept: handlers_service.cpp, handlers_campaigns.cpp,
// handlers_campaign_data.cpp, handlers_calibrations.cpp) and what they share. Each gets a
// request that passed its route's checks (api/routes.cpp) and answers a JSON value or throws
// HttpError (api/request_checks.hpp).
#include <string>
#include <vector>

#include "api/routes.hpp"

namespace ss::api {

// The service.
Reply health(Services& s, const Call& call);
Reply openapi(Services& s, const Call& call);
Reply presets(Services& s, const Call& call);
// The design registry's description of every design, for the dashboard's form and figures.
Reply list_designs(Services& s, const Call& call);

// Campaigns.
Reply list_campaigns(Services& s, const Call& call);
Reply create_campaign(Services& s, const Call& call);
Reply get_campaign(Services& s, const Call& call);
Reply cancel_campaign(Services& s, const Call& call);

// What campaigns produced: their runs, report and CSV, and single runs.
Reply campaign_runs(Services& s, const Call& call);
Reply campaign_sensitivity(Services& s, const Call& call);
Reply campaign_results_csv(Services& s, const Call& call);
Reply get_run(Services& s, const Call& call);

// Calibrations.
Reply list_calibrations(Services& s, const Call& call);
Reply create_calibration(Services& s, const Call& call);
Reply get_calibration(Services& s, const Call& call);
Reply cancel_calibration(Services& s, const Call& call);

// The campaign `id`, or 404 not_found.
db::Campaign require_campaign(Services& s, std::int64_t id);

// Factor names (PARAM@CONTACT or PARAM), design type, metrics and base preset straight from
// the stored spec, without expanding it again: the list and status endpoints are polled.
struct SpecSummary {
  std::string design;
  std::vector<std::string> factors;
  std::vector<std::string> metrics;
  std::string base_preset;
};
SpecSummary summarise_spec(const json& spec);

}  // namespace ss::api
