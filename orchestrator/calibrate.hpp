#pragma once
// Calibration: fits the free parameters of a CalibrationSpec to its targets with NLopt, either
// directly (every evaluation is a run) or on a surrogate confirmed by runs, then analyses the
// optimum (finite-difference Jacobian, replicates for the noise, Gauss-Newton covariance,
// identifiability). orchestrator/CALIBRATION.md describes the file and the result.
//
// The fit works in the normalised box [0, 1]^d and asks a TargetModel for target values; the
// model that makes runs (RunModel) sends each batch of points through the store and the
// scheduler, so repeated points are cached, a restarted calibration replays its finished runs
// from the store, and the points of one batch run in parallel.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "db/store.hpp"
#include "orchestrator/calibration_spec.hpp"
#include "orchestrator/identifiability.hpp"
#include "orchestrator/scheduler.hpp"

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

struct Evaluation {
  std::int64_t seq = 0;
  // design (surrogate's initial points), fit (direct), confirm / explore (surrogate),
  // sensitivity (Jacobian), replicate
  std::string phase;
  std::vector<double> params;   // physical values, in the order of spec.free
  std::vector<double> outputs;  // target values, in the order of spec.targets
  double misfit = 0;            // sum of squared normalised residuals; NaN if a run failed
  int replicate = 0;
};

struct CalibrationResult {
  std::vector<double> best;             // physical
  std::vector<double> outputs;          // target values at best
  std::vector<double> residuals;        // outputs - target values
  double misfit = 0;                    // at best, with the targets' own sigmas (or weights)
  std::vector<double> replicate_std;    // per target, from best and its replicates (NaN: none)
  std::vector<double> effective_scale;  // sqrt(scale^2 + replicate variance)
  LocalAnalysis local;                  // with the effective scales
  std::string stop_reason;
  std::vector<std::string> notes;
  std::vector<Evaluation> history;
  std::size_t evaluations() const { return history.size(); }
  // {"status", "best", "residuals", "uncertainty", "identifiable", "evaluations", ...}
  json to_json(const CalibrationSpec& spec) const;
};

struct CalibrateOptions {
  // Normalised points evaluated first by the surrogate method instead of a fresh LHS design.
  std::vector<std::vector<double>> initial_design;
  std::function<void(const Evaluation&)> on_evaluation;  // after each evaluated point
};

// Runs the fit and the analysis. Throws what the model throws (Interrupted, InputError).
CalibrationResult calibrate(const CalibrationSpec& spec, TargetModel& model,
                            const CalibrateOptions& options = {});

// The runs stopped: cancelled through the store, or a stop request (resumable).
class Interrupted : public std::runtime_error {
 public:
  Interrupted(db::CalibrationStatus status, const std::string& what)
      : std::runtime_error(what), status_(status) {}
  db::CalibrationStatus status() const { return status_; }

 private:
  db::CalibrationStatus status_;
};

struct ExecutionOptions {
  std::string worker_binary;                // the spreadsense binary
  std::string work_dir;                     // jobs run in work_dir/<hash>/
  std::size_t workers = 0;                  // 0: the number of cores
  const std::atomic<bool>* stop = nullptr;  // set asynchronously to stop (resumable)
  std::function<void(const campaign::CampaignState&)> on_progress;  // during each batch
  double poll_s = 0.2;
  double store_check_s = 0.5;
};

// Evaluates points by runs: each target scene with the free parameters applied (and the
// replicate set), linked to `campaign_id` and run by a Scheduler on a LocalExecutor.
class RunModel : public TargetModel {
 public:
  RunModel(db::Store& store, const CalibrationSpec& spec, std::int64_t campaign_id,
           ExecutionOptions options);
  ~RunModel() override;
  std::vector<std::vector<double>> evaluate(const std::vector<EvalRequest>& batch) override;
  // The resolved scene of target scene `s` at physical parameters `p`.
  json scene_at(std::size_t s, const std::vector<double>& p, int replicate) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The normalised points of a campaign's design (its point runs, not replicates) that set every
// free parameter within bounds. InputError("method.surrogate.campaign_id") when it has none.
std::vector<std::vector<double>> campaign_design(db::Store& store, const CalibrationSpec& spec,
                                                 std::int64_t campaign_id);

// --- what the CLI and the REST API call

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
