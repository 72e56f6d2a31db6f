// Names of run outcomes, as result.json and the worker's events write them.
#include "engine/run_outcome.hpp"

namespace ss {

const char* run_outcome_name(RunOutcome outcome) {
  switch (outcome) {
    case RunOutcome::Ok:
      return "ok";
    case RunOutcome::Unstable:
      return "unstable";
    case RunOutcome::Failed:
      return "failed";
    case RunOutcome::Cancelled:
      return "cancelled";
  }
  return "failed";
}

std::optional<RunOutcome> parse_run_outcome(std::string_view name) {
  for (RunOutcome o :
       {RunOutcome::Ok, RunOutcome::Unstable, RunOutcome::Failed, RunOutcome::Cancelled})
    if (name == run_outcome_name(o)) return o;
  return std::nullopt;
}

}  // namespace ss
