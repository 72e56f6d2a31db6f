#pragma once
// What Slurm says about a job: its states (squeue %T, scontrol JobState), scontrol's records and
// "no such job" answers, how a finished task's state, exit code and status file map onto the
// scheduler's FinishedJob, and whether a task that was stopped before its end (time limit,
// preemption, node failure) continues from its checkpoint as the same attempt.
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>

#include "engine/util/subprocess.hpp"
#include "orchestrator/execution/executor.hpp"

namespace ss::campaign {

// Slurm's own files in an attempt folder: the task's exit status (written by the task script)
// and what a restarted orchestrator adopts the job by, with the attempt's earlier tries (each
// one's Slurm job, state, exit code and checkpoint steps; their logs are kept beside as
// try-N.stdout.log and try-N.stderr.log).
inline constexpr std::string_view kSlurmStatusFile = "status.json";
inline constexpr std::string_view kSlurmRecordFile = "slurm.json";

// Slurm job states, as squeue %T and scontrol JobState print them.
enum class SlurmState {
  pending,
  running,
  completing,
  suspended,  // not over yet
  completed,
  failed,
  timeout,
  node_fail,
  out_of_memory,
  preempted,
  cancelled,
  boot_fail,
  deadline,
  special_exit,
  revoked,
  unknown
};
SlurmState parse_slurm_state(const std::string& text);  // "CANCELLED by 0" reads as cancelled
bool is_final(SlurmState state);
const char* slurm_state_name(SlurmState state);  // as Slurm prints it: "TIMEOUT"; "UNKNOWN"

// What a finished task says, from Slurm and its status file.
struct TaskEnd {
  SlurmState state = SlurmState::unknown;
  std::optional<int> status_exit_code;  // from status.json
  std::optional<int> slurm_exit_code;   // scontrol ExitCode=A:S, the A
  int slurm_signal = 0;                 // the S
  bool cancel_requested = false;        // cancel() asked for it
  bool result_valid = false;            // result.json holds a JSON object
  bool result_finished = false;         // ... whose status says the run ended (ok, unstable)
  bool warned = false;                  // the task script got the time-limit warning signal
  std::optional<double> wall_s;         // the task's run time, from status.json
};
// Fills end, exit_code, signal, timed_out, cancelled and error of `f`, so the scheduler's retry
// policy applies: timeouts and deadlines are timeouts, node failures, preemption, boot
// failures and running out of memory are lost workers (retried), a completed task without a
// valid result.json is a failure, and a cancellation spreadsense asked for is a cancellation.
void apply_task_end(const TaskEnd& end, FinishedJob& f);

// Asking Slurm, each tool run with run_command and `timeout_s`.
// 1. squeue: every task of `arrays` still queued or running, by "ARRAYJOB_TASK"; nullopt when
// Slurm does not answer.
std::optional<std::map<std::string, SlurmState>> squeue_tasks(const std::string& squeue,
                                                              const std::set<std::string>& arrays,
                                                              double timeout_s);
// 2. scontrol, for a task that is not in squeue's list.
struct ScontrolAnswer {
  enum class Says { ended, not_over, unreachable, forgot } says = Says::forgot;
  TaskEnd end;  // for ended: state and Slurm's exit code
};
ScontrolAnswer scontrol_task(const std::string& scontrol, const std::string& slurm_id,
                             std::size_t index, double timeout_s);

// The task's own files in its attempt folder: `end` completed with its status.json (exit code,
// run time, the warning) and result.json.
TaskEnd with_task_files(const std::string& out_dir, TaskEnd end);
// What the worker's stdout (the task writes it to the attempt folder) says: its last error
// event's message, and the step it resumed from (-1: from the start).
struct WorkerLog {
  std::string error;
  std::int64_t resumed_from_step = -1;
};
WorkerLog read_worker_log(const std::string& out_dir);

// Digits only, at most 18: a Slurm job id, an exit code.
bool is_decimal(const std::string& s);

// Whether the task was stopped before its run ended, by no request of spreadsense's: Slurm's
// time limit (TIMEOUT), preemption or a node failure, or a SIGTERM that the worker answered by
// checkpointing and exiting cancelled (exit kExitCancelled: the time-limit warning of
// sbatch --signal, a node being drained). Not a cancellation asked for by cancel() or by a
// user's scancel (CANCELLED), nor a task whose worker wrote its finished result.
bool was_interrupted(const TaskEnd& end);
// Whether such a task continues as the same attempt (resubmitted; the scheduler's attempt count
// is unchanged): it was interrupted and the run's newest checkpoint (its step) is later than the
// newest when this try was submitted; nullopt: none. Without progress it ends as it would
// without checkpoints, and the scheduler's retry policy decides.
bool continues_from_checkpoint(const TaskEnd& end, std::optional<std::int64_t> newest_step_now,
                               std::optional<std::int64_t> newest_step_at_submit);
// The step of the newest checkpoint in a run's checkpoint folder: the largest number in the
// name of a file there (the worker names them checkpoint-step-<15-digit step>.ssckpt, see
// engine/scenes/run_checkpoints.cpp), temporary files of unfinished writes (".tmp") aside;
// nullopt when there is none (or no folder).
std::optional<std::int64_t> newest_checkpoint_step(const std::string& dir);

// Slurm's answer for a job id it no longer (or never) knew: "Invalid job id specified", or, for
// a task of an array whose pending rest was cancelled, "Job 12_5 not found".
bool says_invalid_job(const CommandResult& r);

// Key=Value pairs of `scontrol -o show job` (one line per record).
std::map<std::string, std::string> scontrol_fields(const std::string& line);

}  // namespace ss::campaign
