// The service's scheduler thread: runs queued campaigns one after another.
#include "api/campaign_runner.hpp"

#include <chrono>
#include <iostream>
#include <map>
#include <optional>

#include "db/store.hpp"
#include "orchestrator/calibration/service.hpp"
#include "orchestrator/campaign/campaign_spec.hpp"
#include "orchestrator/execution/local_executor.hpp"
#include "orchestrator/execution/scheduler.hpp"

namespace ss::api {

namespace {

bool unfinished(db::CampaignStatus s) {
  return s == db::CampaignStatus::queued || s == db::CampaignStatus::running;
}

// The oldest campaign still to run (list_campaigns is newest first). A calibration's campaign
// is left to the CalibrationRunner, which grows it batch by batch.
std::optional<db::Campaign> next_campaign(db::Store& store) {
  std::optional<db::Campaign> pick;
  for (auto& c : store.list_campaigns())
    if (unfinished(c.status) && !calibration::calibration_of_campaign(c)) pick = std::move(c);
  return pick;
}

}  // namespace

CampaignRunner::CampaignRunner(RunnerOptions options) : options_(std::move(options)) {}

CampaignRunner::~CampaignRunner() { stop(); }

void CampaignRunner::start() {
  thread_ = std::thread([this] { loop(); });
}

void CampaignRunner::wake() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    woken_ = true;
  }
  cv_.notify_all();
}

void CampaignRunner::stop() {
  stop_.store(true);
  wake();
  if (thread_.joinable()) thread_.join();
}

void CampaignRunner::loop() {
  // Its own connection: the API threads share another one.
  std::optional<db::Store> store;
  try {
    store.emplace(options_.db_path);
    // The service holds the database lock, so no other orchestrator owns a running run. Slurm
    // jobs outlive the service: the scheduler adopts them campaign by campaign instead. Local
    // runs whose worker finished before the last service died keep their result; the rest go
    // back to the queue.
    const bool keeps_jobs = options_.executor.kind == campaign::ExecutorSettings::Kind::slurm;
    if (!keeps_jobs) {
      campaign::LocalExecutor executor(
          {options_.worker_binary, options_.db_path + ".work", 1, 1, 5.0});
      campaign::Scheduler scheduler(*store, executor, {});
      std::int64_t kept = 0;
      for (const auto& c : store->list_campaigns())
        if (unfinished(c.status)) kept += scheduler.keep_finished_results(c.id);
      if (kept > 0) std::cerr << "spreadsense serve: " << kept << " finished results kept\n";
    }
    const auto requeued = keeps_jobs ? 0 : store->requeue_running();
    if (requeued > 0) {
      store->add_event("service_resumed",
                       std::to_string(requeued) + " interrupted runs queued again");
      std::cerr << "spreadsense serve: " << requeued << " interrupted runs queued again\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "spreadsense serve: scheduler cannot open the store: " << e.what() << "\n";
    started_.store(true);
    return;
  }
  started_.store(true);
  std::map<std::int64_t, int> errors;  // campaign id -> scheduler failures in a row
  while (!stop_.load()) {
    std::optional<db::Campaign> next;
    try {
      next = next_campaign(*store);
    } catch (const std::exception& e) {
      std::cerr << "spreadsense serve: scheduler: " << e.what() << "\n";
    }
    if (!next) {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, std::chrono::duration<double>(options_.idle_check_s),
                   [this] { return woken_ || stop_.load(); });
      woken_ = false;
      continue;
    }
    const StoreTurn::Hold turn(options_.turn);  // one scheduler on the store at a time
    active_.store(next->id);
    try {
      // The spec was validated when it was stored; its limits set the scheduler's.
      const auto spec = campaign::parse_campaign_spec(json::parse(next->spec_json));
      const auto executor =
          campaign::make_executor(options_.executor, options_.db_path, options_.worker_binary);
      campaign::SchedulerOptions so;
      so.max_attempts = spec.limits.max_attempts;
      so.run_timeout_s = spec.limits.run_timeout_s;
      so.checkpoints = spec.limits.checkpoints;
      so.stop = &stop_;
      campaign::Scheduler scheduler(*store, *executor, so);
      const auto status = scheduler.run(next->id);
      errors.erase(next->id);
      if (status == db::CampaignStatus::running && !stop_.load()) {
        // Stopped without being asked to: leave it a moment rather than spin on it.
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
    } catch (const std::exception& e) {
      std::cerr << "spreadsense serve: campaign " << next->id << ": " << e.what() << "\n";
      // A campaign the scheduler cannot run (a store that refuses it, a spec this build no
      // longer reads) is marked failed after a few tries so the others still get their turn.
      // A full disk or a busy store is the machine's condition, not the campaign's: it waits.
      const auto* db_error = dynamic_cast<const db::DbError*>(&e);
      const bool transient = db_error && (db_error->is_full() || db_error->is_busy());
      if (!transient && ++errors[next->id] >= 3) {
        try {
          store->add_event("campaign_failed", std::string("scheduler error: ") + e.what(),
                           next->id);
          store->set_campaign_status(next->id, db::CampaignStatus::failed);
        } catch (const std::exception& e2) {
          std::cerr << "spreadsense serve: " << e2.what() << "\n";
        }
        errors.erase(next->id);
      }
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, std::chrono::seconds(1), [this] { return stop_.load(); });
    }
    active_.store(0);
  }
}

}  // namespace ss::api
