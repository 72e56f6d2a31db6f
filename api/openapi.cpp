// The OpenAPI 3 document of the service (GET /api/openapi.json): its fixed part (info, the
// schemas of the files and answers, the error responses) as the JSON it is, its paths and
// path parameters written from the route table (api/routes.cpp), and the design object of a
// campaign file from the design registry (orchestrator/designs/registry.hpp).
#include "api/openapi.hpp"

#include <cctype>
#include <map>

#include "api/auth.hpp"
#include "api/routes.hpp"
#include "orchestrator/designs/registry.hpp"

namespace ss::api {

namespace {

// Kept as JSON text so it reads like the document it is; "paths" and
// "components/parameters" are added from the route table, the campaign file's design object
// from the design registry.
constexpr const char* kDocument = R"JSON({
  "openapi": "3.0.3",
  "info": {
    "title": "spreadsense",
    "description": "DEM powder-spreading campaigns: submit a design of experiments, follow its runs, read sensitivity results; calibrations: fit free contact parameters to measured targets and read how well each is determined. Errors are {\"error\": {\"code\", \"message\", \"field\"}}. When the server was started with --token, every POST needs Authorization: Bearer <token>.",
    "version": "VERSION"
  },
  "servers": [{"url": "/"}],
  "components": {
    "securitySchemes": {"bearer": {"type": "http", "scheme": "bearer"}},
    "responses": {
      "BadRequest": {"description": "malformed JSON, unknown query parameter, bad id or path",
                     "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Unauthorized": {"description": "missing or wrong bearer token (servers started with --token)",
                       "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "NotFound": {"description": "no such campaign, run or endpoint",
                   "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "MethodNotAllowed": {"description": "the path exists but not with this method (Allow header lists them)",
                           "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Conflict": {"description": "the campaign or calibration is already finished or cancelled",
                   "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "LengthRequired": {"description": "a chunked request body: bodies must come with Content-Length",
                         "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "TooLarge": {"description": "request body over 1 MiB",
                   "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "UnsupportedMediaType": {"description": "a body that is not application/json",
                               "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}},
      "Unprocessable": {"description": "well-formed JSON that is not a valid campaign or calibration file; field is its JSON path",
                        "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Error"}}}}
    },
    "schemas": {
      "Error": {
        "type": "object", "required": ["error"],
        "properties": {"error": {"type": "object", "required": ["code", "message", "field"],
          "properties": {"code": {"type": "string"}, "message": {"type": "string"},
                         "field": {"type": "string", "nullable": true}}}}
      },
      "CampaignFile": {
        "type": "object", "additionalProperties": false,
        "description": "A campaign file as in orchestrator/README.md; validated as `spreadsense campaign run` does.",
        "required": ["name", "base", "factors", "design"],
        "properties": {
          "name": {"type": "string", "minLength": 1, "maxLength": 200},
          "base": {"type": "object", "description": "{\"preset\": NAME, \"overrides\": {...}} or {\"scene\": {...}}"},
          "factors": {"type": "array", "minItems": 1, "maxItems": 64, "items": {
            "type": "object", "required": ["param"],
            "properties": {"param": {"type": "string"},
                           "contact": {"type": "string", "enum": ["po/po", "po/pl", "po/bl", "all"]},
                           "levels": {"type": "array", "items": {"type": "number"}},
                           "bounds": {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "number"}}}}},
          "design": {"type": "object", "required": ["type"]},
          "replicates": {"type": "object", "properties": {"same_initial_state": {"type": "integer"},
                         "new_generation": {"type": "integer"}, "every_point": {"type": "boolean"}}},
          "metrics": {"type": "array", "items": {"type": "string"}},
          "limits": {"type": "object", "properties": {"max_runs": {"type": "integer"},
                     "run_timeout_s": {"type": "number"}, "max_attempts": {"type": "integer"},
                     "checkpoints": {"type": "boolean"}, "checkpoint_every_s": {"type": "integer", "minimum": 1},
                     "checkpoint_every_steps": {"type": "integer", "minimum": 1}, "keep_checkpoint": {"type": "boolean"}}}
        }
      },
      "CampaignState": {
        "type": "object",
        "description": "As `spreadsense campaign status --json`, plus the design, factors and timestamps. Counts are over the campaign's points.",
        "properties": {
          "id": {"type": "integer"}, "name": {"type": "string"},
          "status": {"type": "string", "enum": ["queued", "running", "done", "failed", "cancelled"]},
          "total": {"type": "integer"}, "done": {"type": "integer"}, "failed": {"type": "integer"},
          "running": {"type": "integer"}, "queued": {"type": "integer"}, "unstable": {"type": "integer"},
          "cancelled": {"type": "integer"},
          "eta_s": {"type": "number", "nullable": true},
          "mean_run_wall_s": {"type": "number"},
          "design": {"type": "string"}, "factors": {"type": "array", "items": {"type": "string"}},
          "base_preset": {"type": "string"},
          "created_at": {"type": "number"}, "updated_at": {"type": "number"},
          "active": {"type": "boolean", "description": "the embedded scheduler is running it now"},
          "calibration_id": {"type": "integer", "nullable": true, "description": "the calibration whose runs this campaign holds, if any"}
        }
      },
      "CampaignDetail": {
        "allOf": [{"$ref": "#/components/schemas/CampaignState"}, {"type": "object", "properties": {
          "spec": {"$ref": "#/components/schemas/CampaignFile"},
          "metrics": {"type": "array", "items": {"type": "string"}},
          "events": {"type": "array", "items": {"type": "object"}}}}]
      },
      "CampaignRun": {
        "type": "object",
        "properties": {
          "point_index": {"type": "integer"}, "replicate_kind": {"type": "string", "enum": ["none", "same_state", "new_generation"]},
          "replicate_index": {"type": "integer"}, "run_hash": {"type": "string"},
          "status": {"type": "string", "enum": ["queued", "running", "done", "failed", "cancelled", "unstable"]},
          "attempts": {"type": "integer"}, "factors": {"type": "object"},
          "metrics": {"type": "object", "additionalProperties": {"type": "number", "nullable": true}},
          "reason": {"type": "string"},
          "series": {"type": "object", "description": "only with ?series=KEY,..."}
        }
      },
      "CalibrationFile": {
        "type": "object", "additionalProperties": false,
        "description": "A calibration file as in orchestrator/CALIBRATION.md; validated as `spreadsense calibrate` does.",
        "required": ["name", "free", "targets", "method"],
        "properties": {
          "name": {"type": "string", "minLength": 1, "maxLength": 200},
          "base": {"type": "object", "description": "the targets' default scene: {\"preset\": NAME, \"overrides\": {...}} or {\"scene\": {...}}"},
          "free": {"type": "array", "minItems": 1, "maxItems": 32, "items": {
            "type": "object", "required": ["param", "bounds"],
            "properties": {"param": {"type": "string"}, "contact": {"type": "string"},
                           "bounds": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
                           "start": {"type": "number"}}}},
          "targets": {"type": "array", "minItems": 1, "maxItems": 64, "items": {
            "type": "object", "required": ["metric", "value"],
            "properties": {"metric": {"type": "string"}, "value": {"type": "number"},
                           "sigma": {"type": "number", "exclusiveMinimum": true, "minimum": 0},
                           "weight": {"type": "number", "exclusiveMinimum": true, "minimum": 0},
                           "name": {"type": "string"}, "scene": {"type": "object"}}}},
          "method": {"type": "object", "required": ["type"], "properties": {
            "type": {"type": "string", "enum": ["direct", "surrogate"]},
            "algorithm": {"type": "string", "enum": ["bobyqa", "cobyla", "neldermead", "sbplx", "direct_l", "crs2"]},
            "max_evaluations": {"type": "integer", "minimum": 1}, "starts": {"type": "integer", "minimum": 1},
            "seed": {"type": "integer", "minimum": 0}, "xtol": {"type": "number"}, "surrogate": {"type": "object"}}},
          "analysis": {"type": "object", "properties": {"fd_step": {"type": "number"}, "replicates": {"type": "integer"},
                                                        "identifiability_threshold": {"type": "number"}}},
          "limits": {"type": "object", "properties": {"run_timeout_s": {"type": "number"}, "max_attempts": {"type": "integer"},
                     "checkpoints": {"type": "boolean"}, "checkpoint_every_s": {"type": "integer", "minimum": 1},
                     "checkpoint_every_steps": {"type": "integer", "minimum": 1}, "keep_checkpoint": {"type": "boolean"}}}
        }
      },
      "CalibrationState": {
        "type": "object",
        "description": "A stored calibration, as `spreadsense calibrate show --json` lists it.",
        "properties": {
          "id": {"type": "integer"}, "name": {"type": "string"},
          "status": {"type": "string", "enum": ["queued", "running", "done", "failed", "cancelled"]},
          "reason": {"type": "string", "description": "why it failed or stopped (a stopped service queues it: it resumes at the next start)"},
          "campaign_id": {"type": "integer", "nullable": true, "description": "the campaign that holds its runs"},
          "created_at": {"type": "number"}, "updated_at": {"type": "number"},
          "evaluations": {"type": "integer", "description": "evaluated points so far"},
          "best_misfit": {"type": "number", "nullable": true},
          "active": {"type": "boolean", "description": "the service is running it now"},
          "created": {"type": "boolean", "description": "POST only: false when the same file was already submitted"}
        }
      },
      "CalibrationDetail": {
        "allOf": [{"$ref": "#/components/schemas/CalibrationState"}, {"type": "object", "properties": {
          "spec": {"$ref": "#/components/schemas/CalibrationFile"},
          "free": {"type": "array", "items": {"type": "object", "properties": {"name": {"type": "string"}, "param": {"type": "string"},
                   "contact": {"type": "string"}, "bounds": {"type": "array", "items": {"type": "number"}}, "start": {"type": "number", "nullable": true}}}},
          "targets": {"type": "array", "items": {"type": "object", "properties": {"name": {"type": "string"}, "metric": {"type": "string"},
                      "value": {"type": "number"}, "sigma": {"type": "number"}, "weight": {"type": "number"}}}},
          "best": {"type": "object", "nullable": true, "additionalProperties": {"type": "number"}, "description": "FACTOR: value; null until done"},
          "residuals": {"type": "object", "nullable": true, "additionalProperties": {"type": "number", "nullable": true}, "description": "TARGET: fitted - value, in the metric's units"},
          "uncertainty": {"type": "object", "nullable": true, "additionalProperties": {"type": "number", "nullable": true}, "description": "FACTOR: standard deviation (Gauss-Newton, with replicate noise); null where not identifiable"},
          "identifiable": {"type": "object", "nullable": true, "additionalProperties": {"type": "boolean"}},
          "result": {"type": "object", "nullable": true, "description": "the full result of orchestrator/CALIBRATION.md (targets with normalised residuals, correlation, covariance, identifiability, chi2, stop_reason, notes), without its history"},
          "history": {"type": "array", "description": "every evaluated point so far, in order", "items": {"type": "object", "properties": {
            "seq": {"type": "integer"}, "phase": {"type": "string", "enum": ["fit", "design", "confirm", "explore", "sensitivity", "replicate"]},
            "params": {"type": "object", "additionalProperties": {"type": "number"}},
            "outputs": {"type": "object", "additionalProperties": {"type": "number", "nullable": true}},
            "misfit": {"type": "number", "nullable": true, "description": "sum of squared normalised residuals; null where a run failed"}}}}}}]
      },
      "Run": {
        "type": "object",
        "properties": {
          "hash": {"type": "string"}, "status": {"type": "string"}, "attempts": {"type": "integer"},
          "seed": {"type": "integer"}, "reason": {"type": "string"},
          "started_at": {"type": "number", "nullable": true}, "ended_at": {"type": "number", "nullable": true},
          "wall_time_s": {"type": "number", "nullable": true},
          "scene": {"type": "object", "description": "the fully resolved scene"},
          "metrics": {"type": "object", "additionalProperties": {"type": "number", "nullable": true}},
          "series": {"type": "object", "description": "non-numeric metrics (H_map_um, D43_profile, RA_series, ...), series and timings"}
        }
      }
    }
  }
})JSON";

