#pragma once
// The state every stage of the fit shares (internal to the fit): it sends batches of normalised
// points to the model, records each evaluated point in the history with its misfit and its
// normalised coordinates, and finds the best point so far.
#include <cstddef>
#include <string>
#include <vector>

#include "orchestrator/calibration/fit.hpp"

namespace ss::calibration {

class FitHistory {
 public:
  FitHistory(const CalibrationSpec& spec, TargetModel& model, const CalibrateOptions& options)
      : spec_(spec), model_(model), options_(options), dim_(spec.free.size()) {}

  const CalibrationSpec& spec() const { return spec_; }
  const CalibrateOptions& options() const { return options_; }
  std::size_t dim() const { return dim_; }

  // Evaluates the batch, records every point (phase[i] for request i) and returns them.
  std::vector<Evaluation> evaluate(const std::vector<EvalRequest>& batch,
                                   const std::vector<std::string>& phases);
  // The points themselves (replicate 0), all in one phase.
  std::vector<Evaluation> evaluate(const std::vector<std::vector<double>>& points,
                                   const std::string& phase);

  // A failed point must not attract an optimiser: it scores worse than every point seen.
  double for_optimiser(double misfit) const;
  // Index of the best finite-misfit point of the fit (not the analysis), or npos.
  std::size_t best_index() const;
  // The best point's misfit, NaN when no point of the fit succeeded.
  double best_misfit() const;

  const std::vector<Evaluation>& entries() const { return result_.history; }
  // Normalised coordinates of each history entry.
  const std::vector<std::vector<double>>& units() const { return units_; }
  // The result being built; the history is already in it.
  CalibrationResult& result() { return result_; }

 private:
  double misfit(const std::vector<double>& outputs) const;

  const CalibrationSpec& spec_;
  TargetModel& model_;
  const CalibrateOptions& options_;
  std::size_t dim_;
  CalibrationResult result_;
  std::vector<std::vector<double>> units_;
  double worst_ = 0;
};

// The stages, in the order calibrate() runs them. The fits return their stop reason.
std::string fit_direct(FitHistory& history);
std::string fit_surrogate(FitHistory& history);
// Adds the Jacobian's and the replicates' points, then fills the result from the best point.
CalibrationResult analyse_optimum(FitHistory& history);

}  // namespace ss::calibration
