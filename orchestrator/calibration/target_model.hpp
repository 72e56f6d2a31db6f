#pragma once
// What the fit asks for: target values at points of the normalised box [0, 1]^d. The fit knows
// only this interface; RunModel (run_model.hpp) answers it with DEM runs, the tests with
// closed forms.
#include <vector>

namespace ss::calibration {

// One point to evaluate: normalised coordinates, and the replicate (0: the point itself).
struct EvalRequest {
  std::vector<double> u;
  int replicate = 0;
};

class TargetModel {
 public:
  virtual ~TargetModel() = default;
  // One row of target values (in the spec's target order) per request; NaN where a run failed.
  // The requests of one call may be evaluated in parallel.
  virtual std::vector<std::vector<double>> evaluate(const std::vector<EvalRequest>& batch) = 0;
};

}  // namespace ss::calibration
