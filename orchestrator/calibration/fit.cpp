// calibrate(): the fit the spec's method names, then the analysis of its optimum.
#include "orchestrator/calibration/fit.hpp"

#include "orchestrator/calibration/fit_history.hpp"

namespace ss::calibration {

CalibrationResult calibrate(const CalibrationSpec& spec, TargetModel& model,
                            const CalibrateOptions& options) {
  FitHistory history(spec, model, options);
  if (spec.method.type == "direct") {
    history.result().stop_reason = fit_direct(history);
  } else {
    history.result().stop_reason = fit_surrogate(history);
  }
  return analyse_optimum(history);
}

}  // namespace ss::calibration