// components/responses names of the error statuses a route lists.
const std::map<int, const char*> kRefusalNames = {
    {400, "BadRequest"},   {401, "Unauthorized"},
    {404, "NotFound"},     {405, "MethodNotAllowed"},
    {409, "Conflict"},     {411, "LengthRequired"},
    {413, "TooLarge"},     {415, "UnsupportedMediaType"},
    {422, "Unprocessable"}};

json parameter_object(const PathParam& p) {
  json j = {{"name", p.name}, {"in", "path"}, {"required", true}};
  if (*p.description) j["description"] = p.description;
  j["schema"] = p.kind == PathParam::Kind::positive_id
                    ? json{{"type", "integer"}, {"minimum", 1}}
                    : json{{"type", "string"}, {"pattern", "^[0-9a-f]{64}$"}};
  return j;
}

json request_body(const Route& r) {
  const bool file = r.body == Body::json_file;
  const json schema = file ? json{{"$ref", std::string("#/components/schemas/") + r.request_schema}}
                           : json{{"type", "object"}, {"maxProperties", 0}};
  return {{"required", file}, {"content", {{"application/json", {{"schema", schema}}}}}};
}

json operation(const Route& r) {
  json op = {{"summary", r.summary}};
  if (needs_token(r.method))
    op["security"] = json::array({{{"bearer", json::array()}}, json::object()});
  json params = json::array();
  for (const auto& p : r.path_params)
    params.push_back({{"$ref", std::string("#/components/parameters/") + p.component}});
  for (const auto& q : r.query)
    params.push_back({{"name", q.name},
                      {"in", "query"},
                      {"required", false},
                      {"description", q.description},
                      {"schema", {{"type", "string"}}}});
  if (!params.empty()) op["parameters"] = params;
  if (r.body != Body::none) op["requestBody"] = request_body(r);
  json responses = json::object();
  for (const auto& a : r.answers)
    responses[std::to_string(a.status)] = {{"description", a.description},
                                           {"content", {{a.media_type, {{"schema", a.schema}}}}}};
  for (int status : r.refusals)
    responses[std::to_string(status)] = {
        {"$ref", std::string("#/components/responses/") + kRefusalNames.at(status)}};
  op["responses"] = responses;
  return op;
}

// "type" one of the designs, then every design's fields (integers).
json design_object_properties() {
  json properties = {{"type", {{"type", "string"}, {"enum", campaign::design_names()}}}};
  for (const auto& d : campaign::designs())
    for (const auto& f : d.fields) properties[f.name] = {{"type", "integer"}};
  return properties;
}

json document() {
  json doc = json::parse(kDocument);
  doc["components"]["schemas"]["CampaignFile"]["properties"]["design"]["properties"] =
      design_object_properties();
  json& paths = doc["paths"];
  json& parameters = doc["components"]["parameters"];
  for (const Route& r : route_table()) {
    std::string method = r.method;
    for (auto& c : method) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    paths[r.path][method] = operation(r);
    for (const auto& p : r.path_params) parameters[p.component] = parameter_object(p);
  }
  return doc;
}

}  // namespace

json openapi_document(const std::string& version) {
  static const json doc = document();
  json out = doc;
  out["info"]["version"] = version;
  return out;
}

}  // namespace ss::api
