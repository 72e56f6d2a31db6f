// The campaign build loop: claims, launches, finishes and retries runs through an executor,
// with every state change in the store; and the conversion of a result.json for the store.
#include "orchestrator/execution/scheduler.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "engine/util/clock.hpp"
#include "engine/worker/protocol.hpp"

namespace ss::campaign {

namespace {

// Requeues that are not the run's fault (orchestrator stopped) must never exhaust its attempts.
constexpr int kAlwaysRequeue = INT_MAX;

std::string signal_name(int sig) {
  return "signal " + std::to_string(sig) + " (" + std::string(::strsignal(sig)) + ")";
}

// How a stopped worker accounted for itself. It writes result.json by rename, so the file is
// either absent or whole: absent when the stop came before its SIGTERM handler was in place
// (still starting up) or it was killed; whole (status "cancelled", or its finished result).
std::string stopped_worker_account(const FinishedJob& f) {
  const std::string how =
      f.end == FinishedJob::End::exited      ? "exited with code " + std::to_string(f.exit_code)
      : f.end == FinishedJob::End::signalled ? "ended by " + signal_name(f.signal)
                                             : "was lost";
  if (f.result_path.empty() || ::access(f.result_path.c_str(), F_OK) != 0)
    return "the worker " + how + " before it wrote a result";
  const auto result = worker::read_result(f.result_path);
  if (!result) return "the worker " + how + " and left an invalid result.json";
  return "the worker " + how + " with a " + result->value("status", "?") + " result";
}

}  // namespace

json CampaignState::to_json() const {
  json j = {{"id", id},
            {"name", name},
            {"status", std::string(db::to_string(status))},
            {"total", progress.total},
            {"done", progress.done},
            {"failed", progress.failed},
            {"running", progress.running},
            {"queued", progress.queued},
            {"unstable", progress.unstable},
            {"cancelled", progress.cancelled}};
  j["eta_s"] = eta_s >= 0 ? json(eta_s) : json(nullptr);
  return j;
}

CampaignState campaign_state(db::Store& store, std::int64_t campaign_id) {
  const auto campaign = store.get_campaign(campaign_id);
  if (!campaign) throw InputError("id", "no campaign with id " + std::to_string(campaign_id));
  CampaignState s;
  s.id = campaign_id;
  s.name = campaign->name;
  s.status = campaign->status;
  s.progress = store.campaign_progress(campaign_id);
  const auto times = store.campaign_run_times(campaign_id);
  s.mean_run_wall_s = times.mean_wall_time_s;
  if (s.progress.finished()) {
    s.eta_s = 0;
  } else if (times.runs > 0) {
    // Runs left, spread over the workers now busy (at least one).
    const double parallel = static_cast<double>(std::max<std::int64_t>(1, s.progress.running));
    s.eta_s = times.mean_wall_time_s * static_cast<double>(s.progress.queued + s.progress.running) /
              parallel;
  }
  return s;
}

db::RunResult result_from_json(const json& result, double fallback_wall_s) {
  db::RunResult r;
  switch (worker::result_outcome(result)) {
    case RunOutcome::Ok:
      r.status = db::RunState::done;
      break;
    case RunOutcome::Unstable:
      r.status = db::RunState::unstable;
      break;
    default:
      r.status = db::RunState::failed;
  }
  r.reason = result.value("reason", "");
  if (const auto m = result.find("metrics"); m != result.end() && m->is_object()) {
    for (auto it = m->begin(); it != m->end(); ++it) {
      if (it->is_number()) {
        r.metrics[it.key()] = it->get<double>();
      } else if (it->is_null()) {
        r.metrics[it.key()] = std::numeric_limits<double>::quiet_NaN();  // JSON writes NaN as null
      } else {
        r.series[it.key()] = it->dump();
      }
    }
  }
  if (const auto s = result.find("series"); s != result.end() && s->is_object()) {
    for (auto it = s->begin(); it != s->end(); ++it) {
      const std::string key = r.series.count(it.key()) ? "series." + it.key() : it.key();
      r.series[key] = it->dump();
    }
  }
  r.wall_time_s = fallback_wall_s;
  if (const auto t = result.find("timings"); t != result.end() && t->is_object()) {
    if (!r.series.count("timings")) r.series["timings"] = t->dump();
    if (t->contains("wall_time_s") && (*t)["wall_time_s"].is_number())
      r.wall_time_s = (*t)["wall_time_s"].get<double>();
  }
  return r;
}

Scheduler::Scheduler(db::Store& store, Executor& executor, SchedulerOptions options)
    : store_(store), executor_(executor), options_(std::move(options)) {}

Job Scheduler::make_job(const std::string& hash, const std::string& scene_json,
                        int attempt) const {
  Job job;
  job.run_hash = hash;
  job.scene_json = scene_json;
  job.attempt = attempt;
  job.timeout_s = options_.run_timeout_s;
  job.checkpoints = options_.checkpoints;
  return job;
}

// Once a run's result is stored its checkpoints are no longer needed (a run is computed once):
// they are removed, or all but the newest with keep_last. A folder that cannot be cleared is
// logged, never fatal: the result is what matters.
void Scheduler::clear_checkpoints(const Job& job) {
  const std::string dir = executor_.checkpoint_dir(job);
  if (dir.empty()) return;
  std::error_code ec;
  if (!std::filesystem::exists(dir, ec)) return;
  if (!job.checkpoints.keep_last) {
    std::filesystem::remove_all(dir, ec);
  } else {
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(dir, ec)) files.push_back(e.path());
    std::sort(files.begin(), files.end());  // zero-padded step numbers: the newest sorts last
    for (std::size_t i = 0; i + 1 < files.size(); ++i) std::filesystem::remove(files[i], ec);
  }
  if (ec) store_.add_event("run_checkpoints_kept", dir + ": " + ec.message(), std::nullopt,
                           job.run_hash);
}

