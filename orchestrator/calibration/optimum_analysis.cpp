// The analysis at the fit's optimum: central differences (one-sided at a bound) for the
// Jacobian and replicates of the best point for the noise, evaluated as one batch; then the
// residuals, the effective sigmas and the local analysis (identifiability.hpp).
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "orchestrator/calibration/fit_history.hpp"

namespace ss::calibration {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The batch: for each parameter its up and down points (width[i] apart), then the replicates.
std::vector<Evaluation> evaluate_around(FitHistory& h, const std::vector<double>& best_u,
                                        std::vector<double>& width) {
  const auto& a = h.spec().analysis;
  std::vector<EvalRequest> batch;
  std::vector<std::string> phases;
  width.resize(h.dim());
  for (std::size_t i = 0; i < h.dim(); ++i) {
    auto up = best_u, down = best_u;
    up[i] = std::min(1.0, best_u[i] + a.fd_step);
    down[i] = std::max(0.0, best_u[i] - a.fd_step);
    width[i] = up[i] - down[i];
    batch.push_back({up, 0});
    batch.push_back({down, 0});
    phases.insert(phases.end(), 2, "sensitivity");
  }
  for (int k = 1; k <= a.replicates; ++k) {
    batch.push_back({best_u, k});
    phases.push_back("replicate");
  }
  return h.evaluate(batch, phases);
}

// Sample variance of target k over the best point and its replicates (evals from 2 d on).
double replicate_variance(const Evaluation& best, const std::vector<Evaluation>& evals,
                          std::size_t first_replicate, std::size_t k) {
  std::vector<double> values = {best.outputs[k]};
  for (std::size_t e = first_replicate; e < evals.size(); ++e)
    values.push_back(evals[e].outputs[k]);
  double mean = 0;
  for (double v : values) mean += v;
  mean /= static_cast<double>(values.size());
  double var = 0;
  for (double v : values) var += (v - mean) * (v - mean);
  return var / static_cast<double>(values.size() - 1);
}

}  // namespace

CalibrationResult analyse_optimum(FitHistory& h) {
  const auto bi = h.best_index();
  if (bi == std::string::npos)
    throw std::runtime_error("every evaluation of the fit failed; see the runs' reasons");
  const auto& spec = h.spec();
  const std::vector<double> best_u = h.units()[bi];
  const Evaluation best = h.entries()[bi];
  const auto& a = spec.analysis;
  const std::size_t nt = spec.targets.size(), d = h.dim();
  std::vector<double> width;
  const auto evals = evaluate_around(h, best_u, width);

  auto& result = h.result();
  result.best = best.params;
  result.outputs = best.outputs;
  result.misfit = best.misfit;
  result.residuals.resize(nt);
  result.replicate_std.assign(nt, kNaN);
  result.effective_scale.resize(nt);
  Eigen::VectorXd r(static_cast<Eigen::Index>(nt));
  double noise_norm2 = 0;
  for (std::size_t k = 0; k < nt; ++k) {
    result.residuals[k] = best.outputs[k] - spec.targets[k].value;
    double var = 0;
    if (a.replicates > 0) {
      var = replicate_variance(best, evals, 2 * d, k);
      if (std::isfinite(var)) {
        result.replicate_std[k] = std::sqrt(var);
      } else {
        var = 0;
        result.notes.push_back(spec.targets[k].name +
                               ": a replicate run failed; its noise is "
                               "not in the uncertainty");
      }
    }
    const double sc = spec.targets[k].scale;
    result.effective_scale[k] = std::sqrt(sc * sc + var);
    r[static_cast<Eigen::Index>(k)] = result.residuals[k] / result.effective_scale[k];
    // A central difference of width w carries sqrt(2 var) / w of noise.
    const double e =
        std::sqrt(2 * var) / std::max(a.fd_step, 1e-12) / 2 / result.effective_scale[k];
    noise_norm2 += e * e;
  }
  Eigen::MatrixXd jac(static_cast<Eigen::Index>(nt), static_cast<Eigen::Index>(d));
  Eigen::VectorXd span(static_cast<Eigen::Index>(d));
  for (std::size_t i = 0; i < d; ++i) {
    span[static_cast<Eigen::Index>(i)] = spec.free[i].hi - spec.free[i].lo;
    bool failed = false;
    for (std::size_t k = 0; k < nt; ++k) {
      const double dy = evals[2 * i].outputs[k] - evals[2 * i + 1].outputs[k];
      double v = dy / width[i] / result.effective_scale[k];
      if (!std::isfinite(v)) v = 0, failed = true;
      jac(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = v;
    }
    if (failed)
      result.notes.push_back(spec.free[i].name() +
                             ": a sensitivity run failed; its column of the Jacobian is taken "
                             "as 0 (reported not identifiable)");
  }
  // Finite-difference noise alone gives singular values near the noise's column norm.
  result.local =
      analyse_local(jac, r, span, a.identifiability_threshold, 2 * std::sqrt(noise_norm2));
  return std::move(result);
}

}  // namespace ss::calibration
