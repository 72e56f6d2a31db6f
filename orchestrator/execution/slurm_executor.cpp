// The Slurm executor: the array task's batch script, and the executor itself, which buffers
// submissions into job arrays, follows them through squeue, scontrol and the tasks' status
// files, submits interrupted tries again to continue from their checkpoints, cancels them,
// and adopts them again after a restart.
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

std::string minutes_for(double timeout_s) {
  const double m = std::ceil(std::max(1.0, timeout_s) / 60.0);
  return std::to_string(static_cast<long long>(std::min(m, 365.0 * 24 * 60)));
}

json step_or_null(std::optional<std::int64_t> step) { return step ? json(*step) : json(); }

std::string shell_quoted_words(const std::vector<std::string>& words) {
  std::string line;
  for (const auto& w : words) line += (line.empty() ? "\"" : " \"") + w + "\"";
  return line;
}

// The words of `full` after its first `prefix.size()` ones, which must be `prefix`: how the
// worker's command line grows with each checkpoint setting, as worker_command builds it.
std::vector<std::string> words_after(const std::vector<std::string>& prefix,
                                     const std::vector<std::string>& full) {
  if (full.size() < prefix.size() || !std::equal(prefix.begin(), prefix.end(), full.begin()))
    throw std::logic_error("worker_command no longer appends the checkpoint flags");
  return {full.begin() + static_cast<std::ptrdiff_t>(prefix.size()), full.end()};
}

// The worker's command line as worker_command builds it, with the task script's variables for
// values: without checkpoints, then the words that --checkpoint and each interval add (the
// script appends those whose setting is on).
struct ScriptWorkerWords {
  std::string base, checkpoint, every_s, every_steps;
};
ScriptWorkerWords script_worker_words() {
  const std::string job = worker::job_file("$root", "$hash");
  const std::string ckdir = worker::checkpoint_dir("$root", "$hash");
  const auto command = [&](std::string every_s, std::string every_steps, bool with_dir) {
    return worker::worker_command(
        "$worker", job, "$out", std::string_view("$threads"),
        with_dir ? worker::WorkerCheckpointArgs{ckdir, std::move(every_s), std::move(every_steps)}
                 : worker::WorkerCheckpointArgs{});
  };
  const auto base = command("0", "0", false), with_dir = command("0", "0", true);
  return {shell_quoted_words(base), shell_quoted_words(words_after(base, with_dir)),
          shell_quoted_words(words_after(with_dir, command("$every_s", "0", true))),
          shell_quoted_words(words_after(with_dir, command("0", "$every_steps", true)))};
}

}  // namespace