// A run left running whose worker finished (the result file is written by rename, so it is
// whole) but whose orchestrator died, or whose result the store refused, before it was
// recorded: its result is kept rather than the run computed again.
bool Scheduler::keep_finished_result(std::int64_t campaign_id, const Job& job) {
  const std::string path = executor_.result_path(job);
  if (path.empty()) return false;
  const auto result = worker::read_result(path);
  if (!result) return false;
  const db::RunResult r = result_from_json(*result, 0);
  if (r.status != db::RunState::done && r.status != db::RunState::unstable) return false;
  store_.record_result(job.run_hash, r);
  store_.add_event("run_result_kept", "finished while no orchestrator was watching: " + path,
                   campaign_id, job.run_hash);
  clear_checkpoints(job);
  return true;
}

std::int64_t Scheduler::keep_finished_results(std::int64_t campaign_id) {
  std::int64_t kept = 0;
  std::set<std::string> seen;
  for (const auto& link : store_.campaign_runs(campaign_id)) {
    if (link.status != db::RunState::running || !seen.insert(link.run_hash).second) continue;
    const auto record = store_.get_run(link.run_hash);
    if (!record || record->run.status != db::RunState::running) continue;
    const Job job = make_job(link.run_hash, record->run.scene_json, record->run.attempts);
    kept += keep_finished_result(campaign_id, job);
  }
  return kept;
}

// Runs this campaign left running when its orchestrator stopped: the executor takes back the
// ones it still holds; the others are queued again (their attempt is spent, not their result).
void Scheduler::recover(std::int64_t campaign_id) {
  std::set<std::string> seen;
  std::int64_t requeued = 0, adopted = 0, kept = 0;
  for (const auto& link : store_.campaign_runs(campaign_id)) {
    if (link.status != db::RunState::running || !seen.insert(link.run_hash).second) continue;
    const auto record = store_.get_run(link.run_hash);
    if (!record || record->run.status != db::RunState::running) continue;
    Job job = make_job(link.run_hash, record->run.scene_json, record->run.attempts);
    if (record->run.worker_pid && executor_.adopt(job, JobHandle{*record->run.worker_pid})) {
      in_flight_[link.run_hash] = {job, JobHandle{*record->run.worker_pid}};
      ++adopted;
      continue;
    }
    if (keep_finished_result(campaign_id, job)) {
      ++kept;
      continue;
    }
    store_.fail_or_requeue(link.run_hash, "requeued: the orchestrator that ran it stopped",
                           kAlwaysRequeue);
    ++requeued;
  }
  if (requeued + adopted + kept > 0) {
    store_.add_event("campaign_resumed",
                     std::to_string(requeued) + " interrupted runs queued again, " +
                         std::to_string(adopted) + " adopted, " + std::to_string(kept) +
                         " finished results kept",
                     campaign_id);
  }
}

