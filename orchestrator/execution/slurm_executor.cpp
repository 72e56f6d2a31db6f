// The Slurm executor: the array task's batch script, and the executor itself, which buffers
// submissions into job arrays, follows them through squeue, scontrol and the tasks' status
// files, cancels them, and adopts them again after a restart.
#include "orchestrator/execution/slurm_executor.hpp"

#include <signal.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "engine/input_error.hpp"
#include "engine/util/clock.hpp"
#include "engine/util/file_io.hpp"
#include "engine/util/subprocess.hpp"
#include "engine/worker/protocol.hpp"

namespace ss::campaign {

namespace {

bool is_digits(const std::string& s) {
  return !s.empty() && s.size() <= 18 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

std::string minutes_for(double timeout_s) {
  const double m = std::ceil(std::max(1.0, timeout_s) / 60.0);
  return std::to_string(static_cast<long long>(std::min(m, 365.0 * 24 * 60)));
}

std::string shell_quoted_words(const std::vector<std::string>& words) {
  std::string line;
  for (const auto& w : words) line += (line.empty() ? "\"" : " \"") + w + "\"";
  return line;
}

}  // namespace

// The script's text is constant (nothing a user typed is in it); its paths, file names and
// checks are generated once from the worker protocol's constants, so the task finds the job
// folder exactly where the executors put it. What it is run with arrives as its arguments and
// is used quoted. (tests/reliability/no_shell.sh allows this one shebang, by its first line.)
const std::string& slurm_task_script() {
  const std::string out = worker::attempt_dir("$root", "$hash", "$attempt");
  const std::string worker_line = shell_quoted_words(worker::worker_command(
      "$worker", worker::job_file("$root", "$hash"), "$out", std::string_view("$threads")));
  const std::string status = worker::attempt_file("$out", kSlurmStatusFile);
  static const std::string script = R"SH(#!/bin/bash
# A spreadsense array task, written by spreadsense. Constant text: every value arrives as an
# argument and is used quoted. $1 batch dir (its manifest has one "HASH ATTEMPT" line per task),
# $2 spreadsense binary, $3 threads, $4 shared dir.
set -u
batch="$1"; worker="$2"; threads="$3"; root="$4"
task="${SLURM_ARRAY_TASK_ID:?spreadsense: not run as an array task}"
line=$(sed -n "$((task + 1))p" "$batch/manifest")
hash="${line%% *}"; attempt="${line##* }"
if ! [[ "$hash" =~ ^[0-9a-f]{1,)SH" +
                                    std::to_string(worker::kMaxHashLength) +
                                    R"SH(}$ && "$attempt" =~ ^[0-9]{1,)SH" +
                                    std::to_string(std::to_string(worker::kMaxAttempt).size()) +
                                    R"SH(}$ && "$threads" =~ ^[0-9]{1,3}$ ]]; then
  echo "spreadsense: bad manifest line $((task + 1)) in $batch/manifest" >&2
  exit 2
fi
out=")SH" + out + R"SH("
mkdir -p "$out" || exit 1
started=$(date +%s.%N)
)SH" + worker_line +
                                    R"SH( \
  >")SH" + worker::attempt_file("$out", worker::kStdoutLog) +
                                    R"SH(" 2>")SH" +
                                    worker::attempt_file("$out", worker::kStderrLog) + R"SH(" &
pid=$!
# scancel and the time limit send SIGTERM to every process of the job, the worker included (it
# stops at its next step and writes its result); this script only has to outlive it to write
# the status file. It ignores the signals (from here: the worker keeps the default action)
# rather than trapping them: a wait interrupted by a trap lost the worker's exit status when
# the worker ended while the trap ran (bash 5.2 then reports 143 or -1, not the worker's 4).
trap '' TERM INT
wait "$pid"; rc=$?
ended=$(date +%s.%N)
printf '{"exit_code":%d,"started_s":%s,"ended_s":%s,"slurm_job_id":%d,"array_job_id":%d,"array_task_id":%d}\n' \
  "$rc" "$started" "$ended" "${SLURM_JOB_ID:-0}" "${SLURM_ARRAY_JOB_ID:-0}" "$task" \
  >")SH" + status + R"SH(.tmp" && mv -f ")SH" +
                                    status + R"SH(.tmp" ")SH" + status + R"SH("
exit "$rc"
)SH";
  return script;
}

SlurmExecutor::SlurmExecutor(SlurmExecutorOptions options) : options_(std::move(options)) {
  if (options_.bin_dir.empty())
    if (const char* env = std::getenv("SS_SLURM_BIN"); env && *env) options_.bin_dir = env;
  validate(options_);
  while (options_.shared_dir.size() > 1 && options_.shared_dir.back() == '/')
    options_.shared_dir.pop_back();
  make_directories(options_.shared_dir + "/batches");
}

std::string SlurmExecutor::tool(const std::string& name) const {
  return slurm_tool_path(options_.bin_dir, name);
}

std::vector<std::string> SlurmExecutor::sbatch_args(const std::string& batch_dir, std::size_t count,
                                                    double timeout_s) const {
  std::string array = "--array=0-" + std::to_string(count - 1);
  if (options_.array_throttle > 0) array += "%" + std::to_string(options_.array_throttle);
  std::vector<std::string> args = {
      tool("sbatch"),
      "--parsable",
      array,
      "--job-name=spreadsense",
      "--ntasks=1",
      "--cpus-per-task=" + std::to_string(options_.cpus_per_run),
      "--time=" + (options_.time_limit.empty() ? minutes_for(timeout_s) : options_.time_limit),
      "--chdir=" + batch_dir,
      "--output=" + batch_dir + "/task-%a.out"};
  if (!options_.partition.empty()) args.push_back("--partition=" + options_.partition);
  for (const auto& o : options_.extra_sbatch) args.push_back(o);
  args.insert(args.end(), {batch_dir + "/task.sh", batch_dir, options_.worker_binary,
                           std::to_string(options_.cpus_per_run), options_.shared_dir});
  return args;
}

JobHandle SlurmExecutor::submit(const Job& job) {
  if (!worker::is_valid_hash(job.run_hash))
    throw std::runtime_error("run hash '" + job.run_hash + "' is not lowercase hex");
  if (!worker::is_valid_attempt(job.attempt))
    throw std::runtime_error("attempt " + std::to_string(job.attempt) + " out of range");
  const std::string out_dir = worker::attempt_dir(options_.shared_dir, job.run_hash, job.attempt);
  make_directories(out_dir);
  write_file_atomic(worker::job_file(options_.shared_dir, job.run_hash), job.scene_json);
  // Never read a previous submission's files as this one's.
  for (const std::string_view f : {worker::kResultFile, kSlurmStatusFile, kSlurmRecordFile})
    std::remove(worker::attempt_file(out_dir, f).c_str());

  // Tickets: microseconds since the epoch, strictly increasing, so they stay unique across
  // orchestrator restarts.
  last_ticket_ = std::max(last_ticket_ + 1, unix_microseconds());
  Task t;
  t.job = job;
  t.handle = JobHandle{last_ticket_};
  t.out_dir = out_dir;
  t.submitted = monotonic_seconds();
  tasks_[t.handle.id] = std::move(t);
  return JobHandle{last_ticket_};
}

void SlurmExecutor::flush_submissions() {
  std::vector<Task*> batch;
  for (auto& [id, t] : tasks_)
    if (t.array_job.empty() && !t.submit_error && !t.cancel_requested) batch.push_back(&t);
  if (batch.empty()) return;
  const std::string batch_dir =
      options_.shared_dir + "/batches/" + std::to_string(batch.front()->handle.id);
  double timeout_s = 0;
  std::string manifest;
  for (const Task* t : batch) {
    manifest += t->job.run_hash + " " + std::to_string(t->job.attempt) + "\n";
    timeout_s = std::max(timeout_s, t->job.timeout_s);
  }
  std::string error;
  try {
    make_directories(batch_dir);
    write_file_atomic(batch_dir + "/manifest", manifest);
    write_file_atomic(batch_dir + "/task.sh", slurm_task_script());
    ::chmod((batch_dir + "/task.sh").c_str(), 0755);
  } catch (const std::exception& e) {
    error = e.what();
  }
  std::string array_job;
  if (error.empty()) {
    const auto r =
        run_command(sbatch_args(batch_dir, batch.size(), timeout_s), options_.tool_timeout_s);
    // --parsable prints "JOBID" or "JOBID;CLUSTER".
    const std::string id = r.out.substr(0, r.out.find_first_of(";\r\n"));
    if (r.rc == 0 && is_digits(id)) {
      array_job = id;
    } else {
      error = "sbatch failed" + (r.rc > 0 ? " (exit " + std::to_string(r.rc) + ")" : "") + ": " +
              text_tail(r.err.empty() ? r.out : r.err, 600);
    }
  }
  for (std::size_t i = 0; i < batch.size(); ++i) {
    Task& t = *batch[i];
    if (!error.empty()) {
      t.submit_error = error;
      continue;
    }
    t.array_job = array_job;
    t.index = i;
    // What a restarted orchestrator adopts the job by.
    const json record = {{"handle", t.handle.id},
                         {"array_job_id", array_job},
                         {"array_task_id", i},
                         {"batch_dir", batch_dir}};
    try {
      write_file_atomic(worker::attempt_file(t.out_dir, kSlurmRecordFile), record.dump() + "\n");
    } catch (const std::exception&) {
      // Only adoption after a restart needs it; this orchestrator tracks the job in memory.
    }
  }
}

void SlurmExecutor::flush_cancels() {
  std::vector<std::string> args = {tool("scancel")};
  for (auto& [id, t] : tasks_) {
    if (t.cancel_requested && !t.cancel_sent && !t.array_job.empty()) {
      args.push_back(slurm_id(t));
      t.cancel_sent = true;
    }
  }
  if (args.size() > 1) run_command(args, options_.tool_timeout_s);
}

FinishedJob SlurmExecutor::finished_job(const Task& t) const {
  FinishedJob f;
  f.handle = t.handle;
  f.run_hash = t.job.run_hash;
  f.attempt = t.job.attempt;
  f.result_path = worker::attempt_file(t.out_dir, worker::kResultFile);
  return f;
}

FinishedJob SlurmExecutor::finish(const Task& t, const TaskEnd& e) const {
  FinishedJob f = finished_job(t);
  TaskEnd end = e;
  end.result_valid = worker::read_result(f.result_path).has_value();
  const auto status = read_json_object_file(worker::attempt_file(t.out_dir, kSlurmStatusFile));
  if (status && status->contains("exit_code") && (*status)["exit_code"].is_number_integer())
    end.status_exit_code = (*status)["exit_code"].get<int>();
  apply_task_end(end, f);
  if (status && status->value("ended_s", 0.0) > 0)
    f.wall_s = status->value("ended_s", 0.0) - status->value("started_s", 0.0);
  else
    f.wall_s = monotonic_seconds() - t.submitted;
  if (!f.error.empty() && !t.array_job.empty()) f.error += " (Slurm job " + slurm_id(t) + ")";
  // The worker's own last words, as the local executor reports them.
  if (f.end == FinishedJob::End::exited && f.exit_code != 0) {
    std::istringstream out(
        read_file_if_readable(worker::attempt_file(t.out_dir, worker::kStdoutLog)).value_or(""));
    for (std::string line; std::getline(out, line);) {
      const auto event = worker::parse_event_line(line);
      if (event && event->kind == worker::Event::Kind::error) f.error = event->message;
    }
    if (f.error.empty()) {
      const auto log = read_file_if_readable(worker::attempt_file(t.out_dir, worker::kStderrLog));
      f.error = text_tail(log.value_or(""), 600);
    }
  }
  return f;
}

// 1. squeue: every task still queued or running, one line each (--array).
std::optional<std::map<std::string, SlurmState>> SlurmExecutor::queued_tasks(
    const std::set<std::string>& arrays) const {
  std::string list;
  for (const auto& a : arrays) list += (list.empty() ? "" : ",") + a;
  const auto q =
      run_command({tool("squeue"), "--noheader", "--array", "--jobs=" + list, "--format=%F|%K|%T"},
                  options_.tool_timeout_s);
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
SlurmExecutor::ScontrolAnswer SlurmExecutor::ask_scontrol(const Task& t) const {
  const auto s = run_command({tool("scontrol"), "--oneliner", "show", "job", slurm_id(t)},
                             options_.tool_timeout_s);
  std::optional<std::map<std::string, std::string>> fields;
  if (s.rc == 0) {
    std::istringstream records(s.out);
    for (std::string rec; std::getline(records, rec);) {
      auto f = scontrol_fields(rec);
      // A pending array's record covers several tasks; a split one names its task id.
      if (f.count("ArrayTaskId") && f["ArrayTaskId"] != std::to_string(t.index) &&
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
    if (colon != std::string::npos && is_digits(code.substr(0, colon)) &&
        is_digits(code.substr(colon + 1))) {
      answer.end.slurm_exit_code = std::stoi(code.substr(0, colon));
      answer.end.slurm_signal = std::stoi(code.substr(colon + 1));
    }
    return answer;
  }
  answer.says = s.rc != 0 && !says_invalid_job(s) ? ScontrolAnswer::Says::unreachable
                                                  : ScontrolAnswer::Says::forgot;
  return answer;
}

// 3. The status file, once Slurm no longer knows the task; nullopt while none is there.
std::optional<TaskEnd> SlurmExecutor::end_from_status_file(Task& t, double now) const {
  if (read_json_object_file(worker::attempt_file(t.out_dir, kSlurmStatusFile))) return TaskEnd{};
  if (t.cancel_sent) {
    // Cancelled while pending: it never ran, and Slurm drops such tasks at once.
    TaskEnd e;
    e.state = SlurmState::cancelled;
    return e;
  }
  if (t.missing_since < 0) t.missing_since = now;
  return std::nullopt;
}

void SlurmExecutor::refresh(std::vector<FinishedJob>& finished) {
  std::set<std::string> arrays;
  for (const auto& [id, t] : tasks_)
    if (!t.array_job.empty()) arrays.insert(t.array_job);
  if (arrays.empty()) return;
  const auto queued = queued_tasks(arrays);
  if (!queued) return;  // Slurm unreachable: conclude nothing

  const double now = monotonic_seconds();
  for (auto it = tasks_.begin(); it != tasks_.end();) {
    Task& t = it->second;
    if (t.array_job.empty()) {  // not on the cluster yet
      ++it;
      continue;
    }
    std::optional<TaskEnd> end;
    bool lost = false;
    const auto in_queue = queued->find(slurm_id(t));
    if (in_queue != queued->end() && !is_final(in_queue->second)) {
      t.missing_since = -1;
    } else if (in_queue != queued->end()) {
      end = TaskEnd{};
      end->state = in_queue->second;
    } else {
      const ScontrolAnswer answer = ask_scontrol(t);
      if (answer.says == ScontrolAnswer::Says::ended) {
        end = answer.end;
      } else if (answer.says == ScontrolAnswer::Says::not_over) {
        t.missing_since = -1;
      } else if (answer.says == ScontrolAnswer::Says::forgot) {
        end = end_from_status_file(t, now);
        lost = !end && now - t.missing_since >= options_.lost_after_s;
      }  // unreachable: wait
    }
    if (lost) {
      FinishedJob f = finished_job(t);
      f.end = FinishedJob::End::lost;
      f.cancelled = t.cancel_requested;
      f.error = "Slurm no longer knows job " + slurm_id(t) + " and it left no status file";
      f.wall_s = now - t.submitted;
      finished.push_back(std::move(f));
    } else if (end) {
      end->cancel_requested = t.cancel_requested;
      finished.push_back(finish(t, *end));
    }
    if (lost || end) {
      it = tasks_.erase(it);
    } else {
      ++it;
    }
  }
}

std::vector<FinishedJob> SlurmExecutor::poll(double wait_s) {
  std::vector<FinishedJob> finished;
  flush_submissions();
  flush_cancels();
  // Jobs that never reached Slurm end at once: sbatch refused them, or they were cancelled first.
  for (auto it = tasks_.begin(); it != tasks_.end();) {
    Task& t = it->second;
    if (t.array_job.empty() && (t.submit_error || t.cancel_requested)) {
      FinishedJob f = finished_job(t);
      f.end = t.submit_error ? FinishedJob::End::lost : FinishedJob::End::signalled;
      f.signal = t.submit_error ? 0 : SIGTERM;
      f.cancelled = t.cancel_requested;
      f.error = t.submit_error.value_or("");
      finished.push_back(std::move(f));
      it = tasks_.erase(it);
    } else {
      ++it;
    }
  }
  const double until = monotonic_seconds() + std::max(0.0, wait_s);
  for (;;) {
    if (monotonic_seconds() - last_refresh_ >= options_.poll_interval_s) {
      last_refresh_ = monotonic_seconds();
      refresh(finished);
    }
    if (!finished.empty() || tasks_.empty()) break;
    const double left = until - monotonic_seconds();
    if (left <= 0) break;
    const double next = last_refresh_ + options_.poll_interval_s - monotonic_seconds();
    std::this_thread::sleep_for(
        std::chrono::duration<double>(std::min(left, std::max(next, 0.01))));
  }
  return finished;
}

void SlurmExecutor::cancel(const JobHandle& handle) {
  const auto it = tasks_.find(handle.id);
  if (it != tasks_.end()) it->second.cancel_requested = true;
}

std::optional<JobProgress> SlurmExecutor::progress(const JobHandle& handle) const {
  const auto it = tasks_.find(handle.id);
  if (it == tasks_.end()) return std::nullopt;
  // The last progress line of the worker's stdout, which the task writes to the shared dir.
  std::ifstream f(worker::attempt_file(it->second.out_dir, worker::kStdoutLog),
                  std::ios::binary | std::ios::ate);
  if (!f) return std::nullopt;
  const std::streamoff size = f.tellg();
  const std::streamoff from = std::max<std::streamoff>(0, size - 4096);
  f.seekg(from);
  std::string text(static_cast<std::size_t>(size - from), '\0');
  f.read(text.data(), static_cast<std::streamsize>(text.size()));
  std::optional<JobProgress> p;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const auto event = worker::parse_event_line(line);
    if (event && event->kind == worker::Event::Kind::progress)
      p = JobProgress{event->phase, event->fraction, event->eta_s};
  }
  return p;
}

bool SlurmExecutor::adopt(const Job& job, const JobHandle& handle) {
  if (!worker::is_valid_hash(job.run_hash) || !worker::is_valid_attempt(job.attempt)) return false;
  const std::string out_dir = worker::attempt_dir(options_.shared_dir, job.run_hash, job.attempt);
  const auto record = read_json_object_file(worker::attempt_file(out_dir, kSlurmRecordFile));
  // No record: the previous orchestrator died before sbatch accepted the job.
  if (!record || !(*record)["handle"].is_number_integer() ||
      (*record)["handle"].get<std::int64_t>() != handle.id ||
      !(*record)["array_job_id"].is_string() || !(*record)["array_task_id"].is_number_unsigned())
    return false;
  const std::string array_job = (*record)["array_job_id"].get<std::string>();
  if (!is_digits(array_job)) return false;
  Task t;
  t.job = job;
  t.handle = handle;
  t.out_dir = out_dir;
  t.array_job = array_job;
  t.index = (*record)["array_task_id"].get<std::size_t>();
  t.submitted = monotonic_seconds();
  // Still known to Slurm, or finished with a status file: ours to report. Otherwise it is gone
  // (finished long ago without a trace, or never ran) and the run must be queued again.
  if (!read_json_object_file(worker::attempt_file(out_dir, kSlurmStatusFile))) {
    const auto s = run_command({tool("scontrol"), "--oneliner", "show", "job", slurm_id(t)},
                               options_.tool_timeout_s);
    if (says_invalid_job(s)) return false;
  }
  last_ticket_ = std::max(last_ticket_, handle.id);
  tasks_[handle.id] = std::move(t);
  return true;
}

}  // namespace ss::campaign