// The script's text is constant (nothing a user typed is in it); its paths, file names, checks
// and the worker's command line are generated once from the worker protocol's constants, so
// the task finds the job folder exactly where the executors put it. What it is run with arrives
// as its arguments and is used quoted. (tests/reliability/no_shell.sh allows this one shebang,
// by its first line.)
const std::string& slurm_task_script() {
  const std::string out = worker::attempt_dir("$root", "$hash", "$attempt");
  const std::string status = worker::attempt_file("$out", kSlurmStatusFile);
  const ScriptWorkerWords words = script_worker_words();
  static const std::string script = R"SH(#!/bin/bash
# A spreadsense array task, written by spreadsense. Constant text: every value arrives as an
# argument and is used quoted. $1 batch dir (its manifest has one "HASH ATTEMPT" line per task),
# $2 spreadsense binary, $3 threads, $4 shared dir, $5 1 if the worker checkpoints into the
# run's checkpoint folder (0: not), $6 and $7 its interval in seconds and in steps (0: the
# worker's default; not by steps).
set -u
# The time-limit warning (sbatch --signal=B:USR1@T) reaches this shell only, so it is trapped
# from the start (USR1 would end the script) and passed on as SIGTERM once the worker runs: to
# the process group this shell leads (slurmstepd makes the batch shell its leader; outside
# Slurm there is no such group and nothing is sent). The worker checkpoints and exits
# cancelled; the shells here ignore TERM. A warning before the worker runs is only recorded:
# the time limit's own SIGTERM then stops the worker.
warned=false; running=false
trap 'warned=true; if $running; then kill -TERM -- "-$$" 2>/dev/null; fi' USR1
if [ $# -ne 7 ]; then
  echo "spreadsense: the task script takes 7 arguments, got $#" >&2
  exit 2
fi
batch="$1"; worker="$2"; threads="$3"; root="$4"
checkpoints="$5"; every_s="$6"; every_steps="$7"
task="${SLURM_ARRAY_TASK_ID:?spreadsense: not run as an array task}"
line=$(sed -n "$((task + 1))p" "$batch/manifest")
hash="${line%% *}"; attempt="${line##* }"
if ! [[ "$hash" =~ ^[0-9a-f]{1,)SH" +
                                    std::to_string(worker::kMaxHashLength) +
                                    R"SH(}$ && "$attempt" =~ ^[0-9]{1,)SH" +
                                    std::to_string(std::to_string(worker::kMaxAttempt).size()) +
                                    R"SH(}$ ]]; then
  echo "spreadsense: bad manifest line $((task + 1)) in $batch/manifest" >&2
  exit 2
fi
if ! [[ "$threads" =~ ^[0-9]{1,3}$ && "$checkpoints" =~ ^[01]$ && "$every_s" =~ ^[0-9]{1,9}$ &&
        "$every_steps" =~ ^[0-9]{1,13}$ ]]; then
  echo "spreadsense: bad task arguments: threads '$threads', checkpoints '$checkpoints'," \
    "every_s '$every_s', every_steps '$every_steps'" >&2
  exit 2
fi
out=")SH" + out + R"SH("
mkdir -p "$out" || exit 1
command=()SH" + words.base + R"SH()
if [ "$checkpoints" = 1 ]; then
  command+=()SH" + words.checkpoint +
                                    R"SH()
  [ "$every_s" = 0 ] || command+=()SH" +
                                    words.every_s + R"SH()
  [ "$every_steps" = 0 ] || command+=()SH" +
                                    words.every_steps + R"SH()
fi
status=")SH" + status + R"SH("
rm -f "$status.rc"
started=$(date +%s.%N)
# scancel and the time limit send SIGTERM to every process of the job, the worker included (it
# stops at its next step, checkpoints and writes its result); the shells only have to outlive
# it to write the status file. They ignore TERM (the worker gets the default action back)
# rather than trapping it: a wait interrupted by a trap lost the exit status of a worker that
# ended while the trap ran (bash 5.2 then reports 143 or -1, not the worker's 4). So the worker
# is waited for by a subshell without traps, which writes its exit status to a file; this
# shell's wait may be cut short by the USR1 trap, and is repeated.
trap '' TERM INT
(
  ( trap - TERM INT; exec "${command[@]}" ) >")SH" +
                                    worker::attempt_file("$out", worker::kStdoutLog) +
                                    R"SH(" 2>")SH" +
                                    worker::attempt_file("$out", worker::kStderrLog) + R"SH(" &
  wait "$!"
  echo "$?" >"$status.rc"
) &
waiter=$!
running=true
wait "$waiter"; waited=$?
while kill -0 "$waiter" 2>/dev/null; do wait "$waiter"; waited=$?; done
rc=$(cat "$status.rc" 2>/dev/null)
[[ "$rc" =~ ^[0-9]{1,3}$ ]] || rc=$waited
rm -f "$status.rc"
ended=$(date +%s.%N)
printf '{"exit_code":%d,"started_s":%s,"ended_s":%s,"slurm_job_id":%d,"array_job_id":%d,"array_task_id":%d,"time_limit_signal":%s}\n' \
  "$rc" "$started" "$ended" "${SLURM_JOB_ID:-0}" "${SLURM_ARRAY_JOB_ID:-0}" "$task" "$warned" \
  >"$status.tmp" && mv -f "$status.tmp" "$status"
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
                                                    double timeout_s,
                                                    const CheckpointPolicy& checkpoints) const {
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
  if (const std::string signal = signal_arg(timeout_s); !signal.empty()) args.push_back(signal);
  if (!options_.partition.empty()) args.push_back("--partition=" + options_.partition);
  for (const auto& o : options_.extra_sbatch) args.push_back(o);
  args.push_back(batch_dir + "/task.sh");
  args.push_back(batch_dir);
  for (auto& a : slurm_task_arguments(options_, checkpoints)) args.push_back(std::move(a));
  return args;
}

// sbatch(1), --signal=[{R|B}:]<sig_num>[@sig_time]: "By default all job steps will be signaled,
// but not the batch shell itself"; "Use the "B:" option to signal only the batch shell, none of
// the other processes will be signaled". The worker is no job step of its own (no srun): it is
// a child of the batch shell, inside the batch step, so --signal=TERM@T would reach nothing of
// ours (slurmd leaves the batch step out: KILL_STEPS_ONLY). Hence B:, to the shell, which
// passes it on to the worker. Not B:TERM: the shell ignores TERM on purpose (scancel and the
// time limit send it to the worker directly, and a trapped TERM interrupted the shell's wait,
// see the script); USR1 is trapped for this alone, and status.json records that it came. "The
// signal may be sent up to 60 seconds earlier than specified" (slurmctld looks every 30 s and
// sends it when the end is within sig_time + 30 s), so at most half a derived limit.
std::string SlurmExecutor::signal_arg(double timeout_s) const {
  if (options_.signal_before_s <= 0) return {};
  std::int64_t before = options_.signal_before_s;
  if (options_.time_limit.empty())
    before = std::min<std::int64_t>(before, std::stoll(minutes_for(timeout_s)) * 60 / 2);
  return "--signal=B:USR1@" + std::to_string(before);
}

std::string SlurmExecutor::checkpoint_dir(const Job& job) const {
  if (!worker::is_valid_hash(job.run_hash)) return {};
  return worker::checkpoint_dir(options_.shared_dir, job.run_hash);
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

// Buffered jobs go out as arrays, one per checkpoint policy (the script's arguments are the
// array's): jobs of one scheduler share one, so usually a single array.
void SlurmExecutor::flush_submissions() {
  for (;;) {
    std::vector<Task*> batch;
    for (auto& [id, t] : tasks_) {
      if (!t.array_job.empty() || t.submit_error || t.cancel_requested) continue;
      if (!batch.empty() && slurm_task_arguments(options_, t.job.checkpoints) !=
                                slurm_task_arguments(options_, batch.front()->job.checkpoints))
        continue;
      batch.push_back(&t);
    }
    if (batch.empty()) return;
    submit_array(batch);  // each of them leaves with an array job or a submit error
  }
}

void SlurmExecutor::submit_array(const std::vector<Task*>& batch) {
  const std::string batch_dir =
      options_.shared_dir + "/batches/" + std::to_string(batch.front()->handle.id);
  double timeout_s = 0;
  std::string manifest;
  for (Task* t : batch) {
    manifest += t->job.run_hash + " " + std::to_string(t->job.attempt) + "\n";
    timeout_s = std::max(timeout_s, t->job.timeout_s);
    // Before the try can write one: what a later checkpoint is measured against.
    t->checkpoint_at_submit = newest_checkpoint_step(checkpoint_dir(t->job));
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
        run_command(sbatch_args(batch_dir, batch.size(), timeout_s, batch.front()->job.checkpoints),
                    options_.tool_timeout_s);
    // --parsable prints "JOBID" or "JOBID;CLUSTER".
    const std::string id = r.out.substr(0, r.out.find_first_of(";\r\n"));
    if (r.rc == 0 && is_decimal(id)) {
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
    t.batch_dir = batch_dir;
    t.submitted = monotonic_seconds();
    write_record(t);
  }
}

// What a restarted orchestrator adopts the job by, and the attempt's tries so far. Only
// adoption after a restart needs it (this orchestrator tracks the job in memory): a write that
// fails is not fatal.
void SlurmExecutor::write_record(const Task& t) const {
  json record = {{"handle", t.handle.id},
                 {"try", t.tries},
                 {"earlier_tries", t.earlier_tries},
                 {"earlier_wall_s", t.earlier_wall_s}};
  record["checkpoint_step_at_submit"] = step_or_null(t.checkpoint_at_submit);
  if (t.array_job.empty()) {
    record["resubmitting"] = true;  // decided, not yet accepted by sbatch
  } else {
    record["array_job_id"] = t.array_job;
    record["array_task_id"] = t.index;
    record["batch_dir"] = t.batch_dir;
  }
  try {
    write_file_atomic(worker::attempt_file(t.out_dir, kSlurmRecordFile), record.dump() + "\n");
  } catch (const std::exception&) {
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

FinishedJob SlurmExecutor::finish(const Task& t, const TaskEnd& end) const {
  FinishedJob f = finished_job(t);
  apply_task_end(end, f);
  f.wall_s = t.earlier_wall_s + end.wall_s.value_or(monotonic_seconds() - t.submitted);
  if (!f.error.empty() && !t.array_job.empty()) f.error += " (Slurm job " + slurm_id(t) + ")";
  const WorkerLog log = read_worker_log(t.out_dir);
  f.resumed_from_step = log.resumed_from_step;
  // The worker's own last words, as the local executor reports them.
  if (f.end == FinishedJob::End::exited && f.exit_code != 0) {
    if (!log.error.empty()) f.error = log.error;
    if (f.error.empty()) {
      const auto text = read_file_if_readable(worker::attempt_file(t.out_dir, worker::kStderrLog));
      f.error = text_tail(text.value_or(""), 600);
    }
  }
  return f;
}

bool SlurmExecutor::continues(const Task& t, const TaskEnd& end) const {
  return t.job.checkpoints.enabled &&
         continues_from_checkpoint(end, newest_checkpoint_step(checkpoint_dir(t.job)),
                                   t.checkpoint_at_submit);
}

// The try is recorded in slurm.json, its logs kept as try-N.*.log, its status and (cancelled)
// result removed, and the task waits for the next sbatch: same handle, attempt and folder.
void SlurmExecutor::resubmit(Task& t, const TaskEnd& end) {
  json entry = {{"try", t.tries},
                {"slurm_job", slurm_id(t)},
                {"state", slurm_state_name(end.state)},
                {"time_limit_signal", end.warned},
                {"wall_s", end.wall_s.value_or(monotonic_seconds() - t.submitted)}};
  const std::optional<int> code = end.status_exit_code ? end.status_exit_code : end.slurm_exit_code;
  entry["exit_code"] = code ? json(*code) : json();
  entry["checkpoint_step_at_submit"] = step_or_null(t.checkpoint_at_submit);
  entry["checkpoint_step_at_end"] = step_or_null(newest_checkpoint_step(checkpoint_dir(t.job)));
  const std::int64_t resumed = read_worker_log(t.out_dir).resumed_from_step;
  entry["resumed_from_step"] = resumed >= 0 ? json(resumed) : json();
  t.earlier_tries.push_back(entry);
  t.earlier_wall_s += entry["wall_s"].get<double>();
  const std::string prefix = "try-" + std::to_string(t.tries) + ".";
  for (const std::string_view log : {worker::kStdoutLog, worker::kStderrLog})
    std::rename(worker::attempt_file(t.out_dir, log).c_str(),
                worker::attempt_file(t.out_dir, prefix + std::string(log)).c_str());
  for (const std::string_view f : {worker::kResultFile, kSlurmStatusFile})
    std::remove(worker::attempt_file(t.out_dir, f).c_str());
  t.array_job.clear();
  t.index = 0;
  t.batch_dir.clear();
  t.missing_since = -1;
  t.cancel_sent = false;
  t.tries += 1;
  write_record(t);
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
  const auto queued = squeue_tasks(tool("squeue"), arrays, options_.tool_timeout_s);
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
      const ScontrolAnswer answer =
          scontrol_task(tool("scontrol"), slurm_id(t), t.index, options_.tool_timeout_s);
      if (answer.says == ScontrolAnswer::Says::ended) {
        end = answer.end;
      } else if (answer.says == ScontrolAnswer::Says::not_over) {
        t.missing_since = -1;
      } else if (answer.says == ScontrolAnswer::Says::forgot) {
        end = end_from_status_file(t, now);
        lost = !end && now - t.missing_since >= options_.lost_after_s;
      }  // unreachable: wait
    }
    bool over = lost;
    if (lost) {
      FinishedJob f = finished_job(t);
      f.end = FinishedJob::End::lost;
      f.cancelled = t.cancel_requested;
      f.error = "Slurm no longer knows job " + slurm_id(t) + " and it left no status file";
      f.wall_s = t.earlier_wall_s + now - t.submitted;
      finished.push_back(std::move(f));
    } else if (end) {
      end->cancel_requested = t.cancel_requested;
      const TaskEnd e = with_task_files(t.out_dir, *end);
      if (continues(t, e)) {
        resubmit(t, e);  // the next flush sends it out again
      } else {
        finished.push_back(finish(t, e));
        over = true;
      }
    }
    if (over) {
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
      flush_submissions();  // tries that continue from their checkpoint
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
  Task t;
  t.job = job;
  t.handle = handle;
  t.out_dir = worker::attempt_dir(options_.shared_dir, job.run_hash, job.attempt);
  t.submitted = monotonic_seconds();
  auto record = read_json_object_file(worker::attempt_file(t.out_dir, kSlurmRecordFile));
  // No record: the previous orchestrator died before sbatch accepted the job.
  if (!record || !adopt_record(t, *record)) return false;
  last_ticket_ = std::max(last_ticket_, handle.id);
  tasks_[handle.id] = std::move(t);
  return true;
}

// Fills `t` from its slurm.json; false when the record is not this submission's, or its job is
// gone from Slurm without a status file (finished long ago without a trace, or never ran).
bool SlurmExecutor::adopt_record(Task& t, json& record) {
  if (!record["handle"].is_number_integer() || record["handle"].get<std::int64_t>() != t.handle.id)
    return false;
  if (record["try"].is_number_integer()) t.tries = std::max(1, record["try"].get<int>());
  if (record["earlier_tries"].is_array()) t.earlier_tries = record["earlier_tries"];
  if (record["earlier_wall_s"].is_number())
    t.earlier_wall_s = record["earlier_wall_s"].get<double>();
  if (record["checkpoint_step_at_submit"].is_number_integer())
    t.checkpoint_at_submit = record["checkpoint_step_at_submit"].get<std::int64_t>();
  // A try that was to continue from its checkpoint: the next flush submits it.
  if (record["resubmitting"].is_boolean() && record["resubmitting"].get<bool>()) return true;
  if (!record["array_job_id"].is_string() || !record["array_task_id"].is_number_unsigned())
    return false;
  t.array_job = record["array_job_id"].get<std::string>();
  if (!is_decimal(t.array_job)) return false;
  t.index = record["array_task_id"].get<std::size_t>();
  if (record["batch_dir"].is_string()) t.batch_dir = record["batch_dir"].get<std::string>();
  // Still known to Slurm, or finished with a status file: ours to report.
  if (!read_json_object_file(worker::attempt_file(t.out_dir, kSlurmStatusFile))) {
    const auto s = run_command({tool("scontrol"), "--oneliner", "show", "job", slurm_id(t)},
                               options_.tool_timeout_s);
    if (says_invalid_job(s)) return false;
  }
  return true;
}

}  // namespace ss::campaign
