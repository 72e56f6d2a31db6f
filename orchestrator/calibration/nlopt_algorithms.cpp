// Algorithm names to NLopt and NLopt's results to stop reasons.
#include "orchestrator/calibration/nlopt_algorithms.hpp"

#include <stdexcept>

namespace ss::calibration {

nlopt::algorithm nlopt_algorithm(const std::string& name) {
  if (name == "bobyqa") return nlopt::LN_BOBYQA;
  if (name == "cobyla") return nlopt::LN_COBYLA;
  if (name == "neldermead") return nlopt::LN_NELDERMEAD;
  if (name == "sbplx") return nlopt::LN_SBPLX;
  if (name == "direct_l") return nlopt::GN_DIRECT_L;
  if (name == "crs2") return nlopt::GN_CRS2_LM;
  throw std::invalid_argument("unknown algorithm '" + name + "'");
}

std::string nlopt_reason(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS:
      return "converged";
    case nlopt::STOPVAL_REACHED:
      return "stop value reached";
    case nlopt::FTOL_REACHED:
      return "misfit change below tolerance";
    case nlopt::XTOL_REACHED:
      return "step below xtol";
    case nlopt::MAXEVAL_REACHED:
      return "max_evaluations reached";
    case nlopt::MAXTIME_REACHED:
      return "time limit reached";
    default:
      return "NLopt code " + std::to_string(static_cast<int>(r));
  }
}

}  // namespace ss::calibration