bool Scheduler::launch_next(std::int64_t campaign_id) {
  const auto run = store_.claim_next_run(campaign_id, ::getpid());
  if (!run) return false;
  Job job = make_job(run->hash, run->scene_json, run->attempts);
  JobHandle handle;
  try {
    handle = executor_.submit(job);
  } catch (const std::exception& e) {
    retry(campaign_id, run->hash, "cannot start a worker: " + std::string(e.what()),
          options_.max_attempts);
    return true;
  }
  store_.set_run_worker(run->hash, handle.id, campaign_id);
  in_flight_[run->hash] = {std::move(job), handle};
  return true;
}

// Cancellations arrive through the store (CLI, API, another process): a cancelled campaign
// stops all its workers, a run cancelled on its own stops its worker.
void Scheduler::check_store(std::int64_t campaign_id, bool& cancelling) {
  const auto campaign = store_.get_campaign(campaign_id);
  if (campaign && campaign->status == db::CampaignStatus::cancelled && !cancelling) {
    cancelling = true;
    for (auto& [hash, f] : in_flight_) executor_.cancel(f.handle);
    store_.add_event("campaign_cancelling",
                     "stopping " + std::to_string(in_flight_.size()) + " running workers",
                     campaign_id);
    return;
  }
  for (auto& [hash, f] : in_flight_) {
    const auto record = store_.get_run(hash);
    if (record && record->run.status != db::RunState::running) executor_.cancel(f.handle);
  }
}

void Scheduler::retry(std::int64_t campaign_id, const std::string& hash, const std::string& reason,
                      int max_attempts) {
  const auto next = store_.fail_or_requeue(hash, reason, max_attempts);
  const char* kind = next == db::RunState::queued      ? "run_retry"
                     : next == db::RunState::cancelled ? "run_cancelled"
                                                        : "run_failed";
  store_.add_event(kind, reason, campaign_id, hash);
}

// Records a worker's result that says the run finished (ok or unstable); false for any other.
bool Scheduler::record_finished(std::int64_t campaign_id, const FinishedJob& f,
                                const nlohmann::json& result) {
  const db::RunResult r = result_from_json(result, f.wall_s);
  if (r.status != db::RunState::done && r.status != db::RunState::unstable) return false;
  store_.record_result(f.run_hash, r);
  clear_checkpoints(make_job(f.run_hash, "", f.attempt));
  if (r.status == db::RunState::unstable)
    store_.add_event("run_unstable", r.reason, campaign_id, f.run_hash);
  return true;
}

void Scheduler::finish(std::int64_t campaign_id, const FinishedJob& f) {
  in_flight_.erase(f.run_hash);
  if (f.resumed_from_step >= 0)
    store_.add_event("run_resumed",
                     "attempt " + std::to_string(f.attempt) + " resumed from step " +
                         std::to_string(f.resumed_from_step) + " (a checkpoint)",
                     campaign_id, f.run_hash);
  const auto record = store_.get_run(f.run_hash);
  if (!record || record->run.status != db::RunState::running) {
    // Cancelled on its own while it ran: the store already says so.
    store_.add_event("run_stopped", "worker stopped after the run was cancelled", campaign_id,
                     f.run_hash);
    return;
  }
  const std::string attempt = " (attempt " + std::to_string(f.attempt) + ")";
  // A worker that finished before the stop reached it (ok or unstable, a valid result): its
  // result stands. Queueing it again would compute the run a second time after a restart.
  if (f.cancelled && f.end == FinishedJob::End::exited &&
      worker::exit_code_has_result(f.exit_code)) {
    if (const auto result = worker::read_result(f.result_path);
        result && record_finished(campaign_id, f, *result))
      return;
  }
  if (f.cancelled) {
    const std::string account = "; " + stopped_worker_account(f);
    if (options_.stop && options_.stop->load()) {
      retry(campaign_id, f.run_hash, "requeued: the orchestrator was stopped" + account,
            kAlwaysRequeue);
    } else {
      // A cancelled campaign: the run is cancelled unless another active campaign wants it.
      retry(campaign_id, f.run_hash, "cancelled with its campaign" + account, kAlwaysRequeue);
    }
    return;
  }
  if (f.timed_out) {
    retry(campaign_id, f.run_hash,
          "timed out after " + std::to_string(static_cast<long long>(options_.run_timeout_s)) +
              " s" + attempt,
          options_.max_attempts);
    return;
  }
  if (f.end == FinishedJob::End::signalled) {
    retry(campaign_id, f.run_hash, "worker killed by " + signal_name(f.signal) + attempt,
          options_.max_attempts);
    return;
  }
  if (f.end == FinishedJob::End::lost) {
    retry(campaign_id, f.run_hash, "worker lost: " + f.error + attempt, options_.max_attempts);
    return;
  }
  const auto result = worker::read_result(f.result_path);
  if (f.exit_code == kExitInvalid) {
    // Invalid input does not get better with retries.
    retry(campaign_id, f.run_hash, "invalid job: " + f.error, 1);
    return;
  }
  if (result && worker::exit_code_has_result(f.exit_code) &&
      record_finished(campaign_id, f, *result))
    return;
  std::string reason = "worker exited with code " + std::to_string(f.exit_code);
  if (result && !result->value("reason", "").empty()) {
    reason += ": " + result->value("reason", "");
  } else if (!result) {
    reason += ", no valid result.json";
    if (!f.error.empty()) reason += ": " + f.error;
  }
  retry(campaign_id, f.run_hash, reason + attempt, options_.max_attempts);
}

