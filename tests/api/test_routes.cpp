// The route table (api/routes.cpp) and the router that dispatches from it: every row is
// consistent with its pattern, no path matches two patterns, the OpenAPI document written from
// the table resolves every reference, the router answers OPTIONS/405 and orders its refusals as
// the API documents, and what the API says of the designs is the design registry's table.
// In-process, on a temporary store.
#include <gtest/gtest.h>

#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "api/api.hpp"
#include "api/openapi.hpp"
#include "api/routes.hpp"
#include "db/store.hpp"
#include "orchestrator/designs/registry.hpp"
#include "tests/temp_dir.hpp"

namespace {

using nlohmann::json;
using ss::api::Route;

std::vector<std::string> segments(const std::string& path) {
  std::vector<std::string> out;
  std::string part;
  for (char c : path.substr(1)) {
    if (c == '/') {
      out.push_back(part);
      part.clear();
    } else {
      part += c;
    }
  }
  out.push_back(part);
  return out;
}

bool is_placeholder(const std::string& segment) {
  return segment.size() > 2 && segment.front() == '{' && segment.back() == '}';
}

// Follows "#/a/b/c" from the document's root; null if it leads nowhere.
const json* resolve(const json& doc, const std::string& ref) {
  if (ref.rfind("#/", 0) != 0) return nullptr;
  const json* at = &doc;
  for (const auto& key : segments(ref.substr(1))) {
    if (!at->is_object() || !at->contains(key)) return nullptr;
    at = &(*at)[key];
  }
  return at;
}

void collect_refs(const json& j, std::vector<std::string>& out) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.key() == "$ref" && it->is_string()) out.push_back(*it);
      collect_refs(*it, out);
    }
  } else if (j.is_array()) {
    for (const auto& v : j) collect_refs(v, out);
  }
}

struct InProcessApi {
  ss::testing::TempDir dir{"ss-api-routes"};
  ss::db::Store store{dir.file("store.db")};
  ss::api::Api api{{}, store, {}};

  ss::api::Response call(const std::string& method, const std::string& path,
                         std::multimap<std::string, std::string> query = {},
                         const std::string& body = "", const std::string& content_type = "") {
    ss::api::Request req;
    req.method = method;
    req.path = path;
    req.raw_target = path;
    req.query = std::move(query);
    req.body = body;
    if (!content_type.empty()) req.headers["content-type"] = content_type;
    return api.handle(req);
  }
};

std::string header(const ss::api::Response& r, const std::string& name) {
  for (const auto& [k, v] : r.headers)
    if (k == name) return v;
  return "";
}

std::string error_code(const ss::api::Response& r) {
  const auto j = json::parse(r.body, nullptr, false);
  return j.is_object() && j.contains("error") ? j["error"].value("code", "") : "";
}

}  // namespace

TEST(RouteTable, EveryRowAgreesWithItsPattern) {
  std::set<std::pair<std::string, std::string>> seen;
  for (const Route& r : ss::api::route_table()) {
    const std::string where = std::string(r.method) + " " + r.path;
    EXPECT_TRUE(std::string(r.method) == "GET" || std::string(r.method) == "POST") << where;
    EXPECT_TRUE(seen.insert({r.method, r.path}).second) << where << " is listed twice";
    EXPECT_NE(r.handler, nullptr) << where;
    EXPECT_GT(std::string(r.summary).size(), 5u) << where;
    EXPECT_FALSE(r.answers.empty()) << where;
    std::vector<std::string> placeholders;
    for (const auto& s : segments(r.path))
      if (is_placeholder(s)) placeholders.push_back(s.substr(1, s.size() - 2));
    ASSERT_EQ(placeholders.size(), r.path_params.size()) << where;
    for (std::size_t i = 0; i < placeholders.size(); ++i)
      EXPECT_EQ(placeholders[i], r.path_params[i].name) << where;
    EXPECT_EQ(r.body == ss::api::Body::json_file, std::string(r.request_schema).size() > 0)
        << where << ": a file body names its schema, no other body does";
  }
}

