#pragma once
// JSON has no NaN or infinity: a non-finite number is written as null, everywhere.
#include <cmath>
#include <nlohmann/json.hpp>

namespace ss {

inline nlohmann::json json_number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

}  // namespace ss
