#pragma once
// The fit works in the normalised box [0, 1]^d, one axis per free parameter; these map it to
// the spec's physical bounds and give its starting points.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "orchestrator/calibration/calibration_spec.hpp"

namespace ss::calibration {

// Physical values of normalised point `u` (clamped into the box first).
std::vector<double> physical(const CalibrationSpec& spec, const std::vector<double>& u);

// The free parameters' `start` values, normalised; the box centre where none is given.
std::vector<double> start_point(const CalibrationSpec& spec);

// A Latin hypercube of `n` points in [0, 1]^dim.
std::vector<std::vector<double>> unit_lhs(std::size_t dim, std::size_t n, std::uint64_t seed);

}  // namespace ss::calibration
