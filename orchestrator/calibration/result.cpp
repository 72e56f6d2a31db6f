// The calibration result as JSON: best point, residuals, uncertainty, identifiability, history.
#include "orchestrator/calibration/result.hpp"

#include <cmath>
#include "engine/util/json_number.hpp"

namespace ss::calibration {


json params_json(const CalibrationSpec& spec, const std::vector<double>& params) {
  json p = json::object();
  for (std::size_t i = 0; i < spec.free.size(); ++i) p[spec.free[i].name()] = params[i];
  return p;
}

json outputs_json(const CalibrationSpec& spec, const std::vector<double>& outputs) {
  json o = json::object();
  for (std::size_t k = 0; k < spec.targets.size(); ++k)
    o[spec.targets[k].name] = json_number_or_null(outputs[k]);
  return o;
}

namespace {

// {TARGET NAME: {"metric", "value", "sigma" | "weight", "scene", "replicate_std", ...}}
json targets_json(const CalibrationSpec& spec, const CalibrationResult& r) {
  json targets = json::object();
  for (std::size_t k = 0; k < spec.targets.size(); ++k) {
    const auto& t = spec.targets[k];
    json tj = {{"metric", t.metric}, {"value", t.value}};
    if (t.has_sigma) {
      tj["sigma"] = t.scale;
    } else {
      tj["weight"] = 1 / (t.scale * t.scale);
    }
    tj["scene"] = t.scene;
    tj["replicate_std"] = json_number_or_null(r.replicate_std[k]);
    tj["effective_sigma"] = r.effective_scale[k];
    tj["normalised_residual"] = json_number_or_null(r.residuals[k] / r.effective_scale[k]);
    targets[t.name] = tj;
  }
  return targets;
}

// "correlation", "covariance" and "identifiability" of the local analysis.
void add_local_analysis(json& j, const CalibrationSpec& spec, const LocalAnalysis& local) {
  const std::size_t d = spec.free.size();
  std::vector<std::string> names;
  json share = json::object();
  for (std::size_t i = 0; i < d; ++i) {
    names.push_back(spec.free[i].name());
    share[names.back()] = local.null_share[static_cast<Eigen::Index>(i)];
  }
  json corr = json::array(), cov = json::array(), dirs = json::array(), sv = json::array();
  for (std::size_t i = 0; i < d; ++i) {
    json crow = json::array(), vrow = json::array(), drow = json::array();
    for (std::size_t k = 0; k < d; ++k) {
      const auto ii = static_cast<Eigen::Index>(i), kk = static_cast<Eigen::Index>(k);
      crow.push_back(json_number_or_null(local.correlation(ii, kk)));
      vrow.push_back(local.covariance(ii, kk));
      drow.push_back(local.directions(kk, ii));  // direction i, over the parameters
    }
    corr.push_back(crow);
    cov.push_back(vrow);
    dirs.push_back(drow);
    sv.push_back(local.singular_values[static_cast<Eigen::Index>(i)]);
  }
  j["correlation"] = {{"factors", names}, {"matrix", corr}};
  j["covariance"] = {{"factors", names}, {"matrix", cov}};
  j["identifiability"] = {{"singular_values", sv},
                          {"directions", dirs},
                          {"threshold", spec.analysis.identifiability_threshold},
                          {"cutoff", local.cutoff},
                          {"null_share", share},
                          {"null_share_limit", kNullShareLimit}};
}

json history_json(const CalibrationSpec& spec, const std::vector<Evaluation>& history) {
  json hist = json::array();
  for (const auto& e : history) {
    hist.push_back({{"seq", e.seq},
                    {"phase", e.phase},
                    {"params", params_json(spec, e.params)},
                    {"outputs", outputs_json(spec, e.outputs)},
                    {"misfit", json_number_or_null(e.misfit)},
                    {"replicate", e.replicate}});
  }
  return hist;
}

}  // namespace

json CalibrationResult::to_json(const CalibrationSpec& spec) const {
  json j;
  j["status"] = "done";
  j["method"] = {{"type", spec.method.type}, {"algorithm", spec.method.algorithm}};
  json bestj = json::object(), unc = json::object(), ident = json::object();
  for (std::size_t i = 0; i < spec.free.size(); ++i) {
    const auto& n = spec.free[i].name();
    const auto ii = static_cast<Eigen::Index>(i);
    bestj[n] = best[i];
    unc[n] = json_number_or_null(local.std[ii]);
    ident[n] = static_cast<bool>(local.identifiable[i]);
  }
  j["best"] = bestj;
  j["residuals"] = outputs_json(spec, residuals);
  j["uncertainty"] = unc;
  j["identifiable"] = ident;
  j["evaluations"] = history.size();
  j["misfit"] = json_number_or_null(misfit);
  j["outputs"] = outputs_json(spec, outputs);
  j["targets"] = targets_json(spec, *this);
  add_local_analysis(j, spec, local);
  j["chi2"] = local.chi2;
  j["dof"] = local.dof;
  j["variance_factor"] = local.variance_factor;
  j["stop_reason"] = stop_reason;
  j["notes"] = notes;
  j["history"] = history_json(spec, history);
  return j;
}

}  // namespace ss::calibration
