#pragma once
// What Slurm says about a job: its states (squeue %T, scontrol JobState), scontrol's records and
// "no such job" answers, and how a finished task's state, exit code and status file map onto
// the scheduler's FinishedJob.
#include <map>
#include <optional>
#include <string>

#include "engine/util/subprocess.hpp"
#include "orchestrator/execution/executor.hpp"

namespace ss::campaign {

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

// What a finished task says, from Slurm and its status file.
struct TaskEnd {
  SlurmState state = SlurmState::unknown;
  std::optional<int> status_exit_code;  // from status.json
  std::optional<int> slurm_exit_code;   // scontrol ExitCode=A:S, the A
  int slurm_signal = 0;                 // the S
  bool cancel_requested = false;        // cancel() asked for it
  bool result_valid = false;            // result.json holds a JSON object
};
// Fills end, exit_code, signal, timed_out, cancelled and error of `f`, so the scheduler's retry
// policy applies: timeouts and deadlines are timeouts, node failures, preemption, boot
// failures and running out of memory are lost workers (retried), a completed task without a
// valid result.json is a failure, and a cancellation spreadsense asked for is a cancellation.
void apply_task_end(const TaskEnd& end, FinishedJob& f);

// Slurm's answer for a job id it no longer (or never) knew: "Invalid job id specified", or, for
// a task of an array whose pending rest was cancelled, "Job 12_5 not found".
bool says_invalid_job(const CommandResult& r);

// Key=Value pairs of `scontrol -o show job` (one line per record).
std::map<std::string, std::string> scontrol_fields(const std::string& line);

}  // namespace ss::campaign
