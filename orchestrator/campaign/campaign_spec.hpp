#pragma once
// The campaign file: a base scene, factors, a design, replicates, metrics and limits
// (orchestrator/README.md). Parsing refuses a bad file with the JSON path of the offending field
// and the reason (ss::InputError), before anything is stored.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "engine/input_error.hpp"
#include "orchestrator/execution/executor.hpp"

namespace ss::campaign {

// The parameters that live per contact type under the scene's `contact` object.
inline constexpr std::array<const char*, 4> kContactParams = {"surface_energy", "sliding_friction",
                                                              "rolling_friction", "restitution"};
inline constexpr std::array<const char*, 3> kContactTypes = {"po/po", "po/pl", "po/bl"};

bool is_contact_param(const std::string& param);

struct FactorSpec {
  std::string param;    // a contact parameter, a numeric scene field, or a dotted path into one
  std::string contact;  // "po/po", "po/pl", "po/bl" or "all"; empty where no contact applies
  std::vector<double> levels;                   // for the designs that take levels (oat, ...)
  std::optional<std::array<double, 2>> bounds;  // [lo, hi], for the others (lhs, sobol, ...)
  // The name reports use: PARAM@CONTACT, or PARAM where no contact applies.
  std::string name() const { return contact.empty() ? param : param + "@" + contact; }
};

struct DesignSpec {
  std::string type;        // a design of orchestrator/designs/registry.hpp
  std::size_t n = 0;       // lhs: points; sobol: base samples N
  std::size_t r = 0;       // morris: trajectories
  std::size_t levels = 4;  // morris: grid levels (even)
  std::uint64_t seed = 0;  // lhs, sobol, morris
};

struct ReplicateSpec {
  // Runs from the point's own initial state (same seed, `replicate` = 1, 2, ...), counting the
  // point's own run: 3 means the point and two replicates of it.
  int same_initial_state = 1;
  // Extra runs from new random generations (the seed changed deterministically).
  int new_generation = 0;
  // Replicate every design point, not only the reference (oat's row 0).
  bool every_point = false;
};

struct LimitsSpec {
  std::size_t max_runs = 10000;  // refuse designs that would make more runs than this
  double run_timeout_s = 3600;   // per attempt; SIGTERM, then SIGKILL after a grace period
  int max_attempts = 3;          // launches of one run before it is marked failed
  // checkpoints (bool, default true), checkpoint_every_s, checkpoint_every_steps,
  // keep_checkpoint (bool, default false)
  CheckpointPolicy checkpoints;
};

// The keys of `limits` that say how runs execute (run_timeout_s, max_attempts and the
// checkpoint keys), shared by campaign and calibration files; the reader is left open.
void parse_run_limits(ObjectReader& r, LimitsSpec& limits);

struct CampaignSpec {
  std::string name;
  json base_scene;  // preset + overrides merged, or the whole scene as given
  std::vector<FactorSpec> factors;
  DesignSpec design;
  ReplicateSpec replicates;
  std::vector<std::string> metrics;  // empty: every metric the runs report
  LimitsSpec limits;
  json source;            // the file's JSON, as stored with the campaign
  std::string spec_hash;  // SHA-256 of source.dump(): the campaign's identity for resume
};

// Reads and checks the file's structure and the base scene (through parse_scene). The rules that
// need the design expanded (levels in physical range, run count) are checked by plan_campaign().
// Throws InputError; its field() is the JSON path, e.g. "factors[1].contact".
CampaignSpec parse_campaign_spec(const json& j);

// The pieces of parse_campaign_spec other files reuse (calibration_spec), each throwing
// InputError with JSON paths under `path`:
// `base` ({"preset", "overrides"} or {"scene"}) resolved to a scene parse_scene accepts.
json parse_base_scene(const json& base, const std::string& path);
// One factor object (param, contact, levels, bounds) checked against `base`'s kind and fields.
FactorSpec parse_factor(const json& factor, const std::string& path, const json& base);
// Each value a factor takes must give a valid scene: parse_scene knows the physical ranges.
void check_factor_value(const json& base, const FactorSpec& factor, double value,
                        const std::string& path);
// Whether the two set the same scene value (same param, same contact type or `all`).
bool factors_overlap(const FactorSpec& a, const FactorSpec& b);

// The base scene's value of a factor, if the scene holds one (for `all`, only if the three
// contact types agree).
std::optional<double> base_value(const json& scene, const FactorSpec& factor);

// `scene` with the factor set to `value` (`all` sets the three contact types). An integer
// scene field stays an integer (rounded), so the same run always dumps to the same text.
json apply_factor(json scene, const FactorSpec& factor, double value);

}  // namespace ss::campaign
