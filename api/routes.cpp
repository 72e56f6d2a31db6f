// The route table of api/routes.hpp: every endpoint of the API, its checks, its handler and
// its OpenAPI description. To add an endpoint, add a row here and its handler in
// api/handlers_*.cpp; the router and GET /api/openapi.json follow.
#include "api/routes.hpp"

#include "api/handlers.hpp"

namespace ss::api {

namespace {

using Kind = PathParam::Kind;

const PathParam kCampaignId{"id", Kind::positive_id, "campaign", "CampaignId", ""};
const PathParam kCalibrationId{"id", Kind::positive_id, "calibration", "CalibrationId", ""};
const PathParam kRunHash{"hash", Kind::sha256_hex, "run", "RunHash",
                         "SHA-256 of the run's resolved scene, 64 lowercase hex digits"};

json schema(const std::string& name) { return {{"$ref", "#/components/schemas/" + name}}; }
json list_of(const std::string& name) { return {{"type", "array"}, {"items", schema(name)}}; }
json any_object() { return {{"type", "object"}}; }

// GET /api/campaigns/{id}/runs: its own shape, described where it is answered.
json campaign_runs_schema() {
  const json strings = {{"type", "array"}, {"items", {{"type", "string"}}}};
  return {{"type", "object"},
          {"properties",
           {{"campaign_id", {{"type", "integer"}}},
            {"factors", strings},
            {"metric_keys", strings},
            {"runs", list_of("CampaignRun")}}}};
}

// GET /api/designs: orchestrator/designs/registry.hpp's designs_json().
json designs_schema() {
  const json strings = {{"type", "array"}, {"items", {{"type", "string"}}}};
  const json integer = {{"type", "integer"}};
  const json boolean = {{"type", "boolean"}};
  const json field = {{"type", "object"},
                      {"properties",
                       {{"name", {{"type", "string"}}},
                        {"label", {{"type", "string"}}},
                        {"min", integer},
                        {"max", integer},
                        {"default", integer},
                        {"required", boolean},
                        {"suggested", integer},
                        {"even", boolean}}}};
  const json design = {{"type", "object"},
                       {"properties",
                        {{"name", {{"type", "string"}}},
                         {"factors", {{"type", "string"}, {"enum", {"levels", "bounds"}}}},
                         {"around_reference", boolean},
                         {"fields", {{"type", "array"}, {"items", field}}},
                         {"report_section", {{"type", "string"}}},
                         {"plots", strings}}}};
  return {{"type", "array"}, {"items", design}};
}

// What a route that reads a body can be refused with (JSON body checks, size, framing,
// token); a cancel can also meet an unknown id or a finished campaign or calibration.
const std::vector<int> kBodyRefusals = {400, 401, 411, 413, 415, 422};
const std::vector<int> kCancelRefusals = {400, 401, 404, 409, 411, 413, 415, 422};
const std::vector<int> kReadRefusals = {400, 404};

std::vector<Route> service_routes() {
  return {
      {.path = "/api/health",
       .handler = health,
       .summary = "Liveness, versions, scheduler state",
       .answers = {{200, "ok", any_object()}}},
      {.path = "/api/openapi.json",
       .handler = openapi,
       .summary = "This document",
       .answers = {{200, "OpenAPI 3 document", any_object()}}},
      {.path = "/api/presets",
       .handler = presets,
       .summary = "Scene presets with their complete scenes (spreading levels with use: "
                  "sensitivity_default, note), contact parameters and types, designs",
       .answers = {{200, "presets", any_object()}}},
  };
}

// The designs a campaign file can name, as the dashboard's form and figures read them.
std::vector<Route> design_routes() {
  return {
      {.path = "/api/designs",
       .handler = list_designs,
       .summary = "The campaign designs, from the orchestrator's design registry: each design's "
                  "fields with their labels, ranges and defaults, whether its factors give levels "
                  "or bounds, its report section and the dashboard figures that apply",
       .answers = {{200, "designs, in the order campaign files and errors list them",
                    designs_schema()}}},
  };
}

// Campaigns, and what their runs produced.
std::vector<Route> campaign_routes() {
  return {
      {.path = "/api/campaigns",
       .handler = list_campaigns,
       .summary = "All campaigns with progress, newest first",
       .answers = {{200, "campaigns", list_of("CampaignState")}}},
      {.method = "POST",
       .path = "/api/campaigns",
       .body = Body::json_file,
       .request_schema = "CampaignFile",
       .handler = create_campaign,
       .summary = "Submit a campaign; the embedded scheduler runs it",
       .answers = {{201, "created (Location header)", schema("CampaignState")},
                   {200, "the same file was already submitted: that campaign",
                    schema("CampaignState")}},
       .refusals = {400, 401, 409, 411, 413, 415, 422}},  // 409: the store refused it
      {.path = "/api/campaigns/{id}",
       .path_params = {kCampaignId},
       .handler = get_campaign,
       .summary = "One campaign: progress, ETA, spec, recent events",
       .answers = {{200, "campaign", schema("CampaignDetail")}},
       .refusals = kReadRefusals},
      {.method = "POST",
       .path = "/api/campaigns/{id}/cancel",
       .path_params = {kCampaignId},
       .body = Body::empty_object,
       .handler = cancel_campaign,
       .summary = "Cancel the campaign's queued runs and stop its workers",
       .answers = {{200, "cancelled", schema("CampaignState")}},
       .refusals = kCancelRefusals},
      {.path = "/api/campaigns/{id}/runs",
       .path_params = {kCampaignId},
       .query = {{"series",
                  "comma-separated non-numeric metric or series keys to attach to each finished "
                  "run (e.g. D43_profile,RA_series)"}},
       .handler = campaign_runs,
       .summary = "The campaign's points with their runs' status, factors and numeric metrics",
       .answers = {{200, "runs", campaign_runs_schema()}},
       .refusals = kReadRefusals},
      {.path = "/api/campaigns/{id}/sensitivity",
       .path_params = {kCampaignId},
       .handler = campaign_sensitivity,
       .summary = "The sensitivity report (as `campaign report --json`): oat, morris or sobol "
                  "section and notes",
       .answers = {{200, "report", any_object()}},
       .refusals = kReadRefusals},
      {.path = "/api/campaigns/{id}/results.csv",
       .path_params = {kCampaignId},
       .handler = campaign_results_csv,
       .summary = "One row per point run: point, replicate, hash, status, factor values, numeric "
                  "metrics (RFC 4180, CRLF)",
       .answers = {{200, "CSV", {{"type", "string"}}, "text/csv"}},
       .refusals = kReadRefusals},
      {.path = "/api/runs/{hash}",
       .path_params = {kRunHash},
       .handler = get_run,
       .summary = "One run: resolved scene, metrics, series",
       .answers = {{200, "run", schema("Run")}},
       .refusals = kReadRefusals},
  };
}

std::vector<Route> calibration_routes() {
  return {
      {.path = "/api/calibrations",
       .handler = list_calibrations,
       .summary = "All calibrations with status, evaluations so far and best misfit, newest first",
       .answers = {{200, "calibrations", list_of("CalibrationState")}}},
      {.method = "POST",
       .path = "/api/calibrations",
       .body = Body::json_file,
       .request_schema = "CalibrationFile",
       .handler = create_calibration,
       .summary = "Submit a calibration file; the service fits it in the background",
       .answers = {{201, "created (Location header)", schema("CalibrationState")},
                   {200,
                    "the same file was already submitted: that calibration (tried again if it "
                    "had failed)",
                    schema("CalibrationState")}},
       .refusals = kBodyRefusals},
      {.path = "/api/calibrations/{id}",
       .path_params = {kCalibrationId},
       .handler = get_calibration,
       .summary = "One calibration: status, best, residuals, uncertainty, identifiable, the full "
                  "result and the history of evaluations",
       .answers = {{200, "calibration", schema("CalibrationDetail")}},
       .refusals = kReadRefusals},
      {.method = "POST",
       .path = "/api/calibrations/{id}/cancel",
       .path_params = {kCalibrationId},
       .body = Body::empty_object,
       .handler = cancel_calibration,
       .summary =
           "Cancel the calibration: its queued runs are cancelled, the fit stops at its next batch",
       .answers = {{200, "cancelled", schema("CalibrationState")}},
       .refusals = kCancelRefusals},
  };
}

// Rows grouped by concept; a new concept adds its group here.
std::vector<Route> make_table() {
  std::vector<Route> table;
  for (auto group : {service_routes, design_routes, campaign_routes, calibration_routes})
    for (auto& route : group()) table.push_back(std::move(route));
  return table;
}

}  // namespace

const std::vector<Route>& route_table() {
  static const std::vector<Route> table = make_table();
  return table;
}

}  // namespace ss::api