TEST(RouteTable, NoPathMatchesTwoPatterns) {
  // Two patterns overlap when they have as many segments and every position is equal or a
  // placeholder in either.
  std::set<std::string> patterns;
  for (const Route& r : ss::api::route_table()) patterns.insert(r.path);
  for (const auto& a : patterns) {
    for (const auto& b : patterns) {
      if (a >= b) continue;
      const auto sa = segments(a), sb = segments(b);
      bool overlap = sa.size() == sb.size();
      for (std::size_t i = 0; overlap && i < sa.size(); ++i)
        overlap = sa[i] == sb[i] || is_placeholder(sa[i]) || is_placeholder(sb[i]);
      EXPECT_FALSE(overlap) << a << " and " << b << " match the same paths";
    }
  }
}

TEST(RouteTable, DocumentHasEveryRouteAndResolvesEveryReference) {
  const json doc = ss::api::openapi_document("9.9.9");
  EXPECT_EQ(doc["info"]["version"], "9.9.9");
  std::size_t operations = 0;
  for (auto p = doc["paths"].begin(); p != doc["paths"].end(); ++p) operations += p->size();
  EXPECT_EQ(operations, ss::api::route_table().size());
  for (const Route& r : ss::api::route_table()) {
    std::string method = r.method;
    for (auto& c : method) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    ASSERT_TRUE(doc["paths"].contains(r.path)) << r.path;
    ASSERT_TRUE(doc["paths"][r.path].contains(method)) << r.method << " " << r.path;
    const json& op = doc["paths"][r.path][method];
    EXPECT_EQ(op["summary"], r.summary);
    EXPECT_EQ(op["responses"].size(), r.answers.size() + r.refusals.size()) << r.path;
    // A POST is refused without the token on a server that has one: the document says so.
    EXPECT_EQ(op.contains("security"), std::string(r.method) == "POST") << r.path;
  }
  std::vector<std::string> refs;
  collect_refs(doc, refs);
  EXPECT_GT(refs.size(), 40u);
  for (const auto& ref : refs) EXPECT_NE(resolve(doc, ref), nullptr) << ref << " leads nowhere";
}

TEST(Router, OptionsAndWrongMethodsListTheMethodsOfThePath) {
  InProcessApi api;
  const auto options = api.call("OPTIONS", "/api/campaigns");
  EXPECT_EQ(options.status, 204);
  EXPECT_EQ(header(options, "Allow"), "GET, HEAD, POST, OPTIONS");
  const auto put = api.call("PUT", "/api/campaigns");
  EXPECT_EQ(put.status, 405);
  EXPECT_EQ(header(put, "Allow"), "GET, HEAD, POST");
  const auto get_cancel = api.call("GET", "/api/calibrations/7/cancel");
  EXPECT_EQ(get_cancel.status, 405);
  EXPECT_EQ(header(get_cancel, "Allow"), "POST");
  EXPECT_EQ(api.call("HEAD", "/api/health").status, 200);
  EXPECT_EQ(error_code(api.call("GET", "/api/campaigns/1/nothing")), "not_found");
  EXPECT_EQ(error_code(api.call("GET", "/api/campaigns/")), "not_found");
  EXPECT_EQ(error_code(api.call("GET", "/api/runs/a/b")), "not_found");
}

TEST(Router, RefusalsComeInTheDocumentedOrder) {
  InProcessApi api;
  const std::multimap<std::string, std::string> x = {{"x", "1"}};
  // A path id before the query.
  EXPECT_EQ(error_code(api.call("GET", "/api/campaigns/abc", x)), "invalid_id");
  // A file body before the query: httplib files form fields among the query parameters.
  EXPECT_EQ(
      error_code(api.call("POST", "/api/campaigns", x, "x=1", "application/x-www-form-urlencoded")),
      "unsupported_media_type");
  // The query before a run hash, and before a cancel's body.
  EXPECT_EQ(error_code(api.call("GET", "/api/runs/not-a-hash", x)), "unknown_parameter");
  EXPECT_EQ(error_code(api.call("POST", "/api/campaigns/1/cancel", x, "{", "application/json")),
            "unknown_parameter");
  EXPECT_EQ(error_code(api.call("POST", "/api/campaigns/1/cancel", {}, "{", "application/json")),
            "malformed_json");
  // Then the handler: the campaign does not exist.
  EXPECT_EQ(error_code(api.call("POST", "/api/campaigns/1/cancel", {}, "{}", "application/json")),
            "not_found");
  const auto hash = api.call("GET", "/api/runs/" + std::string(64, 'A'));
  EXPECT_EQ(hash.status, 400);
  EXPECT_EQ(json::parse(hash.body)["error"]["field"], "hash");
}

