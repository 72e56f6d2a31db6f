#pragma once
// Runs on a Slurm cluster. The scheduler's submit() calls are buffered and go out together, at
// the next poll(), as one job array (`sbatch --parsable --array=0-K%N`); each array task runs
// `spreadsense worker` on its own job file, found through the batch's manifest, and writes
// result.json and status.json into the shared directory. Status comes from squeue, then
// `scontrol show job`, then the status files: never from sacct, which needs accounting.
//
// Nothing the user typed reaches a shell: the batch script is a constant; the paths and numbers
// it needs arrive as its arguments (sbatch passes argv through) and are validated first; sbatch,
// squeue, scontrol and scancel are started through the shared process layer
// (engine/util/subprocess.hpp) with argument vectors.
//
// Jobs outlive the orchestrator. A handle is a ticket that the job's attempt directory records
// next to its Slurm job id (slurm.json), so a restarted orchestrator adopts a queued or running
// job instead of submitting it again.
//
// Long runs outlive their time limit. sbatch --signal warns each task signal_before_s before its
// limit; the task script passes SIGTERM on to the worker, which checkpoints into the run's
// checkpoint folder and exits cancelled. A task stopped that way, by its time limit, by
// preemption or by a node failure is submitted again as the same attempt (same folder, one
// Slurm job per try, slurm.json lists the earlier tries) while each try leaves a later
// checkpoint than the one it started from; the scheduler sees one job, which reports the step
// its last try resumed from.
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "orchestrator/execution/executor.hpp"
#include "orchestrator/execution/slurm_state.hpp"

namespace ss::campaign {

struct SlurmExecutorOptions {
  std::string worker_binary;  // the spreadsense binary, at the same path on every compute node
  std::string shared_dir;     // absolute, visible at the same path on the compute nodes
  std::string bin_dir;        // sbatch & co. live here; empty: $SS_SLURM_BIN, else PATH
  std::string partition;      // empty: the cluster's default partition
  std::string time_limit;     // sbatch --time (M, M:S, H:M:S, D-H, D-H:M, D-H:M:S); empty: from
                              // the campaign's run_timeout_s, rounded up to whole minutes
  int cpus_per_run = 1;       // --cpus-per-task, and the worker's --threads
  int array_throttle = 0;     // at most this many tasks of one array at once (%N); 0: no limit
  std::vector<std::string> extra_sbatch;  // --key=value tokens, e.g. --account=proj --mem=4G
  std::size_t max_jobs = 100;             // runs in flight on the cluster (queued or running)
  double poll_interval_s = 2;             // the least time between two looks at squeue
  double lost_after_s = 60;    // a task Slurm no longer knows, with no status file, is lost then
  double tool_timeout_s = 60;  // an sbatch/squeue/scontrol/scancel that hangs is killed then
  // The time-limit warning (sbatch --signal=B:USR1@S): this long before its limit a task's
  // worker is told to checkpoint and stop, so that it continues in a new submission. At most
  // half the limit derived from run_timeout_s; 0: no warning (the limit's own SIGTERM then
  // stops the worker, with Slurm's KillWait to write its checkpoint).
  int signal_before_s = 120;
};

// A Slurm time limit (--slurm-time syntax) in seconds, rounded up to whole minutes as Slurm
// keeps it; 0 is "no limit". nullopt: not a time limit.
std::optional<std::int64_t> slurm_time_limit_seconds(const std::string& time_limit);

// bin_dir/name, or the first `name` on PATH.
std::string slurm_tool_path(const std::string& bin_dir, const std::string& name);

// Throws InputError naming the setting (as its command-line flag) and what it accepts.
void validate(const SlurmExecutorOptions& options);

// The batch script every array task runs: constant text. Arguments: $1 the batch directory
// (holding `manifest`, one "HASH ATTEMPT" line per task), $2 the worker binary, $3 threads,
// $4 the shared directory, $5 "1" if the worker checkpoints into the run's checkpoint folder
// ("0": not), $6 and $7 its interval in seconds and in steps ("0": the worker's default; not by
// steps). It passes the time-limit warning (SIGUSR1) on to the worker as SIGTERM and records in
// status.json whether it came.
const std::string& slurm_task_script();
// The script's arguments after the batch directory, for jobs checkpointing by `checkpoints`.
std::vector<std::string> slurm_task_arguments(const SlurmExecutorOptions& options,
                                              const CheckpointPolicy& checkpoints);

class SlurmExecutor : public Executor {
 public:
  explicit SlurmExecutor(SlurmExecutorOptions options);  // validates; throws InputError
  ~SlurmExecutor() override = default;  // jobs on the cluster are left to run: adopt() them
  SlurmExecutor(const SlurmExecutor&) = delete;
  SlurmExecutor& operator=(const SlurmExecutor&) = delete;

  std::size_t slots() const override { return options_.max_jobs; }
  std::size_t running() const override { return tasks_.size(); }
  JobHandle submit(const Job& job) override;
  std::vector<FinishedJob> poll(double wait_s) override;
  void cancel(const JobHandle& handle) override;
  std::optional<JobProgress> progress(const JobHandle& handle) const override;
  bool adopt(const Job& job, const JobHandle& handle) override;
  bool keeps_jobs_when_stopped() const override { return true; }
  std::string checkpoint_dir(const Job& job) const override;

  // The sbatch argument vector for an array of `count` tasks (tests read it).
  std::vector<std::string> sbatch_args(const std::string& batch_dir, std::size_t count,
                                       double timeout_s, const CheckpointPolicy& checkpoints) const;
  // The --signal=... argument for tasks of that run timeout (empty: none).
  std::string signal_arg(double timeout_s) const;

 private:
  struct Task {
    Job job;
    JobHandle handle;
    std::string out_dir;
    std::string array_job;  // empty until sbatch accepted it
    std::size_t index = 0;  // its array task id
    std::string batch_dir;
    double submitted = 0;
    bool cancel_requested = false, cancel_sent = false;
    double missing_since = -1;                // when Slurm first no longer knew it
    std::optional<std::string> submit_error;  // sbatch refused its array
    int tries = 1;                            // submissions of this attempt (this one included)
    std::optional<std::int64_t> checkpoint_at_submit;  // the newest step when this try went out
    nlohmann::json earlier_tries = nlohmann::json::array();  // as slurm.json lists them
    double earlier_wall_s = 0;                               // their run time
  };
  std::string tool(const std::string& name) const;
  std::string slurm_id(const Task& t) const { return t.array_job + "_" + std::to_string(t.index); }
  void flush_submissions();
  void submit_array(const std::vector<Task*>& batch);
  void flush_cancels();
  void refresh(std::vector<FinishedJob>& finished);
  std::optional<TaskEnd> end_from_status_file(Task& t, double now) const;
  FinishedJob finished_job(const Task& t) const;  // handle, hash, attempt and result path
  FinishedJob finish(const Task& t, const TaskEnd& end) const;
  // An interrupted try that left a later checkpoint goes out again as the same attempt.
  bool continues(const Task& t, const TaskEnd& end) const;
  void resubmit(Task& t, const TaskEnd& end);
  void write_record(const Task& t) const;  // slurm.json
  bool adopt_record(Task& t, nlohmann::json& record);

  SlurmExecutorOptions options_;
  std::string bin_dir_;
  std::map<std::int64_t, Task> tasks_;  // by handle id
  std::int64_t last_ticket_ = 0;
  double last_refresh_ = -1e18;
};

}  // namespace ss::campaign
