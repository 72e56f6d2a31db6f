#pragma once
// The model that answers the fit with DEM runs: each target scene with the free parameters
// applied (and the replicate set), linked to the calibration's campaign and run by a Scheduler
// on a LocalExecutor. Every batch goes through the store, so repeated points are cached, a
// restarted calibration replays its finished runs from the store, and the points of one batch
// run in parallel.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "db/store.hpp"
#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/target_model.hpp"
#include "orchestrator/execution/scheduler.hpp"

namespace ss::calibration {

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

class RunModel : public TargetModel {
 public:
  RunModel(db::Store& store, const CalibrationSpec& spec, std::int64_t campaign_id,
           ExecutionOptions options);
  ~RunModel() override;
  // Throws Interrupted when the calibration's campaign was cancelled or a stop was requested,
  // InputError when a point makes an invalid scene or a run lacks a target's metric.
  std::vector<std::vector<double>> evaluate(const std::vector<EvalRequest>& batch) override;
  // The resolved scene of target scene `s` at physical parameters `p`.
  json scene_at(std::size_t s, const std::vector<double>& p, int replicate) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ss::calibration
