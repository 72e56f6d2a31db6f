// Parsing and validation of the calibration file (calibration_spec.hpp).
#include "orchestrator/calibration/calibration_spec.hpp"

#include <algorithm>
#include <map>

#include "engine/scene.hpp"
#include "engine/util/sha256.hpp"

namespace ss::calibration {

namespace {

constexpr long long kMaxSeed = 1LL << 53;

std::string indexed(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

// A target's own scene: {"preset", "overrides"} like a campaign's base, or a whole scene.
json parse_target_scene(const json& j, const std::string& path) {
  if (!j.is_object()) throw InputError(path, "must be {\"preset\": NAME, ...} or a whole scene");
  if (j.contains("preset")) return campaign::parse_base_scene(j, path);
  try {
    parse_scene(j);
  } catch (const InputError& e) {
    throw InputError(e.field().empty() ? path : path + "." + e.field(),
                     "the target's scene is not valid: " + std::string(e.what()));
  }
  return j;
}

// Integer scene fields (counts, steps) are not continuous: an optimiser cannot move them.
bool is_integer_field(const json& scene, const campaign::FactorSpec& f) {
  if (campaign::is_contact_param(f.param)) return false;
  std::string pointer = "/" + f.param;
  std::replace(pointer.begin(), pointer.end(), '.', '/');
  const json::json_pointer p(pointer);
  return scene.contains(p) && scene.at(p).is_number_integer();
}

FreeParam parse_free(const json& j, const std::string& path, const std::vector<json>& scenes,
                     std::vector<std::vector<std::size_t>>& scene_params, std::size_t index) {
  if (!j.is_object()) throw InputError(path, "must be an object {param, contact, bounds, start}");
  json factor = j;
  std::optional<double> start;
  if (factor.contains("start")) {
    start = check_number(factor["start"], path + ".start", -1e300, 1e300);
    factor.erase("start");
  }
  if (factor.contains("levels"))
    throw InputError(path + ".levels",
                     "a calibration moves a parameter within bounds; give bounds, not levels");
  if (!factor.contains("bounds")) throw InputError(path + ".bounds", "is required: [lo, hi]");

  FreeParam fp;
  std::optional<InputError> not_here;
  std::vector<std::size_t> applies;
  for (std::size_t s = 0; s < scenes.size(); ++s) {
    try {
      fp.factor = campaign::parse_factor(factor, path, scenes[s]);
      applies.push_back(s);
    } catch (const InputError& e) {
      // A parameter the scene does not have: another target's scene may have it.
      if (e.field() != path + ".param") throw;
      if (!not_here) not_here = e;
    }
  }
  if (applies.empty()) {
    if (scenes.size() == 1) throw *not_here;
    throw InputError(not_here->field(),
                     std::string(not_here->what()).substr(not_here->field().size() + 2) +
                         " (nor in any other target's scene)");
  }
  fp.lo = (*fp.factor.bounds)[0];
  fp.hi = (*fp.factor.bounds)[1];
  if (start && (*start < fp.lo || *start > fp.hi))
    throw InputError(path + ".start", "must lie within bounds [" + format_number(fp.lo) + ", " +
                                          format_number(fp.hi) + "], got " + format_number(*start));
  fp.start = start;
  for (std::size_t s : applies) {
    if (is_integer_field(scenes[s], fp.factor))
      throw InputError(path + ".param",
                       "scene field '" + fp.factor.param +
                           "' is an integer in the scene, and a calibration moves a continuous "
                           "value (write it as a decimal, e.g. 0.0, if it is one)");
    campaign::check_factor_value(scenes[s], fp.factor, fp.lo, path + ".bounds[0]");
    campaign::check_factor_value(scenes[s], fp.factor, fp.hi, path + ".bounds[1]");
    if (start) campaign::check_factor_value(scenes[s], fp.factor, *start, path + ".start");
    scene_params[s].push_back(index);
  }
  return fp;
}

Target parse_target(const json& j, const std::string& path, const std::optional<json>& base,
                    std::vector<json>& scenes) {
  if (!j.is_object()) throw InputError(path, "must be an object {metric, value, sigma|weight}");
  ObjectReader t(j, path);
  Target target;
  target.metric = t.string("metric");
  if (target.metric.empty()) throw InputError(t.path_of("metric"), "must not be empty");
  if (t.has("name")) {
    target.name = t.string("name");
    if (target.name.empty()) throw InputError(t.path_of("name"), "must not be empty");
  }
  target.value = t.number("value", -1e300, 1e300);
  const bool sigma = t.has("sigma"), weight = t.has("weight");
  if (sigma == weight)
    throw InputError(path, sigma ? "give sigma or weight, not both"
                                 : "needs sigma (the target's uncertainty) or weight");
  if (sigma) {
    target.scale = t.number_excl("sigma", 0, true, 1e300, false);
  } else {
    target.scale = 1 / std::sqrt(t.number_excl("weight", 0, true, 1e300, false));
    target.has_sigma = false;
  }
  json scene;
  if (t.has("scene")) {
    scene = parse_target_scene(t.raw("scene"), t.path_of("scene"));
  } else if (base) {
    scene = *base;
  } else {
    throw InputError(t.path_of("scene"), "is required: the file has no base scene");
  }
  t.finish();
  const auto found = std::find(scenes.begin(), scenes.end(), scene);
  target.scene = static_cast<std::size_t>(found - scenes.begin());
  if (found == scenes.end()) scenes.push_back(std::move(scene));
  return target;
}

SurrogateSpec parse_surrogate(ObjectReader r) {
  SurrogateSpec s;
  s.model = r.string_or("model", "gp", {"gp", "quadratic"});
  s.kernel = r.string_or("kernel", "matern52", {"matern52", "squared_exponential"});
  if (r.has("campaign_id")) s.campaign_id = r.integer("campaign_id", 1, kMaxSeed);
  s.initial_points = static_cast<std::size_t>(r.integer_or("initial_points", 0, 2, 100000));
  s.patience = static_cast<std::size_t>(r.integer_or("patience", 2, 1, 1000));
  r.finish();
  return s;
}

MethodSpec parse_method(ObjectReader m, std::size_t dim) {
  MethodSpec s;
  s.type = m.string("type", {"direct", "surrogate"});
  std::vector<std::string> algorithms = kLocalAlgorithms;
  algorithms.insert(algorithms.end(), kGlobalAlgorithms.begin(), kGlobalAlgorithms.end());
  s.algorithm = m.string_or("algorithm", "bobyqa", algorithms);
  s.max_evaluations = static_cast<std::size_t>(m.integer_or("max_evaluations", 100, 1, 1000000));
  s.starts = static_cast<std::size_t>(m.integer_or("starts", 1, 1, 64));
  if (s.starts > 1 && (is_global_algorithm(s.algorithm) || s.type == "surrogate"))
    throw InputError(m.path_of("starts"),
                     "only the direct method with a local algorithm (bobyqa, cobyla, "
                     "neldermead, sbplx) takes several starts");
  s.seed = static_cast<std::uint64_t>(m.integer_or("seed", 0, 0, kMaxSeed));
  const double default_xtol = s.xtol;
  s.xtol = m.number_excl("xtol", 0, true, 1, false, &default_xtol);
  if (m.has("surrogate")) {
    if (s.type != "surrogate")
      throw InputError(m.path_of("surrogate"), "applies only to \"type\": \"surrogate\"");
    s.surrogate = parse_surrogate(m.object("surrogate"));
  }
  m.finish();
  if (s.type == "surrogate") {
    auto& sur = s.surrogate;
    const std::size_t quadratic_terms = (dim + 1) * (dim + 2) / 2;
    if (sur.initial_points == 0 && !sur.campaign_id)
      sur.initial_points = std::max(4 * dim + 2, quadratic_terms + 2);
    if (sur.model == "quadratic" && sur.initial_points > 0 && sur.initial_points < quadratic_terms)
      throw InputError(m.path_of("surrogate") + ".initial_points",
                       "a quadratic surface in " + std::to_string(dim) +
                           " parameters needs at "
                           "least " +
                           std::to_string(quadratic_terms) + " points, got " +
                           std::to_string(sur.initial_points));
    if (s.max_evaluations <= sur.initial_points)
      throw InputError(m.path_of("max_evaluations"),
                       "must exceed surrogate.initial_points (" +
                           std::to_string(sur.initial_points) +
                           ") to leave evaluations for confirmation runs");
  }
  return s;
}

AnalysisSpec parse_analysis(ObjectReader r) {
  AnalysisSpec s;
  const double default_step = s.fd_step;
  s.fd_step = r.number_excl("fd_step", 0, true, 0.5, false, &default_step);
  s.replicates = static_cast<int>(r.integer_or("replicates", 2, 0, 100));
  const double default_threshold = s.identifiability_threshold;
  s.identifiability_threshold =
      r.number_excl("identifiability_threshold", 0, true, 1, true, &default_threshold);
  r.finish();
  return s;
}

campaign::LimitsSpec parse_limits(ObjectReader r) {
  campaign::LimitsSpec s;
  campaign::parse_run_limits(r, s);
  r.finish();
  return s;
}

}  // namespace

bool is_global_algorithm(const std::string& name) {
  return std::find(kGlobalAlgorithms.begin(), kGlobalAlgorithms.end(), name) !=
         kGlobalAlgorithms.end();
}

CalibrationSpec parse_calibration_spec(const json& j) {
  if (!j.is_object()) throw InputError("", "a calibration file is a JSON object");
  ObjectReader r(j, "");
  CalibrationSpec s;
  s.name = r.string("name");
  if (s.name.empty() || s.name.size() > 200)
    throw InputError("name", "must be a non-empty string of at most 200 characters");
  std::optional<json> base;
  if (r.has("base")) base = campaign::parse_base_scene(r.raw("base"), "base");

  const json& targets = r.raw("targets");
  if (!targets.is_array() || targets.empty() || targets.size() > 64)
    throw InputError("targets", "must be an array of 1 to 64 targets");
  std::map<std::string, int> metric_uses;
  for (std::size_t i = 0; i < targets.size(); ++i) {
    s.targets.push_back(parse_target(targets[i], indexed("targets", i), base, s.scenes));
    ++metric_uses[s.targets.back().metric];
  }
  for (std::size_t i = 0; i < s.targets.size(); ++i) {
    auto& t = s.targets[i];
    if (t.name.empty()) t.name = metric_uses[t.metric] > 1 ? indexed(t.metric, i) : t.metric;
    for (std::size_t k = 0; k < i; ++k) {
      if (s.targets[k].name == t.name)
        throw InputError(indexed("targets", i),
                         "is named '" + t.name + "' like targets[" + std::to_string(k) + "]");
    }
  }

  const json& free = r.raw("free");
  if (!free.is_array() || free.empty() || free.size() > 32)
    throw InputError("free", "must be an array of 1 to 32 free parameters");
  s.scene_params.resize(s.scenes.size());
  for (std::size_t i = 0; i < free.size(); ++i) {
    const std::string path = indexed("free", i);
    FreeParam fp = parse_free(free[i], path, s.scenes, s.scene_params, i);
    for (std::size_t k = 0; k < s.free.size(); ++k) {
      if (campaign::factors_overlap(fp.factor, s.free[k].factor))
        throw InputError(path, fp.name() + " sets what free[" + std::to_string(k) + "] (" +
                                   s.free[k].name() + ") sets");
    }
    s.free.push_back(std::move(fp));
  }

  s.method = parse_method(r.object("method"), s.free.size());
  if (r.has("analysis")) s.analysis = parse_analysis(r.object("analysis"));
  if (r.has("limits")) s.limits = parse_limits(r.object("limits"));
  r.finish();

  // Replicates replay a scene from its initial state with `replicate` = base + k.
  for (std::size_t sc = 0; sc < s.scenes.size() && s.analysis.replicates > 0; ++sc) {
    json rep = s.scenes[sc];
    rep["replicate"] = rep.value("replicate", std::int64_t{0}) + s.analysis.replicates;
    try {
      parse_scene(rep);
    } catch (const InputError& e) {
      throw InputError("analysis.replicates",
                       "a target scene refuses its replicates: " + std::string(e.what()));
    }
  }
  s.source = j;
  s.spec_hash = sha256_hex(j.dump());
  return s;
}

}  // namespace ss::calibration