void Scheduler::report(std::int64_t campaign_id, bool force) {
  if (!options_.on_progress) return;
  const double now = monotonic_seconds();
  if (!force && last_report_ >= 0 && now - last_report_ < 0.25) return;
  last_report_ = now;
  options_.on_progress(campaign_state(store_, campaign_id));
}

db::CampaignStatus Scheduler::run(std::int64_t campaign_id) {
  const auto campaign = store_.get_campaign(campaign_id);
  if (!campaign) throw InputError("id", "no campaign with id " + std::to_string(campaign_id));
  if (campaign->status == db::CampaignStatus::cancelled) return db::CampaignStatus::cancelled;
  store_.set_campaign_status(campaign_id, db::CampaignStatus::running);
  store_.add_event("campaign_started", "orchestrator pid " + std::to_string(::getpid()),
                   campaign_id);
  recover(campaign_id);

  const auto stopping = [&] { return options_.stop && options_.stop->load(); };
  bool cancelling = false, stop_sent = false;
  double last_check = monotonic_seconds();
  for (;;) {
    if (stopping() && !stop_sent) {
      stop_sent = true;
      if (executor_.keeps_jobs_when_stopped()) {
        // Cluster jobs run on; their runs stay running in the store and the next start adopts
        // them.
        in_flight_.clear();
        break;
      }
      for (auto& [hash, f] : in_flight_) executor_.cancel(f.handle);
    }
    if (monotonic_seconds() - last_check >= options_.store_check_s) {
      check_store(campaign_id, cancelling);
      last_check = monotonic_seconds();
    }
    bool queue_empty = false;
    while (!cancelling && !stop_sent && executor_.running() < executor_.slots()) {
      if (!launch_next(campaign_id)) {
        queue_empty = true;
        break;
      }
    }
    if (in_flight_.empty()) {
      if (cancelling || stop_sent || queue_empty) break;
      continue;
    }
    for (const auto& f : executor_.poll(options_.poll_s)) finish(campaign_id, f);
    report(campaign_id, false);
  }

  db::CampaignStatus final_status = db::CampaignStatus::running;
  const auto now = store_.get_campaign(campaign_id);
  if (now && now->status == db::CampaignStatus::cancelled) {
    final_status = db::CampaignStatus::cancelled;
  } else if (!stop_sent) {
    const auto p = store_.campaign_progress(campaign_id);
    if (p.finished()) {
      final_status = p.failed > 0 ? db::CampaignStatus::failed : db::CampaignStatus::done;
      store_.set_campaign_status(campaign_id, final_status);
    }
  }
  store_.add_event("campaign_" + std::string(final_status == db::CampaignStatus::running
                                                 ? "stopped"
                                                 : db::to_string(final_status)),
                   "", campaign_id);
  report(campaign_id, true);
  return final_status;
}

}  // namespace ss::campaign
