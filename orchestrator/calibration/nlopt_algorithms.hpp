#pragma once
// The calibration file's algorithm names as NLopt algorithms, and NLopt's results as the stop
// reasons the result reports.
#include <nlopt.hpp>
#include <string>

namespace ss::calibration {

// Throws std::invalid_argument for a name the spec would not accept.
nlopt::algorithm nlopt_algorithm(const std::string& name);
std::string nlopt_reason(nlopt::result r);

}  // namespace ss::calibration
