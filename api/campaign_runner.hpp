#pragma once
// The scheduler embedded in the service: one background thread that runs the store's unfinished
// campaigns (queued or running) one after another, oldest first, each with the executor the
// settings name (local worker processes, or Slurm job arrays), and sleeps until the API submits
// another. A campaign left running by a service that died is resumed: its interrupted runs are
// queued again, finished runs kept.
//
// The thread lives as long as the runner: local workers get SIGTERM when the thread that forked
// them exits (PR_SET_PDEATHSIG is per thread), so it must not be a short-lived one.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

#include "api/store_turn.hpp"
#include "orchestrator/execution/executor_factory.hpp"

namespace ss::api {

struct RunnerOptions {
  std::string db_path;
  std::string worker_binary;            // the spreadsense binary
  campaign::ExecutorSettings executor;  // local (workers; 0: the cores) or Slurm
  double idle_check_s = 2.0;            // how often an idle runner looks in the store anyway
  StoreTurn* turn = nullptr;            // taken for each campaign, shared with the calibrations
};

class CampaignRunner {
 public:
  explicit CampaignRunner(RunnerOptions options);
  ~CampaignRunner();  // stop()
  CampaignRunner(const CampaignRunner&) = delete;
  CampaignRunner& operator=(const CampaignRunner&) = delete;

  void start();
  void wake();  // a campaign was submitted or cancelled
  // Stops the running campaign's workers (their runs go back to the queue) and joins.
  void stop();
  std::int64_t active_campaign() const { return active_.load(); }
  // The start-up requeue of interrupted runs is over: another scheduler on the same store may
  // claim runs from now on without having them requeued under it.
  bool started() const { return started_.load(); }

 private:
  void loop();

  RunnerOptions options_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<std::int64_t> active_{0};
  std::atomic<bool> started_{false};
  std::mutex mutex_;
  std::condition_variable cv_;
  bool woken_ = false;
};

}  // namespace ss::api
