#pragma once
// The calibration file (orchestrator/CALIBRATION.md): free parameters with bounds, targets
// (measured metric values, each with a sigma or a weight, optionally from its own scene), the
// fitting method and the analysis at the optimum. Parsing refuses a bad file with the JSON path
// of the offending field and the reason (ss::InputError), before anything is stored.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "engine/input_error.hpp"
#include "orchestrator/campaign/campaign_spec.hpp"

namespace ss::calibration {

// NLopt's derivative-free algorithms, by the names the file uses.
inline const std::vector<std::string> kLocalAlgorithms = {"bobyqa", "cobyla", "neldermead",
                                                          "sbplx"};
inline const std::vector<std::string> kGlobalAlgorithms = {"direct_l", "crs2"};
bool is_global_algorithm(const std::string& name);

struct FreeParam {
  campaign::FactorSpec factor;  // param, contact; factor.bounds holds [lo, hi]
  double lo = 0, hi = 1;
  std::optional<double> start;  // physical value; the fit starts at the box centre without it
  std::string name() const { return factor.name(); }  // PARAM@CONTACT or PARAM
};

struct Target {
  std::string name;  // unique: `name`, else the metric (METRIC[i] when targets share a metric)
  std::string metric;
  double value = 0;
  // The residual is (y - value) / scale: scale is sigma, or 1 / sqrt(weight).
  double scale = 1;
  bool has_sigma = true;
  std::size_t scene = 0;  // index into CalibrationSpec::scenes
};

struct SurrogateSpec {
  std::string model = "gp";                 // gp (kriging) or quadratic (response surface)
  std::string kernel = "matern52";          // gp: matern52 or squared_exponential
  std::optional<std::int64_t> campaign_id;  // take that campaign's points as the initial design
  std::size_t initial_points = 0;           // fresh LHS design size (0 before defaults apply)
  std::size_t patience = 2;  // stop after this many rounds without a better confirmed misfit
};

struct MethodSpec {
  std::string type = "direct";  // direct (every evaluation a DEM run) or surrogate
  // direct: the optimiser; surrogate: the local optimiser that polishes the surrogate's minimum
  std::string algorithm = "bobyqa";
  std::size_t max_evaluations = 100;  // points the fit evaluates (the analysis adds 2d + R)
  std::size_t starts = 1;             // local algorithms: starts run side by side
  std::uint64_t seed = 0;
  double xtol = 1e-4;  // stop when a step moves less than this, in [0, 1]-normalised units
  SurrogateSpec surrogate;
};

struct AnalysisSpec {
  double fd_step = 0.05;  // central-difference step of the Jacobian, normalised units
  int replicates = 2;     // extra runs of the best point (replicate = 1..R) for the noise
  // A singular value of the weighted Jacobian below this fraction of the largest marks a
  // direction the targets do not determine.
  double identifiability_threshold = 0.01;
};

struct CalibrationSpec {
  std::string name;
  std::vector<json> scenes;  // the distinct target scenes, fully resolved
  // scene_params[s]: the free parameters that scene s has (indices into `free`).
  std::vector<std::vector<std::size_t>> scene_params;
  std::vector<FreeParam> free;
  std::vector<Target> targets;
  MethodSpec method;
  AnalysisSpec analysis;
  campaign::LimitsSpec limits;  // run_timeout_s and max_attempts (max_runs is not used)
  json source;                  // the file's JSON, as stored with the calibration
  std::string spec_hash;        // SHA-256 of source.dump(): its identity for resume
};

// Throws InputError; its field() is the JSON path, e.g. "free[1].bounds".
CalibrationSpec parse_calibration_spec(const json& j);

}  // namespace ss::calibration
