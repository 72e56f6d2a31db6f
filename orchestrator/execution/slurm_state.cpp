// Reading Slurm: job states as squeue and scontrol print them, scontrol's records, its "no such
// job" answers, and what a finished task's state means for the scheduler.
#include "orchestrator/execution/slurm_state.hpp"

#include <signal.h>

#include <algorithm>
#include <cctype>
#include <regex>
#include <sstream>

namespace ss::campaign {

bool says_invalid_job(const CommandResult& r) {
  if (r.rc <= 0) return false;
  std::string text = r.err + r.out;
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::regex not_found(R"(job [0-9_\[\]]+ not found)");
  return text.find("invalid job id") != std::string::npos || std::regex_search(text, not_found);
}

std::map<std::string, std::string> scontrol_fields(const std::string& line) {
  std::map<std::string, std::string> out;
  std::istringstream in(line);
  std::string word;
  while (in >> word) {
    const auto eq = word.find('=');
    if (eq != std::string::npos && eq > 0) out.emplace(word.substr(0, eq), word.substr(eq + 1));
  }
  return out;
}

SlurmState parse_slurm_state(const std::string& text) {
  std::string s = text.substr(0, text.find_first_of(" \t\r\n+"));
  static const std::map<std::string, SlurmState> names = {
      {"PENDING", SlurmState::pending},
      {"REQUEUED", SlurmState::pending},
      {"REQUEUE_HOLD", SlurmState::pending},
      {"REQUEUE_FED", SlurmState::pending},
      {"RESV_DEL_HOLD", SlurmState::pending},
      {"CONFIGURING", SlurmState::pending},
      {"RUNNING", SlurmState::running},
      {"RESIZING", SlurmState::running},
      {"SIGNALING", SlurmState::running},
      {"STAGE_OUT", SlurmState::completing},
      {"COMPLETING", SlurmState::completing},
      {"SUSPENDED", SlurmState::suspended},
      {"STOPPED", SlurmState::suspended},
      {"COMPLETED", SlurmState::completed},
      {"FAILED", SlurmState::failed},
      {"TIMEOUT", SlurmState::timeout},
      {"NODE_FAIL", SlurmState::node_fail},
      {"OUT_OF_MEMORY", SlurmState::out_of_memory},
      {"PREEMPTED", SlurmState::preempted},
      {"CANCELLED", SlurmState::cancelled},
      {"BOOT_FAIL", SlurmState::boot_fail},
      {"DEADLINE", SlurmState::deadline},
      {"SPECIAL_EXIT", SlurmState::special_exit},
      {"REVOKED", SlurmState::revoked},
  };
  const auto it = names.find(s);
  return it == names.end() ? SlurmState::unknown : it->second;
}

bool is_final(SlurmState s) {
  switch (s) {
    case SlurmState::pending:
    case SlurmState::running:
    case SlurmState::completing:
    case SlurmState::suspended:
    case SlurmState::unknown:
      return false;
    default:
      return true;
  }
}

void apply_task_end(const TaskEnd& e, FinishedJob& f) {
  const auto exited = [&](int code) {
    f.end = FinishedJob::End::exited;
    f.exit_code = code;
  };
  // The task's own status file knows the worker's exit code best; Slurm's is the batch
  // script's, which passes the worker's on.
  const auto exit_code = [&]() -> std::optional<int> {
    if (e.status_exit_code) return e.status_exit_code;
    return e.slurm_exit_code;
  };
  switch (e.state) {
    case SlurmState::completed:
    case SlurmState::failed:
    case SlurmState::special_exit:
    case SlurmState::unknown: {  // unknown: Slurm forgot the task; its status file speaks
      if (!e.status_exit_code && e.slurm_signal != 0) {  // killed before it could say
        f.end = FinishedJob::End::signalled;
        f.signal = e.slurm_signal;
        break;
      }
      if (!exit_code()) {
        f.end = FinishedJob::End::lost;
        f.error = "the task ended without a status file and Slurm gave no exit code";
        break;
      }
      exited(*exit_code());
      if (*exit_code() == 0 && !e.result_valid)
        f.error = "Slurm task reported success but wrote no valid result.json";
      break;
    }
    case SlurmState::timeout:
    case SlurmState::deadline:
      f.end = FinishedJob::End::signalled;
      f.signal = SIGTERM;
      f.timed_out = true;
      break;
    case SlurmState::cancelled:
      if (e.cancel_requested) {
        f.end = FinishedJob::End::signalled;
        f.signal = SIGTERM;
        f.cancelled = true;
      } else {
        // Someone else's scancel: counted against the run's attempts, so it cannot loop.
        f.end = FinishedJob::End::lost;
        f.error = "cancelled outside spreadsense (scancel by a user or an administrator)";
      }
      break;
    case SlurmState::node_fail:
      f.end = FinishedJob::End::lost;
      f.error = "Slurm NODE_FAIL: the node running the task failed";
      break;
    case SlurmState::preempted:
      f.end = FinishedJob::End::lost;
      f.error = "Slurm PREEMPTED: the task gave way to a higher-priority job";
      break;
    case SlurmState::boot_fail:
      f.end = FinishedJob::End::lost;
      f.error = "Slurm BOOT_FAIL: the node failed to boot";
      break;
    case SlurmState::out_of_memory:
      f.end = FinishedJob::End::lost;
      f.error = "Slurm OUT_OF_MEMORY: the task exceeded its memory (give --slurm-option=--mem=...)";
      break;
    case SlurmState::revoked:
      f.end = FinishedJob::End::lost;
      f.error = "Slurm REVOKED: the job was revoked (federation)";
      break;
    default:
      f.end = FinishedJob::End::lost;
      f.error = "the task is not over (internal error)";
  }
  if (e.cancel_requested && f.end != FinishedJob::End::exited) f.cancelled = true;
}

}  // namespace ss::campaign
