// The fit's shared record of evaluated points.
#include "orchestrator/calibration/fit_history.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "orchestrator/calibration/normalised_box.hpp"

namespace ss::calibration {

double FitHistory::misfit(const std::vector<double>& y) const {
  double m = 0;
  for (std::size_t k = 0; k < y.size(); ++k) {
    const double r = (y[k] - spec_.targets[k].value) / spec_.targets[k].scale;
    m += r * r;
  }
  return m;  // NaN if any value is NaN
}

std::vector<Evaluation> FitHistory::evaluate(const std::vector<EvalRequest>& batch,
                                             const std::vector<std::string>& phases) {
  const auto rows = model_.evaluate(batch);
  std::vector<Evaluation> out;
  for (std::size_t i = 0; i < batch.size(); ++i) {
    Evaluation e;
    e.seq = static_cast<std::int64_t>(result_.history.size());
    e.phase = phases[i];
    e.params = physical(spec_, batch[i].u);
    e.outputs = rows[i];
    e.misfit = misfit(rows[i]);
    e.replicate = batch[i].replicate;
    if (std::isfinite(e.misfit)) worst_ = std::max(worst_, e.misfit);
    units_.push_back(batch[i].u);
    result_.history.push_back(e);
    if (options_.on_evaluation) options_.on_evaluation(e);
    out.push_back(std::move(e));
  }
  return out;
}

std::vector<Evaluation> FitHistory::evaluate(const std::vector<std::vector<double>>& points,
                                             const std::string& phase) {
  std::vector<EvalRequest> batch;
  for (const auto& u : points) batch.push_back({u, 0});
  return evaluate(batch, std::vector<std::string>(points.size(), phase));
}

double FitHistory::for_optimiser(double m) const {
  return std::isfinite(m) ? m : 10 * (worst_ + 1);
}

std::size_t FitHistory::best_index() const {
  std::size_t best = std::string::npos;
  for (std::size_t i = 0; i < result_.history.size(); ++i) {
    const auto& e = result_.history[i];
    if (e.phase == "sensitivity" || e.phase == "replicate" || !std::isfinite(e.misfit)) continue;
    if (best == std::string::npos || e.misfit < result_.history[best].misfit) best = i;
  }
  return best;
}

double FitHistory::best_misfit() const {
  const std::size_t best = best_index();
  return best == std::string::npos ? std::numeric_limits<double>::quiet_NaN()
                                   : result_.history[best].misfit;
}

}  // namespace ss::calibration
