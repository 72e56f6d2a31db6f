#pragma once
// The fit: the free parameters of a CalibrationSpec fitted to its targets with NLopt, either
// directly (every evaluation is a run: fit_direct.cpp) or on a surrogate confirmed by runs
// (fit_surrogate.cpp), then the analysis of the optimum (finite-difference Jacobian, replicates
// for the noise, Gauss-Newton covariance, identifiability: optimum_analysis.cpp).
// orchestrator/CALIBRATION.md describes the file and the result.
//
// The fit works in the normalised box [0, 1]^d and asks a TargetModel for target values.
#include <functional>
#include <vector>

#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/result.hpp"
#include "orchestrator/calibration/target_model.hpp"

namespace ss::calibration {

struct CalibrateOptions {
  // Normalised points evaluated first by the surrogate method instead of a fresh LHS design.
  std::vector<std::vector<double>> initial_design;
  std::function<void(const Evaluation&)> on_evaluation;  // after each evaluated point
};

// Runs the fit and the analysis. Throws what the model throws (Interrupted, InputError).
CalibrationResult calibrate(const CalibrationSpec& spec, TargetModel& model,
                            const CalibrateOptions& options = {});

}  // namespace ss::calibration