// GET /api/designs against the registry's own table, entry by entry and field by field.
TEST(DesignsRoute, AnswersTheRegistrysTable) {
  namespace campaign = ss::campaign;
  InProcessApi api;
  const auto r = api.call("GET", "/api/designs");
  ASSERT_EQ(r.status, 200) << r.body;
  const json got = json::parse(r.body);
  const auto& table = campaign::designs();
  ASSERT_TRUE(got.is_array());
  ASSERT_EQ(got.size(), table.size());
  for (std::size_t i = 0; i < table.size(); ++i) {
    const campaign::DesignEntry& d = table[i];
    const json& g = got[i];
    SCOPED_TRACE(d.name);
    EXPECT_EQ(g["name"], d.name);
    EXPECT_EQ(g["name"], campaign::design_names()[i]);
    EXPECT_EQ(g["factors"],
              d.factor_values == campaign::FactorValues::levels ? "levels" : "bounds");
    EXPECT_EQ(g["around_reference"], d.around_reference);
    EXPECT_EQ(g["report_section"], d.report_section);
    EXPECT_EQ(g["plots"].get<std::vector<std::string>>(), d.plots);
    ASSERT_EQ(g["fields"].size(), d.fields.size());
    for (std::size_t k = 0; k < d.fields.size(); ++k) {
      const campaign::DesignField& f = d.fields[k];
      const json& gf = g["fields"][k];
      EXPECT_EQ(gf["name"], f.name);
      EXPECT_EQ(gf["label"], f.label);
      EXPECT_EQ(gf["min"], f.min);
      EXPECT_EQ(gf["max"], f.max);
      EXPECT_EQ(gf.contains("default"), f.fallback.has_value()) << f.name;
      if (f.fallback) {
        EXPECT_EQ(gf["default"], *f.fallback);
      }
      EXPECT_EQ(gf.value("required", false), !f.fallback.has_value()) << f.name;
      EXPECT_EQ(gf.contains("suggested"), f.suggested.has_value()) << f.name;
      if (f.suggested) {
        EXPECT_EQ(gf["suggested"], *f.suggested);
      }
      EXPECT_EQ(gf.value("even", false), f.even_reason != nullptr) << f.name;
    }
  }
}

// The design object the dashboard's form starts with (each field at its suggested value, else
// its default) is one a campaign file may hold; one outside a field's range is refused.
TEST(DesignsRoute, TheFormsStartingValuesAreAccepted) {
  namespace campaign = ss::campaign;
  InProcessApi api;
  for (const json& d : json::parse(api.call("GET", "/api/designs").body)) {
    SCOPED_TRACE(d["name"].get<std::string>());
    json object = {{"type", d["name"]}};
    for (const json& f : d["fields"]) {
      ASSERT_TRUE(f.contains("suggested") || f.contains("default")) << f.dump();
      object[f["name"].get<std::string>()] =
          f.contains("suggested") ? f["suggested"] : f["default"];
    }
    EXPECT_NO_THROW(campaign::parse_design_spec(ss::ObjectReader(object, "design")));
    for (const json& f : d["fields"]) {
      json below = object;
      below[f["name"].get<std::string>()] = f["min"].get<long long>() - 1;
      EXPECT_THROW(campaign::parse_design_spec(ss::ObjectReader(below, "design")), ss::InputError)
          << f["name"];
    }
  }
}

// The other places the API names the designs read the same table: the presets' list and the
// campaign file's design object in the OpenAPI document.
TEST(DesignsRoute, PresetsAndTheDocumentListTheRegistrysDesigns) {
  namespace campaign = ss::campaign;
  InProcessApi api;
  const json presets = json::parse(api.call("GET", "/api/presets").body);
  EXPECT_EQ(presets["designs"].get<std::vector<std::string>>(), campaign::design_names());
  const json doc = ss::api::openapi_document("9.9.9");
  const json& design =
      doc["components"]["schemas"]["CampaignFile"]["properties"]["design"]["properties"];
  EXPECT_EQ(design["type"]["enum"].get<std::vector<std::string>>(), campaign::design_names());
  for (const auto& d : campaign::designs())
    for (const auto& f : d.fields) EXPECT_EQ(design[f.name]["type"], "integer") << f.name;
  ASSERT_TRUE(doc["paths"].contains("/api/designs"));
  EXPECT_EQ(doc["paths"]["/api/designs"].size(), 1u);  // GET only
}
