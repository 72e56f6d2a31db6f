#pragma once
// What a calibration produces: its history of evaluated points and, at the optimum, the
// residuals, the replicate noise and the local analysis (covariance, identifiability); and the
// result JSON orchestrator/CALIBRATION.md describes.
#include <cstdint>
#include <string>
#include <vector>

#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/identifiability.hpp"

namespace ss::calibration {

struct Evaluation {
  std::int64_t seq = 0;
  // design (surrogate's initial points), fit (direct), confirm / explore (surrogate),
  // sensitivity (Jacobian), replicate
  std::string phase;
  std::vector<double> params;   // physical values, in the order of spec.free
  std::vector<double> outputs;  // target values, in the order of spec.targets
  double misfit = 0;            // sum of squared normalised residuals; NaN if a run failed
  int replicate = 0;
};

struct CalibrationResult {
  std::vector<double> best;             // physical
  std::vector<double> outputs;          // target values at best
  std::vector<double> residuals;        // outputs - target values
  double misfit = 0;                    // at best, with the targets' own sigmas (or weights)
  std::vector<double> replicate_std;    // per target, from best and its replicates (NaN: none)
  std::vector<double> effective_scale;  // sqrt(scale^2 + replicate variance)
  LocalAnalysis local;                  // with the effective scales
  std::string stop_reason;
  std::vector<std::string> notes;
  std::vector<Evaluation> history;
  std::size_t evaluations() const { return history.size(); }
  // {"status", "best", "residuals", "uncertainty", "identifiable", "evaluations", ...}
  json to_json(const CalibrationSpec& spec) const;
};

// An evaluation's parameters {FREE NAME: value} and outputs {TARGET NAME: value or null}, as the
// result's history and the stored evaluations write them.
json params_json(const CalibrationSpec& spec, const std::vector<double>& params);
json outputs_json(const CalibrationSpec& spec, const std::vector<double>& outputs);


}  // namespace ss::calibration
