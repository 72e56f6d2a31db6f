#include "api/openapi.hpp"

namespace ss::api {

namespace {

// Kept as JSON text so it reads like the document it is.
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
    "parameters": {
      "CampaignId": {"name": "id", "in": "path", "required": true,
                     "schema": {"type": "integer", "minimum": 1}},
      "CalibrationId": {"name": "id", "in": "path", "required": true,
                        "schema": {"type": "integer", "minimum": 1}},
      "RunHash": {"name": "hash", "in": "path", "required": true,
                  "description": "SHA-256 of the run's resolved scene, 64 lowercase hex digits",
                  "schema": {"type": "string", "pattern": "^[0-9a-f]{64}$"}}
    },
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
          "design": {"type": "object", "required": ["type"],
                     "properties": {"type": {"type": "string", "enum": ["oat", "full_factorial", "lhs", "sobol", "morris"]},
                                    "n": {"type": "integer"}, "r": {"type": "integer"},
                                    "levels": {"type": "integer"}, "seed": {"type": "integer"}}},
          "replicates": {"type": "object", "properties": {"same_initial_state": {"type": "integer"},
                         "new_generation": {"type": "integer"}, "every_point": {"type": "boolean"}}},
          "metrics": {"type": "array", "items": {"type": "string"}},
          "limits": {"type": "object", "properties": {"max_runs": {"type": "integer"},
                     "run_timeout_s": {"type": "number"}, "max_attempts": {"type": "integer"}}}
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
          "limits": {"type": "object", "properties": {"run_timeout_s": {"type": "number"}, "max_attempts": {"type": "integer"}}}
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
  },
  "paths": {
    "/api/health": {"get": {"summary": "Liveness, versions, scheduler state",
      "responses": {"200": {"description": "ok", "content": {"application/json": {"schema": {"type": "object"}}}}}}},
    "/api/openapi.json": {"get": {"summary": "This document",
      "responses": {"200": {"description": "OpenAPI 3 document", "content": {"application/json": {"schema": {"type": "object"}}}}}}},
    "/api/presets": {"get": {"summary": "Scene presets with their complete scenes (spreading levels with use: sensitivity_default, note), contact parameters and types, designs",
      "responses": {"200": {"description": "presets", "content": {"application/json": {"schema": {"type": "object"}}}}}}},
    "/api/campaigns": {
      "get": {"summary": "All campaigns with progress, newest first",
        "responses": {"200": {"description": "campaigns", "content": {"application/json": {"schema": {"type": "array", "items": {"$ref": "#/components/schemas/CampaignState"}}}}}}},
      "post": {"summary": "Submit a campaign; the embedded scheduler runs it",
        "security": [{"bearer": []}, {}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CampaignFile"}}}},
        "responses": {
          "201": {"description": "created (Location header)", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CampaignState"}}}},
          "200": {"description": "the same file was already submitted: that campaign", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CampaignState"}}}},
          "400": {"$ref": "#/components/responses/BadRequest"}, "401": {"$ref": "#/components/responses/Unauthorized"},
          "409": {"$ref": "#/components/responses/Conflict"}, "411": {"$ref": "#/components/responses/LengthRequired"},
          "413": {"$ref": "#/components/responses/TooLarge"}, "415": {"$ref": "#/components/responses/UnsupportedMediaType"},
          "422": {"$ref": "#/components/responses/Unprocessable"}}}
    },
    "/api/campaigns/{id}": {"get": {"summary": "One campaign: progress, ETA, spec, recent events",
      "parameters": [{"$ref": "#/components/parameters/CampaignId"}],
      "responses": {"200": {"description": "campaign", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CampaignDetail"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "404": {"$ref": "#/components/responses/NotFound"}}}},
    "/api/campaigns/{id}/cancel": {"post": {"summary": "Cancel the campaign's queued runs and stop its workers",
      "security": [{"bearer": []}, {}],
      "parameters": [{"$ref": "#/components/parameters/CampaignId"}],
      "requestBody": {"required": false, "content": {"application/json": {"schema": {"type": "object", "maxProperties": 0}}}},
      "responses": {"200": {"description": "cancelled", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CampaignState"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "401": {"$ref": "#/components/responses/Unauthorized"},
                    "404": {"$ref": "#/components/responses/NotFound"}, "409": {"$ref": "#/components/responses/Conflict"},
                    "411": {"$ref": "#/components/responses/LengthRequired"}, "413": {"$ref": "#/components/responses/TooLarge"},
                    "415": {"$ref": "#/components/responses/UnsupportedMediaType"}, "422": {"$ref": "#/components/responses/Unprocessable"}}}},
    "/api/campaigns/{id}/runs": {"get": {"summary": "The campaign's points with their runs' status, factors and numeric metrics",
      "parameters": [{"$ref": "#/components/parameters/CampaignId"},
                     {"name": "series", "in": "query", "required": false,
                      "description": "comma-separated non-numeric metric or series keys to attach to each finished run (e.g. D43_profile,RA_series)",
                      "schema": {"type": "string"}}],
      "responses": {"200": {"description": "runs", "content": {"application/json": {"schema": {"type": "object", "properties": {
                      "campaign_id": {"type": "integer"}, "factors": {"type": "array", "items": {"type": "string"}},
                      "metric_keys": {"type": "array", "items": {"type": "string"}},
                      "runs": {"type": "array", "items": {"$ref": "#/components/schemas/CampaignRun"}}}}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "404": {"$ref": "#/components/responses/NotFound"}}}},
    "/api/campaigns/{id}/sensitivity": {"get": {"summary": "The sensitivity report (as `campaign report --json`): oat, morris or sobol section and notes",
      "parameters": [{"$ref": "#/components/parameters/CampaignId"}],
      "responses": {"200": {"description": "report", "content": {"application/json": {"schema": {"type": "object"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "404": {"$ref": "#/components/responses/NotFound"}}}},
    "/api/campaigns/{id}/results.csv": {"get": {"summary": "One row per point run: point, replicate, hash, status, factor values, numeric metrics (RFC 4180, CRLF)",
      "parameters": [{"$ref": "#/components/parameters/CampaignId"}],
      "responses": {"200": {"description": "CSV", "content": {"text/csv": {"schema": {"type": "string"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "404": {"$ref": "#/components/responses/NotFound"}}}},
    "/api/calibrations": {
      "get": {"summary": "All calibrations with status, evaluations so far and best misfit, newest first",
        "responses": {"200": {"description": "calibrations", "content": {"application/json": {"schema": {"type": "array", "items": {"$ref": "#/components/schemas/CalibrationState"}}}}}}},
      "post": {"summary": "Submit a calibration file; the service fits it in the background",
        "security": [{"bearer": []}, {}],
        "requestBody": {"required": true, "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CalibrationFile"}}}},
        "responses": {
          "201": {"description": "created (Location header)", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CalibrationState"}}}},
          "200": {"description": "the same file was already submitted: that calibration (tried again if it had failed)", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CalibrationState"}}}},
          "400": {"$ref": "#/components/responses/BadRequest"}, "401": {"$ref": "#/components/responses/Unauthorized"},
          "411": {"$ref": "#/components/responses/LengthRequired"},
          "413": {"$ref": "#/components/responses/TooLarge"}, "415": {"$ref": "#/components/responses/UnsupportedMediaType"},
          "422": {"$ref": "#/components/responses/Unprocessable"}}}
    },
    "/api/calibrations/{id}": {"get": {"summary": "One calibration: status, best, residuals, uncertainty, identifiable, the full result and the history of evaluations",
      "parameters": [{"$ref": "#/components/parameters/CalibrationId"}],
      "responses": {"200": {"description": "calibration", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CalibrationDetail"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "404": {"$ref": "#/components/responses/NotFound"}}}},
    "/api/calibrations/{id}/cancel": {"post": {"summary": "Cancel the calibration: its queued runs are cancelled, the fit stops at its next batch",
      "security": [{"bearer": []}, {}],
      "parameters": [{"$ref": "#/components/parameters/CalibrationId"}],
      "requestBody": {"required": false, "content": {"application/json": {"schema": {"type": "object", "maxProperties": 0}}}},
      "responses": {"200": {"description": "cancelled", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/CalibrationState"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "401": {"$ref": "#/components/responses/Unauthorized"},
                    "404": {"$ref": "#/components/responses/NotFound"}, "409": {"$ref": "#/components/responses/Conflict"},
                    "411": {"$ref": "#/components/responses/LengthRequired"}, "413": {"$ref": "#/components/responses/TooLarge"},
                    "415": {"$ref": "#/components/responses/UnsupportedMediaType"}, "422": {"$ref": "#/components/responses/Unprocessable"}}}},
    "/api/runs/{hash}": {"get": {"summary": "One run: resolved scene, metrics, series",
      "parameters": [{"$ref": "#/components/parameters/RunHash"}],
      "responses": {"200": {"description": "run", "content": {"application/json": {"schema": {"$ref": "#/components/schemas/Run"}}}},
                    "400": {"$ref": "#/components/responses/BadRequest"}, "404": {"$ref": "#/components/responses/NotFound"}}}}
  }
})JSON";

}  // namespace

json openapi_document(const std::string& version) {
  static const json doc = json::parse(kDocument);
  json out = doc;
  out["info"]["version"] = version;
  return out;
}

}  // namespace ss::api
