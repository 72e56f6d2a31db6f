#include "api/api.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <tuple>

#include "api/openapi.hpp"
#include "api/static_files.hpp"
#include "engine/scene.hpp"
#include "orchestrator/calibrate.hpp"
#include "orchestrator/calibration_spec.hpp"
#include "orchestrator/campaign_plan.hpp"
#include "orchestrator/report.hpp"
#include "orchestrator/scheduler.hpp"
#include "orchestrator/sha256.hpp"

namespace ss::api {

namespace {

constexpr int kMaxJsonDepth = 64;
constexpr std::size_t kMaxSeriesKeys = 16;

double unix_now() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

// Never throws on odd bytes: a message may quote what the client sent.
std::string to_text(const json& j, int indent = -1) {
  return j.dump(indent, ' ', false, json::error_handler_t::replace);
}

Response json_response(int status, const json& j) {
  Response r;
  r.status = status;
  r.body = to_text(j);
  return r;
}

json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

// nlohmann's messages start with "[json.exception.parse_error.101] "; the rest is the useful part.
std::string parse_error_text(const std::string& what) {
  const auto close = what.find("] ");
  return close != std::string::npos && what.rfind("[json.exception", 0) == 0
             ? what.substr(close + 2)
             : what;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string part;
  std::stringstream in(s);
  while (std::getline(in, part, sep)) out.push_back(part);
  if (!s.empty() && s.back() == sep) out.emplace_back();
  return out;
}

bool is_lower_hex(const std::string& s) {
  return std::all_of(s.begin(), s.end(),
                     [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

std::string quote_for_message(const std::string& s) {
  return "'" + (s.size() > 80 ? s.substr(0, 80) + "..." : s) + "'";
}

// "application/json", "application/json; charset=utf-8": anything else is refused with 415.
bool is_json_content_type(const std::string& header, std::string& why) {
  std::string t;
  for (char c : header) t += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const auto semi = t.find(';');
  std::string media = t.substr(0, semi);
  media.erase(std::remove(media.begin(), media.end(), ' '), media.end());
  if (media != "application/json") {
    why = header.empty()
              ? "a JSON body needs Content-Type: application/json"
              : "Content-Type must be application/json, got " + quote_for_message(header);
    return false;
  }
  if (semi != std::string::npos) {
    std::string params = t.substr(semi + 1);
    params.erase(std::remove(params.begin(), params.end(), ' '), params.end());
    if (!params.empty() && params != "charset=utf-8") {
      why = "only charset=utf-8 is accepted, got " + quote_for_message(header);
      return false;
    }
  }
  return true;
}

// Thrown by the handlers for a refusal; handle() turns it into the JSON error.
struct HttpError {
  int status;
  std::string code, message, field;
};

[[noreturn]] void fail(int status, std::string code, std::string message, std::string field = "") {
  throw HttpError{status, std::move(code), std::move(message), std::move(field)};
}

void no_query(const Request& req, const std::set<std::string>& allowed = {}) {
  for (const auto& [k, v] : req.query) {
    if (!allowed.count(k))
      fail(400, "unknown_parameter",
           "unknown query parameter " + quote_for_message(k) +
               (allowed.empty() ? "; this endpoint takes none" : ""),
           k);
  }
}

std::int64_t parse_campaign_id(const std::string& text, const std::string& what = "campaign") {
  const bool digits =
      !text.empty() && text.size() <= 18 &&
      std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
  if (!digits || text[0] == '0')
    fail(400, "invalid_id", what + " id must be a positive integer, got " + quote_for_message(text),
         "id");
  return std::stoll(text);
}

json parse_json_body(const Request& req) {
  std::string why;
  if (!is_json_content_type(req.header("content-type"), why))
    fail(415, "unsupported_media_type", why);
  if (req.body.find_first_not_of(" \t\r\n") == std::string::npos)
    fail(400, "empty_body", "the request body is empty; send a JSON object");
  if (json_nesting_depth(req.body) > kMaxJsonDepth)
    fail(400, "too_deep",
         "the JSON nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  try {
    return json::parse(req.body);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for 1e400
    fail(400, "malformed_json", "the body is not valid JSON: " + parse_error_text(e.what()));
  }
}

// Factor names (PARAM@CONTACT or PARAM) and design type straight from the stored spec, without
// expanding it again: the list and status endpoints are polled.
struct SpecSummary {
  std::string design;
  std::vector<std::string> factors;
  std::vector<std::string> metrics;
  std::string base_preset;
};

SpecSummary summarise(const json& spec) {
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

// The campaign this spec already created and that is still alive, if any.
std::optional<std::int64_t> find_same_campaign(db::Store& store,
                                               const campaign::CampaignSpec& spec) {
  for (const auto& c : store.list_campaigns()) {
    if (c.name != spec.name || c.status == db::CampaignStatus::cancelled) continue;
    const auto stored = json::parse(c.spec_json, nullptr, false);
    if (!stored.is_discarded() && campaign::sha256_hex(stored.dump()) == spec.spec_hash)
      return c.id;
  }
  return std::nullopt;
}

std::string csv_number(double v) {
  if (!std::isfinite(v)) return "";
  return json(v).dump();  // shortest text that reads back to the same double
}

std::string csv_value(const json& v) {
  if (v.is_number()) return csv_number(v.get<double>());
  if (v.is_string()) return csv_field(v.get<std::string>());
  if (v.is_null()) return "";
  return csv_field(to_text(v));
}

using PointKey = std::tuple<std::int64_t, std::string, std::int64_t>;

}  // namespace

std::string Request::header(const std::string& lower_name) const {
  const auto it = headers.find(lower_name);
  return it == headers.end() ? std::string() : it->second;
}

Response error_response(int status, const std::string& code, const std::string& message,
                        const std::string& field) {
  json err = {{"code", code}, {"message", message}};
  err["field"] = field.empty() ? json(nullptr) : json(field);
  return json_response(status, {{"error", err}});
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  // Compare SHA-256 digests: equal length, and the time does not depend on the first mismatch
  // or reveal the token's length.
  const std::string da = campaign::sha256_hex(a), db_ = campaign::sha256_hex(b);
  unsigned diff = 0;
  for (std::size_t i = 0; i < da.size(); ++i)
    diff |= static_cast<unsigned char>(da[i]) ^ static_cast<unsigned char>(db_[i]);
  return diff == 0;
}

int json_nesting_depth(const std::string& text) {
  int depth = 0, deepest = 0;
  bool in_string = false, escaped = false;
  for (char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

Api::Api(ApiOptions options, db::Store& store, RunnerControl runner)
    : options_(std::move(options)),
      store_(store),
      runner_(std::move(runner)),
      started_at_(unix_now()) {}

std::vector<std::pair<std::string, std::string>> Api::routes() {
  return {{"GET", "/api/health"},
          {"GET", "/api/openapi.json"},
          {"GET", "/api/presets"},
          {"GET", "/api/campaigns"},
          {"POST", "/api/campaigns"},
          {"GET", "/api/campaigns/{id}"},
          {"POST", "/api/campaigns/{id}/cancel"},
          {"GET", "/api/campaigns/{id}/runs"},
          {"GET", "/api/campaigns/{id}/sensitivity"},
          {"GET", "/api/campaigns/{id}/results.csv"},
          {"GET", "/api/runs/{hash}"},
          {"GET", "/api/calibrations"},
          {"POST", "/api/calibrations"},
          {"GET", "/api/calibrations/{id}"},
          {"POST", "/api/calibrations/{id}/cancel"}};
}

bool Api::authorized(const Request& req, Response& refusal) const {
  if (options_.token.empty()) return true;
  if (req.method == "GET" || req.method == "HEAD" || req.method == "OPTIONS") return true;
  const std::string auth = req.header("authorization");
  const std::string prefix = "Bearer ";
  if (auth.empty() || auth.compare(0, prefix.size(), prefix) != 0) {
    refusal = error_response(401, "unauthorized",
                             auth.empty() ? "this server needs Authorization: Bearer <token> on "
                                            "every POST"
                                          : "the Authorization header must be 'Bearer <token>'");
  } else if (!constant_time_equal(auth.substr(prefix.size()), options_.token)) {
    refusal = error_response(401, "unauthorized", "wrong token");
  } else {
    return true;
  }
  refusal.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"spreadsense\"");
  return false;
}

Response Api::handle(const Request& req) {
  try {
    Response refusal;
    if (!authorized(req, refusal)) return refusal;
    const bool cacheable = req.method == "GET" && req.query.empty() &&
                           req.path.rfind("/api/campaigns", 0) == 0;
    if (!cacheable) return dispatch(req);
    // The stamp is read before the answer is computed: data written meanwhile changes the
    // stamp, so the next read recomputes (never the other way round).
    const DataKey key{store_.change_stamp(),
                      runner_.active_campaign ? runner_.active_campaign() : 0};
    {
      std::unique_lock lock(cache_mutex_);
      for (;;) {
        const auto it = cache_.find(req.path);
        if (it != cache_.end() && it->second.key == key) return it->second.response;
        const auto f = in_flight_.find(req.path);
        if (f == in_flight_.end() || !(f->second == key)) break;  // none, or other data: compute
        cache_cv_.wait(lock);  // the same data are being answered: wait for that answer
      }
      in_flight_[req.path] = key;
    }
    Response r;
    try {
      r = dispatch(req);
    } catch (...) {
      std::lock_guard lock(cache_mutex_);
      in_flight_.erase(req.path);
      cache_cv_.notify_all();
      throw;
    }
    {
      std::lock_guard lock(cache_mutex_);
      const auto f = in_flight_.find(req.path);
      if (f != in_flight_.end() && f->second == key) in_flight_.erase(f);
      if (r.status == 200) {
        if (cache_.size() >= 1024) cache_.clear();
        cache_[req.path] = Cached{key, r};
      } else {
        cache_.erase(req.path);
      }
    }
    cache_cv_.notify_all();
    return r;
  } catch (const HttpError& e) {
    return error_response(e.status, e.code, e.message, e.field);
  } catch (const InputError& e) {
    return error_response(422, "invalid_input", e.what(), e.field());
  } catch (const db::DbError& e) {
    if (e.is_busy())
      return error_response(503, "store_busy", std::string("the store is busy: ") + e.what());
    if (e.is_full())
      return error_response(507, "store_full",
                            std::string("the disk under the store is full, nothing was changed; "
                                        "retry once space is freed: ") + e.what());
    return error_response(500, "store_error", e.what());
  } catch (const std::exception& e) {
    return error_response(500, "internal_error", e.what());
  }
}

Response Api::dispatch(const Request& req) {
  const std::string& m = req.method;
  if (req.path.rfind("/api/", 0) != 0 && req.path != "/api") {
    if (m == "GET" || m == "HEAD") return static_file(req);
    Response r = error_response(405, "method_not_allowed",
                                m + " is not allowed on static files; use GET", "");
    r.headers.emplace_back("Allow", "GET, HEAD");
    return r;
  }
  const auto seg = split(req.path.substr(1), '/');  // "api", ...
  // Find the route template the path matches, then check the method.
  std::string templ;
  std::string id_text;
  if (seg.size() == 2 && (seg[1] == "health" || seg[1] == "openapi.json" || seg[1] == "presets" ||
                          seg[1] == "campaigns" || seg[1] == "calibrations")) {
    templ = "/api/" + seg[1];
  } else if (seg.size() >= 3 && seg.size() <= 4 && seg[1] == "calibrations" && !seg[2].empty()) {
    id_text = seg[2];
    if (seg.size() == 3) {
      templ = "/api/calibrations/{id}";
    } else if (seg[3] == "cancel") {
      templ = "/api/calibrations/{id}/cancel";
    }
  } else if (seg.size() >= 3 && seg.size() <= 4 && seg[1] == "campaigns" && !seg[2].empty()) {
    id_text = seg[2];
    if (seg.size() == 3) {
      templ = "/api/campaigns/{id}";
    } else if (seg[3] == "cancel" || seg[3] == "runs" || seg[3] == "sensitivity" ||
               seg[3] == "results.csv") {
      templ = "/api/campaigns/{id}/" + seg[3];
    }
  } else if (seg.size() == 3 && seg[1] == "runs" && !seg[2].empty()) {
    id_text = seg[2];
    templ = "/api/runs/{hash}";
  }
  if (templ.empty())
    fail(
        404, "not_found",
        "no API endpoint at " + quote_for_message(req.path) + "; GET /api/openapi.json lists them");
  std::vector<std::string> allowed;
  for (const auto& [method, path] : routes())
    if (path == templ) allowed.push_back(method);
  const std::string effective = m == "HEAD" ? "GET" : m;
  if (std::find(allowed.begin(), allowed.end(), effective) == allowed.end()) {
    std::string allow;
    for (const auto& a : allowed)
      allow += (allow.empty() ? "" : ", ") + a + (a == "GET" ? ", HEAD" : "");
    if (m == "OPTIONS") {
      Response r;
      r.status = 204;
      r.content_type.clear();
      r.headers.emplace_back("Allow", allow + ", OPTIONS");
      return r;
    }
    Response r = error_response(405, "method_not_allowed",
                                m + " is not allowed on " + templ + "; allowed: " + allow);
    r.headers.emplace_back("Allow", allow);
    return r;
  }

  if (templ == "/api/health") {
    no_query(req);
    return health();
  }
  if (templ == "/api/openapi.json") {
    no_query(req);
    return json_response(200, openapi_document(options_.version));
  }
  if (templ == "/api/presets") {
    no_query(req);
    return presets();
  }
  if (templ == "/api/campaigns") return m == "POST" ? create_campaign(req) : list_campaigns(req);
  if (templ == "/api/runs/{hash}") {
    no_query(req);
    return get_run(id_text);
  }
  if (templ == "/api/calibrations")
    return m == "POST" ? create_calibration(req) : list_calibrations(req);
  if (templ == "/api/calibrations/{id}/cancel")
    return cancel_calibration(req, parse_campaign_id(id_text, "calibration"));
  if (templ == "/api/calibrations/{id}") {
    const auto cid = parse_campaign_id(id_text, "calibration");
    no_query(req);
    return get_calibration(cid);
  }
  const std::int64_t id = parse_campaign_id(id_text);
  if (templ == "/api/campaigns/{id}/cancel") return cancel_campaign(req, id);
  if (templ == "/api/campaigns/{id}/runs") {
    no_query(req, {"series"});
    // Runs endpoint with series: handled below (needs the query).
    const auto c = store_.get_campaign(id);
    if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
    Response r = campaign_runs(id);
    const auto it = req.query.find("series");
    if (it == req.query.end()) return r;
    // Attach the asked-for series (parsed) to each done run.
    std::vector<std::string> keys;
    for (const auto& k : split(it->second, ',')) {
      const bool ok = !k.empty() && k.size() <= 64 && std::all_of(k.begin(), k.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.';
      });
      if (!ok)
        fail(400, "invalid_parameter",
             "series must be a comma-separated list of metric keys ([A-Za-z0-9_.], at most 64 "
             "characters each), got " +
                 quote_for_message(it->second),
             "series");
      keys.push_back(k);
    }
    if (keys.size() > kMaxSeriesKeys)
      fail(400, "invalid_parameter",
           "series takes at most " + std::to_string(kMaxSeriesKeys) + " keys", "series");
    json body = json::parse(r.body);
    std::map<std::string, json> cache;
    for (auto& run : body["runs"]) {
      if (run["status"] != "done" && run["status"] != "unstable") continue;
      const std::string hash = run["run_hash"];
      if (!cache.count(hash)) {
        json picked = json::object();
        if (const auto rec = store_.get_run(hash)) {
          for (const auto& k : keys) {
            const auto s = rec->series.find(k);
            if (s != rec->series.end()) picked[k] = json::parse(s->second, nullptr, false);
          }
        }
        cache[hash] = std::move(picked);
      }
      run["series"] = cache[hash];
    }
    r.body = to_text(body);
    return r;
  }
  no_query(req);
  if (templ == "/api/campaigns/{id}") return get_campaign(id);
  if (templ == "/api/campaigns/{id}/sensitivity") return campaign_sensitivity(id);
  return campaign_csv(id);
}

json Api::campaign_json(const db::Campaign& c) {
  const auto state = campaign::campaign_state(store_, c.id);
  json j = state.to_json();
  const json spec = json::parse(c.spec_json, nullptr, false);
  const auto s = summarise(spec);
  j["design"] = s.design;
  j["factors"] = s.factors;
  j["base_preset"] = s.base_preset;
  j["created_at"] = c.created_at;
  j["updated_at"] = c.updated_at;
  j["mean_run_wall_s"] = state.mean_run_wall_s;
  j["active"] = runner_.active_campaign && runner_.active_campaign() == c.id;
  // A calibration's runs: the calibration runner grows and runs this campaign.
  const auto calibration = calibration::calibration_of_campaign(c);
  j["calibration_id"] = calibration ? json(*calibration) : json(nullptr);
  return j;
}

Response Api::list_campaigns(const Request& req) {
  no_query(req);
  json out = json::array();
  for (const auto& c : store_.list_campaigns()) out.push_back(campaign_json(c));
  return json_response(200, out);
}

Response Api::get_campaign(std::int64_t id) {
  const auto c = store_.get_campaign(id);
  if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
  json j = campaign_json(*c);
  j["spec"] = json::parse(c->spec_json, nullptr, false);
  j["metrics"] = summarise(j["spec"]).metrics;
  json events = json::array();
  const auto all = store_.list_events(id, 0, 100000);
  const std::size_t from = all.size() > 20 ? all.size() - 20 : 0;
  for (std::size_t i = from; i < all.size(); ++i) {
    events.push_back({{"ts", all[i].ts},
                      {"kind", all[i].kind},
                      {"message", all[i].message},
                      {"run_hash", all[i].run_hash ? json(*all[i].run_hash) : json(nullptr)}});
  }
  j["events"] = events;
  return json_response(200, j);
}

Response Api::create_campaign(const Request& req) {
  // The body first: httplib files a form-encoded body's fields among the query parameters.
  const json body = parse_json_body(req);
  no_query(req);
  if (!body.is_object())
    fail(422, "invalid_campaign", "the body must be a JSON object (a campaign file)");
  campaign::CampaignPlan plan;
  try {
    plan = campaign::load_campaign(body);
  } catch (const InputError& e) {
    fail(422, "invalid_campaign", e.what(), e.field());
  }
  if (const auto existing = find_same_campaign(store_, plan.spec)) {
    // The same file again: the campaign it made, not a second one (runs are shared anyway).
    json j = campaign_json(*store_.get_campaign(*existing));
    j["created"] = false;
    Response r = json_response(200, j);
    r.headers.emplace_back("Location", "/api/campaigns/" + std::to_string(*existing));
    return r;
  }
  std::int64_t id = 0;
  try {
    id = store_.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  } catch (const db::DbError& e) {
    if (e.is_busy() || e.is_full()) throw;
    fail(409, "conflict", std::string("the store refused the campaign: ") + e.what());
  }
  store_.add_event("campaign_created", std::to_string(plan.runs.size()) + " runs (API)", id);
  if (runner_.wake) runner_.wake();
  json j = campaign_json(*store_.get_campaign(id));
  j["created"] = true;
  Response r = json_response(201, j);
  r.headers.emplace_back("Location", "/api/campaigns/" + std::to_string(id));
  return r;
}

Response Api::cancel_campaign(const Request& req, std::int64_t id) {
  no_query(req);
  if (req.body.find_first_not_of(" \t\r\n") != std::string::npos) {
    const json body = parse_json_body(req);
    if (!body.is_object() || !body.empty())
      fail(422, "invalid_body", "cancel takes no body, or an empty JSON object {}");
  }
  const auto c = store_.get_campaign(id);
  if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
  if (c->status == db::CampaignStatus::done || c->status == db::CampaignStatus::failed ||
      c->status == db::CampaignStatus::cancelled)
    fail(409, "conflict",
         "campaign " + std::to_string(id) + " is already " + std::string(db::to_string(c->status)));
  const auto n = store_.cancel_campaign(id);
  store_.add_event("campaign_cancelled", std::to_string(n) + " queued runs cancelled (API)", id);
  if (runner_.wake) runner_.wake();
  json j = campaign_json(*store_.get_campaign(id));
  j["runs_cancelled"] = n;
  return json_response(200, j);
}

Response Api::campaign_runs(std::int64_t id) {
  const auto c = store_.get_campaign(id);
  if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
  auto s = summarise(json::parse(c->spec_json, nullptr, false));
  if (calibration::calibration_of_campaign(*c)) {
    // A calibration's campaign has no factor list: its points name the free parameters.
    std::set<std::string> names;
    for (const auto& link : store_.campaign_runs(id)) {
      const auto f = json::parse(link.factors_json, nullptr, false);
      if (f.is_object())
        for (auto it = f.begin(); it != f.end(); ++it) names.insert(it.key());
    }
    s.factors.assign(names.begin(), names.end());
  }
  std::map<PointKey, json> metrics;
  std::set<std::string> keys;
  for (const auto& row : store_.campaign_metrics(id)) {
    json& m = metrics[{row.point_index, row.replicate_kind, row.replicate_index}];
    if (m.is_null()) m = json::object();
    m[row.key] = number_or_null(row.value);
    keys.insert(row.key);
  }
  json runs = json::array();
  for (const auto& link : store_.campaign_runs(id)) {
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
      const auto rec = store_.get_run(link.run_hash);
      r["reason"] = rec ? rec->run.reason : "";
    }
    runs.push_back(std::move(r));
  }
  return json_response(200, {{"campaign_id", id},
                             {"factors", s.factors},
                             {"metric_keys", std::vector<std::string>(keys.begin(), keys.end())},
                             {"runs", runs}});
}

Response Api::campaign_sensitivity(std::int64_t id) {
  const auto c = store_.get_campaign(id);
  if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
  if (const auto cal = calibration::calibration_of_campaign(*c)) {
    // Its points are where the optimiser went, not a design: no sensitivity analysis.
    const std::string where = "/api/calibrations/" + std::to_string(*cal);
    return json_response(200,
                         {{"notes",
                           {"campaign " + std::to_string(id) + " holds the runs of calibration " +
                            std::to_string(*cal) + ": its result is at " + where}}});
  }
  return json_response(200, campaign::campaign_report(store_, id));
}

Response Api::campaign_csv(std::int64_t id) {
  const auto c = store_.get_campaign(id);
  if (!c) fail(404, "not_found", "no campaign with id " + std::to_string(id), "id");
  const json runs_body = json::parse(campaign_runs(id).body);
  std::vector<std::string> factors = runs_body["factors"];
  std::vector<std::string> metric_keys = runs_body["metric_keys"];
  std::ostringstream out;
  std::vector<std::string> header = {"point_index", "replicate_kind", "replicate_index", "run_hash",
                                     "status"};
  header.insert(header.end(), factors.begin(), factors.end());
  header.insert(header.end(), metric_keys.begin(), metric_keys.end());
  for (std::size_t i = 0; i < header.size(); ++i) out << (i ? "," : "") << csv_field(header[i]);
  out << "\r\n";
  for (const auto& r : runs_body["runs"]) {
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
  Response r;
  r.content_type = "text/csv; charset=utf-8; header=present";
  r.body = out.str();
  r.headers.emplace_back("Content-Disposition", "attachment; filename=\"campaign-" +
                                                    std::to_string(id) + "-results.csv\"");
  return r;
}

Response Api::get_run(const std::string& hash) {
  if (hash.size() != 64 || !is_lower_hex(hash))
    fail(400, "invalid_id",
         "a run id is the run's SHA-256 as 64 lowercase hex digits, got " + quote_for_message(hash),
         "hash");
  const auto rec = store_.get_run(hash);
  if (!rec) fail(404, "not_found", "no run with hash " + hash, "hash");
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
  for (const auto& [k, v] : rec->metrics) metrics[k] = number_or_null(v);
  json series = json::object();
  for (const auto& [k, text] : rec->series) series[k] = json::parse(text, nullptr, false);
  j["metrics"] = metrics;
  j["series"] = series;
  return json_response(200, j);
}

// What each spreading level is for, from the fidelity study (README "Accuracy against time"):
// a level whose OAT conclusions disagreed with the finest level's is not a default for
// sensitivity campaigns.
json preset_use(const std::string& name) {
  if (name == "spreading-smoke")
    return {{"sensitivity_default", false},
            {"note", "plumbing and CI only: E 2e6 Pa breaks the 1 % overlap criterion"}};
  if (name == "spreading-quick")
    return {{"sensitivity_default", false},
            {"note", "quick looks: its OAT conclusions disagreed with spreading-standard's in the "
                     "fidelity study (only the plate friction's lead on the bed held)"}};
  if (name == "spreading-standard")
    return {{"sensitivity_default", true},
            {"note", "the default for sensitivity campaigns: the fidelity study's finest level "
                     "(about 2.6 CPU-min a run)"}};
  if (name == "spreading-paper")
    return {{"sensitivity_default", false},
            {"note", "the reference scene (about 3e13 particle-steps: weeks of CPU)"}};
  return json::object();
}

Response Api::presets() {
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
  return json_response(200, {{"presets", list},
                             {"contact_params", params},
                             {"contacts", contacts},
                             {"designs", {"oat", "full_factorial", "lhs", "sobol", "morris"}}});
}

Response Api::health() {
  const auto campaigns = store_.list_campaigns();
  std::int64_t unfinished = 0;
  for (const auto& c : campaigns)
    if (c.status == db::CampaignStatus::queued || c.status == db::CampaignStatus::running)
      ++unfinished;
  const std::int64_t active = runner_.active_campaign ? runner_.active_campaign() : 0;
  const std::int64_t active_cal = runner_.active_calibration ? runner_.active_calibration() : 0;
  return json_response(200, {{"status", "ok"},
                             {"version", options_.version},
                             {"schema_version", db::Store::schema_version()},
                             {"campaigns", campaigns.size()},
                             {"unfinished_campaigns", unfinished},
                             {"active_campaign", active ? json(active) : json(nullptr)},
                             {"active_calibration", active_cal ? json(active_cal) : json(nullptr)},
                             {"workers", options_.workers},
                             {"auth_required", !options_.token.empty()},
                             {"uptime_s", unix_now() - started_at_}});
}

// ---------------------------------------------------------------- calibrations

json Api::calibration_summary(std::int64_t id, bool detail) {
  json j = calibration::calibration_json(store_, id, detail);
  j["active"] = runner_.active_calibration && runner_.active_calibration() == id;
  if (!detail) {
    j.erase("result");
    return j;
  }
  // What the dashboard draws against: the free parameters with their bounds and the targets,
  // named as in the result (parsed again from the stored file: the names are the parser's).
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
  // The CLI's --json keys at the top (null until the fit is done); the full result under
  // "result", whose history is the top-level "history" (which also grows during the fit).
  json& r = j["result"];
  for (const char* k : {"best", "residuals", "uncertainty", "identifiable"})
    j[k] = r.is_object() && r.contains(k) ? r[k] : json(nullptr);
  if (r.is_object()) r.erase("history");
  return j;
}

Response Api::list_calibrations(const Request& req) {
  no_query(req);
  json out = calibration::list_calibrations_json(store_);
  const std::int64_t active = runner_.active_calibration ? runner_.active_calibration() : 0;
  for (auto& c : out) c["active"] = active != 0 && c["id"].get<std::int64_t>() == active;
  return json_response(200, out);
}

Response Api::get_calibration(std::int64_t id) {
  if (!store_.get_calibration(id))
    fail(404, "not_found", "no calibration with id " + std::to_string(id), "id");
  return json_response(200, calibration_summary(id, true));
}

Response Api::create_calibration(const Request& req) {
  const json body = parse_json_body(req);
  no_query(req);
  if (!body.is_object())
    fail(422, "invalid_calibration", "the body must be a JSON object (a calibration file)");
  calibration::CalibrationSpec spec;
  calibration::Submitted sub;
  try {
    spec = calibration::parse_calibration_spec(body);
    // Checks what needs the store (a surrogate's campaign_id) before storing anything.
    sub = calibration::submit_calibration(store_, spec);
  } catch (const InputError& e) {
    fail(422, "invalid_calibration", e.what(), e.field());
  }
  if (sub.resumed) {
    // The same file again: that calibration. One that failed is tried again (as the CLI does).
    const auto c = store_.get_calibration(sub.id);
    if (c && c->status == db::CalibrationStatus::failed) {
      store_.set_calibration_status(sub.id, db::CalibrationStatus::queued,
                                    "submitted again after: " + c->reason);
      if (runner_.wake_calibrations) runner_.wake_calibrations();
    }
  } else {
    store_.add_event("calibration_created",
                     "calibration " + std::to_string(sub.id) + " \"" + spec.name + "\" (API)");
    if (runner_.wake_calibrations) runner_.wake_calibrations();
  }
  json j = calibration_summary(sub.id, false);
  j["created"] = !sub.resumed;
  Response r = json_response(sub.resumed ? 200 : 201, j);
  r.headers.emplace_back("Location", "/api/calibrations/" + std::to_string(sub.id));
  return r;
}

Response Api::cancel_calibration(const Request& req, std::int64_t id) {
  no_query(req);
  if (req.body.find_first_not_of(" \t\r\n") != std::string::npos) {
    const json body = parse_json_body(req);
    if (!body.is_object() || !body.empty())
      fail(422, "invalid_body", "cancel takes no body, or an empty JSON object {}");
  }
  const auto c = store_.get_calibration(id);
  if (!c) fail(404, "not_found", "no calibration with id " + std::to_string(id), "id");
  if (!calibration::cancel_calibration(store_, id))
    fail(409, "conflict",
         "calibration " + std::to_string(id) + " is already " +
             std::string(db::to_string(c->status)));
  store_.add_event("calibration_cancelled", "calibration " + std::to_string(id) + " (API)",
                   c->campaign_id);
  if (runner_.wake_calibrations) runner_.wake_calibrations();
  return json_response(200, calibration_summary(id, false));
}

Response Api::static_file(const Request& req) {
  // A query string means nothing to a file: browsers add them, so it is ignored here.
  const auto found = resolve_static(options_.static_dir, req.raw_target, req.path);
  if (found.refusal == StaticRefusal::bad_path)
    fail(400, "bad_path", "refused path " + quote_for_message(req.path) + ": " + found.reason);
  if (found.refusal == StaticRefusal::not_found)
    fail(404, "not_found", "no file at " + quote_for_message(req.path));
  // Revalidation by size and modification time: the Plotly bundle is not sent on every visit.
  std::error_code ec;
  const auto size = std::filesystem::file_size(found.file.path, ec);
  const auto mtime =
      std::filesystem::last_write_time(found.file.path, ec).time_since_epoch().count();
  const std::string etag = "\"" + std::to_string(size) + "-" + std::to_string(mtime) + "\"";
  if (req.header("if-none-match") == etag) {
    Response r;
    r.status = 304;
    r.content_type.clear();
    r.headers.emplace_back("ETag", etag);
    return r;
  }
  std::ifstream f(found.file.path, std::ios::binary);
  if (!f) fail(404, "not_found", "no file at " + quote_for_message(req.path));
  std::ostringstream buf;
  buf << f.rdbuf();
  Response r;
  r.content_type = found.file.content_type;
  r.body = buf.str();
  r.headers.emplace_back("ETag", etag);
  return r;
}

}  // namespace ss::api
