#include "orchestrator/slurm_executor.hpp"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "engine/util/clock.hpp"
#include "engine/util/file_io.hpp"
#include "engine/util/subprocess.hpp"
#include "engine/worker/protocol.hpp"
#include "engine/input_error.hpp"

namespace ss::campaign {

namespace {

bool is_digits(const std::string& s) {
  return !s.empty() && s.size() <= 18 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// A path that may travel as an argument and into sbatch's --output pattern: absolute, printable,
// no '%' (Slurm expands it in file names).
void check_path(const std::string& flag, const std::string& path) {
  if (path.empty() || path[0] != '/')
    throw InputError(flag, "must be an absolute path, got \"" + path + "\"");
  if (path.size() > 1024) throw InputError(flag, "must be at most 1024 characters");
  for (unsigned char c : path)
    if (c < 0x20 || c == 0x7f || c == '%')
      throw InputError(flag, "must not contain control characters or '%', got \"" + path + "\"");
}

// Slurm's answer for a job id it no longer (or never) knew: "Invalid job id specified", or, for
// a task of an array whose pending rest was cancelled, "Job 12_5 not found".
bool says_invalid_job(const CommandResult& r) {
  if (r.rc <= 0) return false;
  std::string text = r.err + r.out;
  std::transform(text.begin(), text.end(), text.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  static const std::regex not_found(R"(job [0-9_\[\]]+ not found)");
  return text.find("invalid job id") != std::string::npos ||
         std::regex_search(text, not_found);
}

// Key=Value pairs of `scontrol -o show job` (one line per record).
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

const std::set<std::string>& reserved_sbatch_keys() {
  // Set by the executor itself, or would turn the submission into something it does not track.
  static const std::set<std::string> keys = {
      "array",           "parsable",   "wrap",      "output", "error",  "input",
      "job-name",        "chdir",      "partition", "time",   "ntasks", "cpus-per-task",
      "ntasks-per-node", "dependency", "test-only", "wait",   "hold",   "export-file",
      "batch",           "help",       "usage",     "version"};
  return keys;
}

std::string minutes_for(double timeout_s) {
  const double m = std::ceil(std::max(1.0, timeout_s) / 60.0);
  return std::to_string(static_cast<long long>(std::min(m, 365.0 * 24 * 60)));
}

}  // namespace

void validate(const SlurmExecutorOptions& o) {
  check_path("--slurm-dir", o.shared_dir);
  check_path("worker binary", o.worker_binary);
  if (::access(o.worker_binary.c_str(), X_OK) != 0)
    throw InputError("worker binary", "'" + o.worker_binary + "' is not executable");
  if (!o.bin_dir.empty()) check_path("--slurm-bin", o.bin_dir);
  static const std::regex partition(R"([A-Za-z0-9_.-]{1,64}(,[A-Za-z0-9_.-]{1,64}){0,15})");
  if (!o.partition.empty() && !std::regex_match(o.partition, partition))
    throw InputError("--slurm-partition",
                     "must be a partition name of letters, digits, '_', '.' and '-' (or a "
                     "comma-separated list of them), got \"" +
                         o.partition + "\"");
  static const std::regex time(
      R"(\d{1,6}|\d{1,6}:\d{1,2}|\d{1,4}:\d{1,2}:\d{1,2}|\d{1,3}-\d{1,2}(:\d{1,2}(:\d{1,2})?)?)");
  if (!o.time_limit.empty() && !std::regex_match(o.time_limit, time))
    throw InputError("--slurm-time",
                     "must be a Slurm time limit: MINUTES, MINUTES:SECONDS, HOURS:MINUTES:SECONDS, "
                     "DAYS-HOURS, DAYS-HOURS:MINUTES or DAYS-HOURS:MINUTES:SECONDS, got \"" +
                         o.time_limit + "\"");
  if (o.cpus_per_run < 1 || o.cpus_per_run > 256)
    throw InputError("--slurm-cpus",
                     "must be an integer in [1, 256], got " + std::to_string(o.cpus_per_run));
  if (o.array_throttle < 0 || o.array_throttle > 100000)
    throw InputError("--slurm-throttle", "must be an integer in [0, 100000] (0: no limit), got " +
                                             std::to_string(o.array_throttle));
  if (o.max_jobs < 1 || o.max_jobs > 100000)
    throw InputError("--slurm-max-jobs",
                     "must be an integer in [1, 100000], got " + std::to_string(o.max_jobs));
  if (o.extra_sbatch.size() > 32)
    throw InputError("--slurm-option", "at most 32 extra sbatch options");
  static const std::regex option(
      R"(--([a-z][a-z0-9-]{0,39})=([A-Za-z0-9_.,:=@/+&|*!\[\]-]{1,200}))");
  for (const auto& token : o.extra_sbatch) {
    std::smatch m;
    if (!std::regex_match(token, m, option))
      throw InputError("--slurm-option",
                       "must be one --key=value token (key: lowercase letters, digits, '-'; value: "
                       "letters, digits and _ . , : = @ / + & | * ! [ ] -), got \"" +
                           token + "\"");
    if (reserved_sbatch_keys().count(m[1].str()))
      throw InputError("--slurm-option", "--" + m[1].str() +
                                             " is set by spreadsense itself (use the dedicated "
                                             "flag, if any), got \"" +
                                             token + "\"");
  }
  for (const char* name : {"sbatch", "squeue", "scontrol", "scancel"}) {
    const std::string path = slurm_tool_path(o.bin_dir, name);
    if (::access(path.c_str(), X_OK) != 0)
      throw InputError("--slurm-bin", "no executable " + std::string(name) + " at " + path +
                                          " (give the directory of the Slurm commands, or set "
                                          "SS_SLURM_BIN)");
  }
  if (!(o.poll_interval_s >= 0) || !(o.lost_after_s >= 0) || !(o.tool_timeout_s > 0))
    throw InputError("slurm timing", "intervals must be non-negative");
}

namespace {

// Slurm's own files in an attempt folder: the task's exit status (written by the task script)
// and what a restarted orchestrator adopts the job by.
constexpr std::string_view kStatusFile = "status.json";
constexpr std::string_view kSlurmRecordFile = "slurm.json";

std::string shell_quoted_words(const std::vector<std::string>& words) {
  std::string line;
  for (const auto& w : words) line += (line.empty() ? "\"" : " \"") + w + "\"";
  return line;
}

// The script's paths, file names and checks come from the worker protocol's constants; what
// it is run with arrives as its arguments and is used quoted.
std::string build_task_script() {
  const std::string out = worker::attempt_dir("$root", "$hash", "$attempt");
  const std::string worker_line = shell_quoted_words(worker::worker_command(
      "$worker", worker::job_file("$root", "$hash"), "$out", std::string_view("$threads")));
  const std::string status = worker::attempt_file("$out", kStatusFile);
  return R"SH(#!/bin/bash
# A spreadsense array task, written by spreadsense. Constant text: every value arrives as an
# argument and is used quoted. $1 batch dir (its manifest has one "HASH ATTEMPT" line per task),
# $2 spreadsense binary, $3 threads, $4 shared dir.
set -u
batch="$1"; worker="$2"; threads="$3"; root="$4"
task="${SLURM_ARRAY_TASK_ID:?spreadsense: not run as an array task}"
line=$(sed -n "$((task + 1))p" "$batch/manifest")
hash="${line%% *}"; attempt="${line##* }"
if ! [[ "$hash" =~ ^[0-9a-f]{1,)SH" + std::to_string(worker::kMaxHashLength) +
         R"SH(}$ && "$attempt" =~ ^[0-9]{1,)SH" +
         std::to_string(std::to_string(worker::kMaxAttempt).size()) +
         R"SH(}$ && "$threads" =~ ^[0-9]{1,3}$ ]]; then
  echo "spreadsense: bad manifest line $((task + 1)) in $batch/manifest" >&2
  exit 2
fi
out=")SH" + out + R"SH("
mkdir -p "$out" || exit 1
started=$(date +%s.%N)
)SH" + worker_line + R"SH( \
  >")SH" + worker::attempt_file("$out", worker::kStdoutLog) + R"SH(" 2>")SH" +
         worker::attempt_file("$out", worker::kStderrLog) + R"SH(" &
pid=$!
# scancel and the time limit send SIGTERM: pass it on and stay to write the status file.
trap 'kill -TERM "$pid" 2>/dev/null' TERM INT
while :; do
  wait "$pid"; rc=$?
  kill -0 "$pid" 2>/dev/null || break
done
ended=$(date +%s.%N)
printf '{"exit_code":%d,"started_s":%s,"ended_s":%s,"slurm_job_id":%d,"array_job_id":%d,"array_task_id":%d}\n' \
  "$rc" "$started" "$ended" "${SLURM_JOB_ID:-0}" "${SLURM_ARRAY_JOB_ID:-0}" "$task" \
  >")SH" + status + R"SH(.tmp" && mv -f ")SH" + status + R"SH(.tmp" ")SH" + status + R"SH("
exit "$rc"
)SH";
}

}  // namespace

const std::string& slurm_task_script() {
  static const std::string script = build_task_script();
  return script;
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

std::string slurm_tool_path(const std::string& bin_dir, const std::string& name) {
  if (!bin_dir.empty()) return bin_dir + "/" + name;
  if (const char* path = std::getenv("PATH")) {
    std::istringstream dirs(path);
    std::string dir;
    while (std::getline(dirs, dir, ':')) {
      if (dir.empty()) continue;
      const std::string candidate = dir + "/" + name;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    }
  }
  return "/usr/bin/" + name;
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
  for (const std::string_view f : {worker::kResultFile, kStatusFile, kSlurmRecordFile})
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

FinishedJob SlurmExecutor::finish(const Task& t, const TaskEnd& e) const {
  FinishedJob f;
  f.handle = t.handle;
  f.run_hash = t.job.run_hash;
  f.attempt = t.job.attempt;
  f.result_path = worker::attempt_file(t.out_dir, worker::kResultFile);
  TaskEnd end = e;
  end.result_valid = worker::read_result(f.result_path).has_value();
  const auto status = read_json_object_file(worker::attempt_file(t.out_dir, kStatusFile));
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

void SlurmExecutor::refresh(std::vector<FinishedJob>& finished) {
  std::set<std::string> arrays;
  for (const auto& [id, t] : tasks_)
    if (!t.array_job.empty()) arrays.insert(t.array_job);
  if (arrays.empty()) return;

  // 1. squeue: every task still queued or running, one line each (--array).
  std::string list;
  for (const auto& a : arrays) list += (list.empty() ? "" : ",") + a;
  const auto q =
      run_command({tool("squeue"), "--noheader", "--array", "--jobs=" + list, "--format=%F|%K|%T"},
               options_.tool_timeout_s);
  if (q.rc != 0 && !says_invalid_job(q)) return;  // Slurm unreachable: conclude nothing
  std::map<std::string, SlurmState> queued;       // "ARRAY_TASK"
  std::istringstream lines(q.rc == 0 ? q.out : "");
  for (std::string line; std::getline(lines, line);) {
    const auto a = line.find('|'), b = line.rfind('|');
    if (a == std::string::npos || a == b) continue;
    queued[line.substr(0, a) + "_" + line.substr(a + 1, b - a - 1)] =
        parse_slurm_state(line.substr(b + 1));
  }

  const double now = monotonic_seconds();
  for (auto it = tasks_.begin(); it != tasks_.end();) {
    Task& t = it->second;
    if (t.array_job.empty()) {
      ++it;
      continue;
    }
    const std::string id = slurm_id(t);
    std::optional<TaskEnd> end;
    const auto in_queue = queued.find(id);
    if (in_queue != queued.end() && !is_final(in_queue->second)) {
      t.missing_since = -1;
    } else if (in_queue != queued.end()) {
      end = TaskEnd{};
      end->state = in_queue->second;
    } else {
      // 2. scontrol: a task that left the queue is remembered for MinJobAge (300 s default).
      const auto s =
          run_command({tool("scontrol"), "--oneliner", "show", "job", id}, options_.tool_timeout_s);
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
      if (fields && fields->count("JobState")) {
        const SlurmState state = parse_slurm_state((*fields)["JobState"]);
        if (is_final(state)) {
          TaskEnd e;
          e.state = state;
          const std::string code = (*fields)["ExitCode"];
          const auto colon = code.find(':');
          if (colon != std::string::npos && is_digits(code.substr(0, colon)) &&
              is_digits(code.substr(colon + 1))) {
            e.slurm_exit_code = std::stoi(code.substr(0, colon));
            e.slurm_signal = std::stoi(code.substr(colon + 1));
          }
          end = e;
        } else {
          t.missing_since = -1;
        }
      } else if (s.rc != 0 && !says_invalid_job(s)) {
        // Slurm unreachable: wait.
      } else {
        // 3. The status file: Slurm no longer knows the task.
        if (read_json_object_file(worker::attempt_file(t.out_dir, kStatusFile))) {
          end = TaskEnd{};
        } else if (t.cancel_sent) {
          // Cancelled while pending: it never ran, and Slurm drops such tasks at once.
          end = TaskEnd{};
          end->state = SlurmState::cancelled;
        } else {
          if (t.missing_since < 0) t.missing_since = now;
          if (now - t.missing_since >= options_.lost_after_s) {
            FinishedJob f;
            f.handle = t.handle;
            f.run_hash = t.job.run_hash;
            f.attempt = t.job.attempt;
            f.result_path = worker::attempt_file(t.out_dir, worker::kResultFile);
            f.end = FinishedJob::End::lost;
            f.cancelled = t.cancel_requested;
            f.error = "Slurm no longer knows job " + id + " and it left no status file";
            f.wall_s = now - t.submitted;
            finished.push_back(std::move(f));
            it = tasks_.erase(it);
            continue;
          }
        }
      }
    }
    if (end) {
      end->cancel_requested = t.cancel_requested;
      finished.push_back(finish(t, *end));
      it = tasks_.erase(it);
      continue;
    }
    ++it;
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
      FinishedJob f;
      f.handle = t.handle;
      f.run_hash = t.job.run_hash;
      f.attempt = t.job.attempt;
      f.result_path = worker::attempt_file(t.out_dir, worker::kResultFile);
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
  if (!read_json_object_file(worker::attempt_file(out_dir, kStatusFile))) {
    const auto s = run_command({tool("scontrol"), "--oneliner", "show", "job", slurm_id(t)},
                            options_.tool_timeout_s);
    if (says_invalid_job(s)) return false;
  }
  last_ticket_ = std::max(last_ticket_, handle.id);
  tasks_[handle.id] = std::move(t);
  return true;
}

}  // namespace ss::campaign
