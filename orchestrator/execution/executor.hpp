#pragma once
// Where runs execute. The scheduler hands an executor jobs and collects finished ones; it never
// learns whether they ran as local processes or as Slurm jobs. An executor only runs
// `spreadsense worker --job FILE --out DIR` and reports how it ended; what the result means
// (done, retry, failed) is the scheduler's business.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace ss::campaign {

// How a campaign's workers checkpoint (the campaign's `limits`). Never part of a run's identity.
struct CheckpointPolicy {
  bool enabled = true;  // workers checkpoint into the run's folder; a new attempt resumes there
  std::int64_t every_s = 0;      // wall-clock seconds; 0: the worker's default (300 s for a
                                 // run estimated over 10 min, else only when it is stopped)
  std::int64_t every_steps = 0;  // 0: not by steps
  bool keep_last = false;        // keep the newest checkpoint once the result is stored
};

struct Job {
  std::string run_hash;    // also names the job's directory
  std::string scene_json;  // the resolved scene, written to the job file
  int attempt = 1;         // the store's attempts count after the claim: one out dir per attempt
  double timeout_s = 3600;
  CheckpointPolicy checkpoints;
};

// The executor's name for a submitted job: a local pid, a Slurm job id. `id` fits the store's
// worker_pid column so a restarted orchestrator can hand it back to adopt().
struct JobHandle {
  std::int64_t id = 0;
  bool operator==(const JobHandle&) const = default;
};

struct JobProgress {
  std::string phase;
  double fraction = 0;
  double eta_s = -1;
};

struct FinishedJob {
  JobHandle handle;
  std::string run_hash;
  int attempt = 0;
  enum class End { exited, signalled, lost } end = End::exited;
  int exit_code = -1;       // for exited
  int signal = 0;           // for signalled
  bool timed_out = false;   // stopped by the executor for exceeding Job::timeout_s
  bool cancelled = false;   // stopped by cancel()
  std::string result_path;  // where the worker writes result.json (may not exist)
  std::string error;        // the worker's {"event":"error"} message or stderr tail, if any
  std::int64_t resumed_from_step = -1;  // the worker's {"event":"resumed"}; -1: from the start
  double wall_s = 0;
};

class Executor {
 public:
  virtual ~Executor() = default;
  // How many jobs it will run at once; submit() is called only while running() < slots().
  virtual std::size_t slots() const = 0;
  virtual std::size_t running() const = 0;
  // Starts the job; throws std::runtime_error if it cannot (the scheduler retries the run).
  virtual JobHandle submit(const Job& job) = 0;
  // Jobs that ended since the last call, waiting up to wait_s for the first. Enforces timeouts.
  virtual std::vector<FinishedJob> poll(double wait_s) = 0;
  // Asks the job to stop; it is reported by poll() with cancelled = true once it has.
  virtual void cancel(const JobHandle& handle) = 0;
  virtual std::optional<JobProgress> progress(const JobHandle& handle) const = 0;
  // After an orchestrator restart: takes over a job a previous orchestrator submitted, if it is
  // still alive in this executor (Slurm). false: it is gone and the run must be queued again.
  virtual bool adopt(const Job& job, const JobHandle& handle) = 0;
  // Whether its jobs outlive the orchestrator (Slurm): a stopped scheduler then leaves them
  // running, for the next start to adopt, instead of stopping them.
  virtual bool keeps_jobs_when_stopped() const { return false; }
  // After an orchestrator restart: where this job's worker writes its result.json, so a run that
  // finished while no orchestrator was watching keeps its result; empty where it cannot tell.
  virtual std::string result_path(const Job& job) const {
    (void)job;
    return {};
  }
  // The run's checkpoint folder (shared by its attempts), which the scheduler clears once the
  // result is stored; empty where it cannot reach it.
  virtual std::string checkpoint_dir(const Job& job) const {
    (void)job;
    return {};
  }
};

}  // namespace ss::campaign
