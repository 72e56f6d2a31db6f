#pragma once
// The campaign's build loop (after Ninja's build.cc): the plan, what is still queued, lives in
// the store; the executor runs jobs. The loop claims queued runs while the executor has free
// slots, waits for finished jobs, records their results or retries them, and stops when nothing
// is queued or running. Every state change is a store transaction, so a scheduler killed at any
// point resumes exactly where it stopped: its running runs go back to the queue (or to the
// executor, if it still holds them) and no finished run is computed again.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <string>

#include "db/store.hpp"
#include "engine/input_error.hpp"
#include "orchestrator/execution/executor.hpp"

namespace ss::campaign {

// What `campaign status` and `campaign run --json` print.
struct CampaignState {
  std::int64_t id = 0;
  std::string name;
  db::CampaignStatus status = db::CampaignStatus::queued;
  db::CampaignProgress progress;
  double mean_run_wall_s = 0;  // over the campaign's runs that have a wall time
  double eta_s = -1;           // -1 while unknown (no run finished yet)
  // {"id", "name", "status", "total", "done", "failed", "running", "queued", "unstable",
  //  "cancelled", "eta_s"}
  json to_json() const;
};

// Read from the store alone, so any process can show a campaign's progress.
CampaignState campaign_state(db::Store& store, std::int64_t campaign_id);

struct SchedulerOptions {
  int max_attempts = 3;  // launches per run before it is marked failed
  double run_timeout_s = 3600;
  double poll_s = 0.2;         // longest wait on the executor per loop turn
  double store_check_s = 0.5;  // how often to look in the store for cancellations
  // Workers checkpoint into the run's folder, so that a retry, or the next start after a stop,
  // resumes the run where it was; the folder is cleared once the result is stored.
  CheckpointPolicy checkpoints;
  // Set asynchronously (a signal) to stop: in-flight runs are stopped and queued again, unless
  // the executor keeps its jobs when stopped (Slurm): then they run on and are adopted later.
  const std::atomic<bool>* stop = nullptr;
  std::function<void(const CampaignState&)> on_progress;  // at most every 0.25 s, and at the end
};

class Scheduler {
 public:
  Scheduler(db::Store& store, Executor& executor, SchedulerOptions options);

  // Runs the campaign until no run is queued or running, it is cancelled, or `stop` is set.
  // Returns the campaign's status then: done (every run ended, none failed), failed (some
  // failed), cancelled, or running (stopped; run again to resume).
  db::CampaignStatus run(std::int64_t campaign_id);

  // For an orchestrator starting on a store another one left: records the results that this
  // campaign's runs left `running` finished (complete result.json of their last attempt) and
  // returns how many; the other runs are left as they are. run() does this itself.
  std::int64_t keep_finished_results(std::int64_t campaign_id);

 private:
  struct InFlight {
    Job job;
    JobHandle handle;
  };
  Job make_job(const std::string& hash, const std::string& scene_json, int attempt) const;
  void recover(std::int64_t campaign_id);
  void clear_checkpoints(const Job& job);
  bool keep_finished_result(std::int64_t campaign_id, const Job& job);
  bool launch_next(std::int64_t campaign_id);
  void check_store(std::int64_t campaign_id, bool& cancelling);
  void finish(std::int64_t campaign_id, const FinishedJob& job);
  bool record_finished(std::int64_t campaign_id, const FinishedJob& job,
                       const nlohmann::json& result);
  void retry(std::int64_t campaign_id, const std::string& hash, const std::string& reason,
             int max_attempts);
  void report(std::int64_t campaign_id, bool force);

  db::Store& store_;
  Executor& executor_;
  SchedulerOptions options_;
  std::map<std::string, InFlight> in_flight_;  // by run hash
  double last_report_ = -1;
};

// Converts a worker's result.json into what the store keeps: numeric metrics (null read as NaN)
// into metrics; other metric values, the series and the timings as JSON text into series.
db::RunResult result_from_json(const json& result, double fallback_wall_s);

}  // namespace ss::campaign
