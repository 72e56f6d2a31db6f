#pragma once
// How one simulation run ended, as the engine reports it (a stored run's life-cycle state is
// db::RunState, a different thing).
#include <optional>
#include <string_view>

namespace ss {

enum class RunOutcome { Ok, Unstable, Failed, Cancelled };

// "ok", "unstable", "failed", "cancelled": the `status` of a result.json.
const char* run_outcome_name(RunOutcome outcome);
// The inverse of run_outcome_name; nullopt for any other text.
std::optional<RunOutcome> parse_run_outcome(std::string_view name);

}  // namespace ss
