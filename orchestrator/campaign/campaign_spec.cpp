// Parsing and validation of the campaign file (campaign_spec.hpp); the design object is read
// by the design registry.
#include "orchestrator/campaign/campaign_spec.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "engine/scene.hpp"
#include "orchestrator/designs/registry.hpp"
#include "engine/util/sha256.hpp"

namespace ss::campaign {

namespace {

const std::vector<std::string> kContactChoices = {"po/po", "po/pl", "po/bl", "all"};

// Keys that identify a run rather than describe it: the replicates own them.
const std::set<std::string> kNotFactors = {"kind", "seed", "replicate", "contact"};

// "oat, full_factorial": the designs whose factors give these values.
std::string designs_taking(FactorValues values) {
  std::string names;
  for (const auto& d : designs())
    if (d.factor_values == values) names += (names.empty() ? "" : ", ") + d.name;
  return names;
}

std::string indexed(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

std::vector<std::string> split_dots(const std::string& path) {
  std::vector<std::string> parts;
  std::stringstream in(path);
  std::string part;
  while (std::getline(in, part, '.')) parts.push_back(part);
  return parts;
}

// The slot a non-contact factor writes, creating objects on the way; nullptr if a step on the
// way is not an object.
json* field_slot(json& scene, const std::string& param) {
  json* at = &scene;
  for (const auto& part : split_dots(param)) {
    if (!at->is_object()) return nullptr;
    at = &(*at)[part];
  }
  return at;
}

const json* find_field(const json& scene, const std::string& param) {
  const json* at = &scene;
  for (const auto& part : split_dots(param)) {
    if (!at->is_object() || !at->contains(part)) return nullptr;
    at = &(*at)[part];
  }
  return at;
}

// An integer field keeps its type, so a factor level never turns `3` into `3.0` (another hash).
void set_number(json& slot, double value) {
  if (slot.is_number_integer()) {
    slot = static_cast<std::int64_t>(std::llround(value));
  } else {
    slot = value;
  }
}

bool is_integer_field(const json& scene, const FactorSpec& f) {
  if (is_contact_param(f.param)) return false;
  const json* v = find_field(scene, f.param);
  return v && v->is_number_integer();
}

// Where in the file a parse_scene error on the base scene comes from.
std::string base_error_path(const std::string& base, const std::string& field,
                            const json* overrides, bool preset) {
  if (!preset) return field.empty() ? base + ".scene" : base + ".scene." + field;
  if (overrides && !field.empty() && overrides->contains(split_dots(field).front()))
    return base + ".overrides." + field;
  return base + ".preset";
}

}  // namespace

json parse_base_scene(const json& base, const std::string& path) {
  ObjectReader b(base, path);
  const bool has_preset = b.has("preset"), has_scene = b.has("scene");
  if (has_preset == has_scene) {
    throw InputError(b.path(), has_preset ? "give either preset (with overrides) or scene, not both"
                                          : "needs preset (with optional overrides) or scene");
  }
  json scene;
  const json* overrides = nullptr;
  if (has_scene) {
    scene = b.raw("scene");
    if (!scene.is_object()) throw InputError(b.path_of("scene"), "must be a JSON object (a scene)");
  } else {
    const std::string preset = b.string("preset");
    try {
      scene = preset_scene(preset);
    } catch (const InputError& e) {
      throw InputError(b.path_of("preset"), e.what());
    }
    if (b.has("overrides")) {
      overrides = &b.raw("overrides");
      if (!overrides->is_object())
        throw InputError(b.path_of("overrides"), "must be a JSON object");
      // RFC 7386 merge: nested objects (contact types, material) are merged key by key.
      scene.merge_patch(*overrides);
    }
  }
  b.finish();
  try {
    parse_scene(scene);
  } catch (const InputError& e) {
    throw InputError(base_error_path(path, e.field(), overrides, has_preset),
                     "the base scene is not valid: " + std::string(e.what()));
  }
  return scene;
}

namespace {

ReplicateSpec parse_replicates(ObjectReader r) {
  ReplicateSpec s;
  s.same_initial_state = static_cast<int>(r.integer_or("same_initial_state", 1, 1, 1000));
  s.new_generation = static_cast<int>(r.integer_or("new_generation", 0, 0, 1000));
  s.every_point = r.boolean_or("every_point", false);
  r.finish();
  return s;
}

LimitsSpec parse_limits(ObjectReader r) {
  LimitsSpec s;
  s.max_runs = static_cast<std::size_t>(r.integer_or("max_runs", 10000, 1, 10000000));
  parse_run_limits(r, s);
  r.finish();
  return s;
}

std::vector<std::string> parse_metrics(const json& m) {
  if (!m.is_array()) throw InputError("metrics", "must be an array of metric names");
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (std::size_t i = 0; i < m.size(); ++i) {
    if (!m[i].is_string() || m[i].get<std::string>().empty())
      throw InputError(indexed("metrics", i), "must be a non-empty string (a metric key)");
    const std::string key = m[i].get<std::string>();
    if (!seen.insert(key).second) throw InputError(indexed("metrics", i), "'" + key + "' twice");
    out.push_back(key);
  }
  return out;
}

}  // namespace

FactorSpec parse_factor(const json& factor, const std::string& path, const json& base) {
  ObjectReader f(factor, path);
  FactorSpec s;
  s.param = f.string("param");
  if (s.param.empty()) throw InputError(f.path_of("param"), "must not be empty");
  const std::string kind = base.value("kind", std::string());
  if (is_contact_param(s.param)) {
    if (!f.has("contact")) {
      throw InputError(f.path_of("contact"), "is required for " + s.param +
                                                 ": one of \"po/po\", \"po/pl\", \"po/bl\", "
                                                 "\"all\"");
    }
    s.contact = f.string("contact", kContactChoices);
    if (!base.contains("contact"))
      throw InputError(f.path_of("param"), "a " + kind + " scene has no contact parameters");
  } else {
    if (f.has("contact")) {
      throw InputError(f.path_of("contact"),
                       "applies only to surface_energy, sliding_friction, rolling_friction and "
                       "restitution, not to the scene field '" +
                           s.param + "'");
    }
    if (kNotFactors.count(split_dots(s.param).front())) {
      throw InputError(f.path_of("param"),
                       "'" + s.param +
                           "' cannot be a factor (seeds and replicates come from "
                           "`replicates`, contact parameters need `contact`)");
    }
    const json* v = find_field(base, s.param);
    if (v && !v->is_number())
      throw InputError(f.path_of("param"), "scene field '" + s.param + "' is not a number");
  }
  if (f.has("levels")) {
    s.levels = f.numbers("levels", 1, 10000, -1e300, 1e300);
    std::set<double> seen;
    for (std::size_t k = 0; k < s.levels.size(); ++k) {
      if (!seen.insert(s.levels[k]).second)
        throw InputError(indexed(f.path_of("levels"), k),
                         "level " + format_number(s.levels[k]) + " is given twice");
    }
  }
  if (f.has("bounds")) {
    const auto b = f.numbers("bounds", 2, 2, -1e300, 1e300);
    if (!(b[0] < b[1]))
      throw InputError(f.path_of("bounds"), "needs lo < hi, got [" + format_number(b[0]) + ", " +
                                                format_number(b[1]) + "]");
    s.bounds = std::array<double, 2>{b[0], b[1]};
  }
  if (s.levels.empty() && !s.bounds)
    throw InputError(f.path(), "needs levels (" + designs_taking(FactorValues::levels) +
                                   ") or bounds (" + designs_taking(FactorValues::bounds) + ")");
  f.finish();

  // An unknown scene field: parse_scene refuses the key; say so in the factor's words.
  if (!is_contact_param(s.param) && !find_field(base, s.param)) {
    const double probe = s.levels.empty() ? (*s.bounds)[0] : s.levels[0];
    try {
      parse_scene(apply_factor(base, s, probe));
    } catch (const InputError& e) {
      if (std::string(e.what()).find("unknown key") != std::string::npos)
        throw InputError(f.path_of("param"),
                         "unknown parameter '" + s.param + "' for a " + kind + " scene");
    }
  }
  return s;
}

void check_factor_value(const json& base, const FactorSpec& f, double value,
                        const std::string& path) {
  if (is_integer_field(base, f) && value != std::floor(value))
    throw InputError(path,
                     "scene field '" + f.param + "' is an integer, got " + format_number(value));
  try {
    parse_scene(apply_factor(base, f, value));
  } catch (const InputError& e) {
    throw InputError(path, "value " + format_number(value) +
                               " is refused by the scene: " + std::string(e.what()));
  }
}

bool factors_overlap(const FactorSpec& a, const FactorSpec& b) {
  if (a.param != b.param) return false;
  return a.contact == b.contact || a.contact == "all" || b.contact == "all";
}

void parse_run_limits(ObjectReader& r, LimitsSpec& s) {
  const double default_timeout = s.run_timeout_s;
  s.run_timeout_s = r.number_excl("run_timeout_s", 0, true, 1e7, false, &default_timeout);
  s.max_attempts = static_cast<int>(r.integer_or("max_attempts", 3, 1, 100));
  CheckpointPolicy& c = s.checkpoints;
  c.enabled = r.boolean_or("checkpoints", true);
  c.every_s = r.integer_or("checkpoint_every_s", 0, 1, 100000000);
  c.every_steps = r.integer_or("checkpoint_every_steps", 0, 1, 1000000000000LL);
  c.keep_last = r.boolean_or("keep_checkpoint", false);
}

bool is_contact_param(const std::string& param) {
  return std::find(kContactParams.begin(), kContactParams.end(), param) != kContactParams.end();
}

std::optional<double> base_value(const json& scene, const FactorSpec& f) {
  if (!is_contact_param(f.param)) {
    const json* v = find_field(scene, f.param);
    if (v && v->is_number()) return v->get<double>();
    return std::nullopt;
  }
  auto of_type = [&](const char* type) -> std::optional<double> {
    for (const char* key : {type, "all"}) {
      const json* v = find_field(scene, "contact");
      if (v && v->contains(key) && (*v)[key].is_object() && (*v)[key].contains(f.param) &&
          (*v)[key][f.param].is_number())
        return (*v)[key][f.param].get<double>();
    }
    return std::nullopt;
  };
  if (f.contact != "all") return of_type(f.contact.c_str());
  std::optional<double> common;
  for (const char* type : kContactTypes) {
    const auto v = of_type(type);
    if (!v || (common && *common != *v)) return std::nullopt;
    common = v;
  }
  return common;
}

json apply_factor(json scene, const FactorSpec& f, double value) {
  if (!is_contact_param(f.param)) {
    if (json* slot = field_slot(scene, f.param)) set_number(*slot, value);
    return scene;
  }
  std::vector<std::string> types;
  if (f.contact == "all") {
    types.assign(kContactTypes.begin(), kContactTypes.end());
  } else {
    types.push_back(f.contact);
  }
  for (const auto& t : types) set_number(scene["contact"][t][f.param], value);
  return scene;
}

CampaignSpec parse_campaign_spec(const json& j) {
  ObjectReader r(j, "");
  CampaignSpec s;
  s.name = r.string("name");
  if (s.name.empty() || s.name.size() > 200)
    throw InputError("name", "must be a non-empty string of at most 200 characters");
  // Names reach logs, file names and the dashboard: no control bytes (NUL, newline, ESC).
  for (unsigned char c : s.name)
    if (c < 0x20 || c == 0x7f)
      throw InputError("name", "must not contain control characters (byte " + std::to_string(c) +
                                   "); use printable text");
  s.base_scene = parse_base_scene(r.raw("base"), "base");
  s.design = parse_design_spec(r.object("design"));
  if (r.has("replicates")) s.replicates = parse_replicates(r.object("replicates"));
  if (r.has("metrics")) s.metrics = parse_metrics(r.raw("metrics"));
  if (r.has("limits")) s.limits = parse_limits(r.object("limits"));

  const json& factors = r.raw("factors");
  if (!factors.is_array() || factors.empty() || factors.size() > 64)
    throw InputError("factors", "must be an array of 1 to 64 factors");
  r.finish();

  const std::string& type = s.design.type;
  const DesignEntry& design_entry = design(type);
  const bool uses_levels = design_entry.factor_values == FactorValues::levels;
  for (std::size_t i = 0; i < factors.size(); ++i) {
    const std::string path = indexed("factors", i);
    FactorSpec f = parse_factor(factors[i], path, s.base_scene);
    for (std::size_t k = 0; k < s.factors.size(); ++k) {
      if (f.name() == s.factors[k].name())
        throw InputError(
            path, "varies " + f.name() + " again (as factors[" + std::to_string(k) + "] does)");
      // Outside oat, factors are set together: `all` and one of its types would overwrite.
      if (!design_entry.around_reference && factors_overlap(f, s.factors[k]))
        throw InputError(path, f.name() + " overlaps " + s.factors[k].name() + " (factors[" +
                                   std::to_string(k) + "]); only oat may vary both");
    }
    if (uses_levels && f.levels.empty())
      throw InputError(path + ".levels", "is required by the " + type + " design");
    if (!uses_levels && !f.bounds)
      throw InputError(path + ".bounds", "is required by the " + type + " design");
    if (design_entry.around_reference && !base_value(s.base_scene, f)) {
      throw InputError(path + ".param",
                       f.contact == "all"
                           ? type +
                                 " varies around the base scene's value, but its po/po, po/pl and "
                                 "po/bl values of " +
                                 f.param + " differ; vary each type separately"
                           : type +
                                 " varies around the base scene's value, and the base scene has "
                                 "none for " +
                                 f.name());
    }
    for (std::size_t k = 0; k < f.levels.size(); ++k)
      check_factor_value(s.base_scene, f, f.levels[k], indexed(path + ".levels", k));
    if (f.bounds) {
      for (std::size_t k = 0; k < 2; ++k)
        check_factor_value(s.base_scene, f, (*f.bounds)[k], indexed(path + ".bounds", k));
    }
    s.factors.push_back(std::move(f));
  }

  const auto& rep = s.replicates;
  if (!design_entry.around_reference && !rep.every_point &&
      (rep.same_initial_state > 1 || rep.new_generation > 0))
    throw InputError("replicates.every_point",
                     "a " + type +
                         " design has no reference point to replicate; set every_point "
                         "to true or drop the replicates");
  s.source = j;
  s.spec_hash = sha256_hex(j.dump());
  return s;
}

}  // namespace ss::campaign
