// Reading Slurm: job states as squeue and scontrol print them, scontrol's records, its "no such
// job" answers, what a finished task's state means for the scheduler, and whether an
// interrupted task continues from its checkpoint.
#include "orchestrator/execution/slurm_state.hpp"

#include <signal.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <regex>
#include <set>
#include <sstream>

#include "engine/util/file_io.hpp"
#include "engine/worker/protocol.hpp"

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

namespace {

const std::map<std::string, SlurmState>& state_names() {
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
  return names;
}

}  // namespace

SlurmState parse_slurm_state(const std::string& text) {
  const std::string s = text.substr(0, text.find_first_of(" \t\r\n+"));
  const auto it = state_names().find(s);
  return it == state_names().end() ? SlurmState::unknown : it->second;
}

const char* slurm_state_name(SlurmState state) {
  // The first name of each state (several Slurm names read as pending or running).
  for (const auto& [name, s] : state_names())
    if (s == state && is_final(s)) return name.c_str();
  switch (state) {
    case SlurmState::pending:
      return "PENDING";
    case SlurmState::running:
      return "RUNNING";
    case SlurmState::completing:
      return "COMPLETING";
    case SlurmState::suspended:
      return "SUSPENDED";
    default:
      return "UNKNOWN";
  }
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

bool was_interrupted(const TaskEnd& e) {
  if (e.cancel_requested || e.result_finished) return false;
  switch (e.state) {
    case SlurmState::timeout:
    case SlurmState::preempted:
    case SlurmState::node_fail:
      return true;
    case SlurmState::completed:
    case SlurmState::failed:
    case SlurmState::special_exit:
    case SlurmState::unknown: {  // unknown: Slurm forgot the task; its status file speaks
      const std::optional<int> code = e.status_exit_code ? e.status_exit_code : e.slurm_exit_code;
      return code && *code == kExitCancelled;
    }
    default:  // CANCELLED (by us or a user), OUT_OF_MEMORY, BOOT_FAIL, DEADLINE, ...
      return false;
  }
}

bool continues_from_checkpoint(const TaskEnd& end, std::optional<std::int64_t> newest_step_now,
                               std::optional<std::int64_t> newest_step_at_submit) {
  if (!was_interrupted(end) || !newest_step_now) return false;
  return !newest_step_at_submit || *newest_step_now > *newest_step_at_submit;
}

std::optional<std::int64_t> newest_checkpoint_step(const std::string& dir) {
  std::optional<std::int64_t> newest;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.find(".tmp") != std::string::npos || !entry.is_regular_file(ec)) continue;
    const auto digit = [&](std::size_t i) {
      return i < name.size() && std::isdigit(static_cast<unsigned char>(name[i]));
    };
    for (std::size_t i = 0; i < name.size();) {
      if (!digit(i)) {
        ++i;
        continue;
      }
      std::size_t j = i;
      while (digit(j)) ++j;
      if (j - i <= 18)
        newest = std::max<std::int64_t>(newest.value_or(-1), std::stoll(name.substr(i, j - i)));
      i = j;
    }
  }
  return newest;
}

// 1. squeue: every task still queued or running, one line each (--array).
std::optional<std::map<std::string, SlurmState>> squeue_tasks(const std::string& squeue,
                                                              const std::set<std::string>& arrays,
                                                              double timeout_s) {
  std::string list;
  for (const auto& a : arrays) list += (list.empty() ? "" : ",") + a;
  const auto q = run_command(
      {squeue, "--noheader", "--array", "--jobs=" + list, "--format=%F|%K|%T"}, timeout_s);
  if (q.rc != 0 && !says_invalid_job(q)) return std::nullopt;  // Slurm unreachable
  std::map<std::string, SlurmState> queued;
  std::istringstream lines(q.rc == 0 ? q.out : "");
  for (std::string line; std::getline(lines, line);) {
    const auto a = line.find('|'), b = line.rfind('|');
    if (a == std::string::npos || a == b) continue;
    queued[line.substr(0, a) + "_" + line.substr(a + 1, b - a - 1)] =
        parse_slurm_state(line.substr(b + 1));
  }
  return queued;
}

// 2. scontrol: a task that left the queue is remembered for MinJobAge (300 s default).
ScontrolAnswer scontrol_task(const std::string& scontrol, const std::string& slurm_id,
                             std::size_t index, double timeout_s) {
  const auto s = run_command({scontrol, "--oneliner", "show", "job", slurm_id}, timeout_s);
  std::optional<std::map<std::string, std::string>> fields;
  if (s.rc == 0) {
    std::istringstream records(s.out);
    for (std::string rec; std::getline(records, rec);) {
      auto f = scontrol_fields(rec);
      // A pending array's record covers several tasks; a split one names its task id.
      if (f.count("ArrayTaskId") && f["ArrayTaskId"] != std::to_string(index) &&
          f["ArrayTaskId"].find_first_of("-,") == std::string::npos)
        continue;
      fields = std::move(f);
      break;
    }
  }
  ScontrolAnswer answer;
  if (fields && fields->count("JobState")) {
    answer.end.state = parse_slurm_state((*fields)["JobState"]);
    if (!is_final(answer.end.state)) {
      answer.says = ScontrolAnswer::Says::not_over;
      return answer;
    }
    answer.says = ScontrolAnswer::Says::ended;
    const std::string code = (*fields)["ExitCode"];
    const auto colon = code.find(':');
    if (colon != std::string::npos && is_decimal(code.substr(0, colon)) &&
        is_decimal(code.substr(colon + 1))) {
      answer.end.slurm_exit_code = std::stoi(code.substr(0, colon));
      answer.end.slurm_signal = std::stoi(code.substr(colon + 1));
    }
    return answer;
  }
  answer.says = s.rc != 0 && !says_invalid_job(s) ? ScontrolAnswer::Says::unreachable
                                                  : ScontrolAnswer::Says::forgot;
  return answer;
}

TaskEnd with_task_files(const std::string& out_dir, TaskEnd end) {
  const auto result = worker::read_result(worker::attempt_file(out_dir, worker::kResultFile));
  end.result_valid = result.has_value();
  if (result) {
    const RunOutcome outcome = worker::result_outcome(*result);
    end.result_finished = outcome == RunOutcome::Ok || outcome == RunOutcome::Unstable;
  }
  auto status = read_json_object_file(worker::attempt_file(out_dir, kSlurmStatusFile));
  if (status && (*status)["exit_code"].is_number_integer())
    end.status_exit_code = (*status)["exit_code"].get<int>();
  if (status && (*status)["time_limit_signal"].is_boolean())
    end.warned = (*status)["time_limit_signal"].get<bool>();
  if (status && status->value("ended_s", 0.0) > 0)
    end.wall_s = status->value("ended_s", 0.0) - status->value("started_s", 0.0);
  return end;
}

WorkerLog read_worker_log(const std::string& out_dir) {
  WorkerLog log;
  std::istringstream out(
      read_file_if_readable(worker::attempt_file(out_dir, worker::kStdoutLog)).value_or(""));
  for (std::string line; std::getline(out, line);) {
    const auto event = worker::parse_event_line(line);
    if (event && event->kind == worker::Event::Kind::error) log.error = event->message;
    if (event && event->kind == worker::Event::Kind::resumed) log.resumed_from_step = event->step;
  }
  return log;
}

bool is_decimal(const std::string& s) {
  return !s.empty() && s.size() <= 18 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace ss::campaign
