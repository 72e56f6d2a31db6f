#pragma once
// What the CLI and the REST API call: submit a calibration, run (or resume) it to its end,
// show, list and cancel it. A calibration's runs belong to a campaign of their own, created on
// its first run; its evaluations and its result are kept in the store.
#include <cstdint>
#include <optional>
#include <vector>

#include "db/store.hpp"
#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/fit.hpp"
#include "orchestrator/calibration/result.hpp"
#include "orchestrator/calibration/run_model.hpp"

namespace ss::calibration {

// The normalised points of a campaign's design (its point runs, not replicates) that set every
// free parameter within bounds. InputError("method.surrogate.campaign_id") when it has none.
std::vector<std::vector<double>> campaign_design(db::Store& store, const CalibrationSpec& spec,
                                                 std::int64_t campaign_id);

// The calibration this spec already started (same name, same spec, not cancelled), or a new
// one (queued, nothing run yet). Checks what needs the store first (surrogate.campaign_id).
struct Submitted {
  std::int64_t id = 0;
  bool resumed = false;
};
Submitted submit_calibration(db::Store& store, const CalibrationSpec& spec);

// Runs (or resumes) calibration `id` to its end and stores the result: status done with the
// result JSON, failed with the reason, cancelled, or queued again when stopped (resumable).
// Returns the final status. Only one process may run campaigns or calibrations on a database
// at a time (the CLI holds PATH.lock).
db::CalibrationStatus run_calibration(db::Store& store, std::int64_t id,
                                      const CalibrationSpec& spec, ExecutionOptions options,
                                      CalibrationResult* result = nullptr);

// {"id", "name", "status", "reason", "campaign_id", "created_at", "updated_at", "evaluations",
//  "best_misfit", "result" (null until done)}; with_history adds "history" and "spec".
json calibration_json(db::Store& store, std::int64_t id, bool with_history = false);
json list_calibrations_json(db::Store& store);  // newest first, without history
// Marks it cancelled and cancels its campaign's queued runs; a running fit stops at its next
// batch. false if it had already ended.
bool cancel_calibration(db::Store& store, std::int64_t id);

// The calibration whose runs campaign `c` holds (run_calibration names it in the campaign's
// spec), if any: a campaign scheduler must leave such a campaign to its calibration.
std::optional<std::int64_t> calibration_of_campaign(const db::Campaign& c);

}  // namespace ss::calibration
