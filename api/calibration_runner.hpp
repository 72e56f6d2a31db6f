#pragma once
// The calibrations of the service: one background thread that runs the store's unfinished
// calibrations (queued or running) one after another, oldest first, through
// calibration::run_calibration (its runs go through a Scheduler on a LocalExecutor of `workers`
// processes, in the calibration's own campaign), and sleeps until the API submits another. It
// takes turns with the CampaignRunner (api/store_turn.hpp): a calibration starts when the
// campaign in progress has ended, and the next campaign waits for the calibration.
//
// Stopping (SIGTERM of the service) stops the fit at its current batch: in-flight runs go back
// to the queue and the calibration to `queued`, with a reason saying so. The next service start
// resumes it: run_calibration replays the finished runs from the store (nothing is computed
// twice) and goes on; an event `calibration_resumed` records it.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

#include "api/store_turn.hpp"

namespace ss::api {

struct CalibrationRunnerOptions {
  std::string db_path;
  std::string worker_binary;  // the spreadsense binary
  std::size_t workers = 0;    // 0: the number of cores
  double idle_check_s = 2.0;  // how often an idle runner looks in the store anyway
  // Claims no run before this is true: the CampaignRunner's start-up requeue of interrupted
  // runs must not requeue runs this runner has just started. Empty: start at once.
  std::function<bool()> may_start;
  StoreTurn* turn = nullptr;  // taken for each calibration, shared with the campaigns
};

class CalibrationRunner {
 public:
  explicit CalibrationRunner(CalibrationRunnerOptions options);
  ~CalibrationRunner();  // stop()
  CalibrationRunner(const CalibrationRunner&) = delete;
  CalibrationRunner& operator=(const CalibrationRunner&) = delete;

  void start();
  void wake();  // a calibration was submitted or cancelled
  // Stops the running fit (its runs go back to the queue, it stays resumable) and joins.
  void stop();
  void request_stop();  // stop() without the join
  std::int64_t active_calibration() const { return active_.load(); }

 private:
  void loop();
  void wait(double seconds);

  CalibrationRunnerOptions options_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> active_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  bool woken_ = false;
};

}  // namespace ss::api
