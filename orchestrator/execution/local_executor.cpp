// The local worker pool: `spreadsense worker` processes started through the shared process
// layer (engine/util/subprocess.hpp), their protocol events read from a stdout pipe, timeouts and
// cancellation by SIGTERM then SIGKILL, and how each one ended.
#include "orchestrator/execution/local_executor.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <thread>

#include "engine/util/clock.hpp"
#include "engine/util/file_io.hpp"
#include "engine/util/subprocess.hpp"
#include "engine/worker/protocol.hpp"

namespace ss::campaign {

LocalExecutor::LocalExecutor(LocalExecutorOptions options) : options_(std::move(options)) {
  if (options_.workers == 0) options_.workers = std::max(1u, std::thread::hardware_concurrency());
  if (options_.worker_binary.empty() || ::access(options_.worker_binary.c_str(), X_OK) != 0)
    throw std::runtime_error("worker binary '" + options_.worker_binary + "' is not executable");
  if (options_.threads_per_worker < 1 || options_.threads_per_worker > 256)
    throw std::runtime_error("threads_per_worker must be in [1, 256]");
  if (options_.nice < 0 || options_.nice > 19)
    throw std::runtime_error("nice must be in [0, 19], got " + std::to_string(options_.nice));
  make_directories(options_.work_dir);
}

LocalExecutor::~LocalExecutor() {
  const double now = monotonic_seconds();
  for (auto& p : procs_) stop(p, now);
  const double give_up = now + options_.kill_grace_s + 1;
  while (!procs_.empty()) {
    for (auto it = procs_.begin(); it != procs_.end();) {
      if (reap_if_ended(it->pid)) {
        if (it->out_fd >= 0) ::close(it->out_fd);
        it = procs_.erase(it);
      } else {
        ++it;
      }
    }
    enforce_deadlines(monotonic_seconds());
    if (monotonic_seconds() > give_up)
      break;  // SIGKILLed children are reaped by init after we exit
    if (!procs_.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  for (auto& p : procs_)
    if (p.out_fd >= 0) ::close(p.out_fd);
}

JobHandle LocalExecutor::submit(const Job& job) {
  // The hash names directories: only validated hex may reach a path or argv.
  if (!worker::is_valid_hash(job.run_hash))
    throw std::runtime_error("run hash '" + job.run_hash + "' is not lowercase hex");
  const std::string out_dir = worker::attempt_dir(options_.work_dir, job.run_hash, job.attempt);
  make_directories(out_dir);
  const std::string job_file = worker::job_file(options_.work_dir, job.run_hash);
  write_file_atomic(job_file, job.scene_json);
  // Never read a previous run's result.
  std::remove(worker::attempt_file(out_dir, worker::kResultFile).c_str());

  worker::WorkerCheckpointArgs checkpoint;
  if (job.checkpoints.enabled) {
    checkpoint.dir = worker::checkpoint_dir(options_.work_dir, job.run_hash);
    checkpoint.every_s = std::to_string(job.checkpoints.every_s);
    checkpoint.every_steps = std::to_string(job.checkpoints.every_steps);
  }
  SpawnOptions spawn_options;
  spawn_options.argv = worker::worker_command(options_.worker_binary, job_file, out_dir,
                                              options_.threads_per_worker, checkpoint);
  spawn_options.out = ChildStream::piped();  // the protocol's events
  spawn_options.err = ChildStream::to_file(worker::attempt_file(out_dir, worker::kStderrLog));
  spawn_options.die_with_parent = true;
  spawn_options.nice = options_.nice;
  const Child child = spawn(spawn_options);

  Proc p;
  p.job = job;
  p.pid = child.pid;
  p.out_fd = child.out_fd;
  p.out_dir = out_dir;
  p.started = monotonic_seconds();
  p.deadline = p.started + job.timeout_s;
  procs_.push_back(std::move(p));
  return JobHandle{child.pid};
}

std::string LocalExecutor::result_path(const Job& job) const {
  if (!worker::is_valid_hash(job.run_hash) || !worker::is_valid_attempt(job.attempt)) return {};
  return worker::attempt_file(worker::attempt_dir(options_.work_dir, job.run_hash, job.attempt),
                              worker::kResultFile);
}

std::string LocalExecutor::checkpoint_dir(const Job& job) const {
  if (!worker::is_valid_hash(job.run_hash)) return {};
  return worker::checkpoint_dir(options_.work_dir, job.run_hash);
}

void LocalExecutor::handle_line(Proc& p, const std::string& line) {
  const auto event = worker::parse_event_line(line);
  if (!event) return;  // not ours to judge: the result file is
  if (event->kind == worker::Event::Kind::progress) {
    p.progress = {event->phase, event->fraction, event->eta_s};
    p.has_progress = true;
  } else if (event->kind == worker::Event::Kind::resumed) {
    p.resumed_from_step = event->step;
  } else if (event->kind == worker::Event::Kind::error) {
    p.error = event->message.empty() ? "invalid job" : event->message;
  }
}

void LocalExecutor::read_output(Proc& p) {
  read_available(p.out_fd, p.line_buffer);
  std::size_t start = 0, nl;
  while ((nl = p.line_buffer.find('\n', start)) != std::string::npos) {
    handle_line(p, p.line_buffer.substr(start, nl - start));
    start = nl + 1;
  }
  p.line_buffer.erase(0, start);
  if (p.line_buffer.size() > (1 << 20)) p.line_buffer.clear();  // a runaway line
}

void LocalExecutor::stop(Proc& p, double now) {
  if (p.term_sent >= 0) return;
  ::kill(p.pid, SIGTERM);
  p.term_sent = now;
}

void LocalExecutor::enforce_deadlines(double now) {
  for (auto& p : procs_) {
    if (p.term_sent < 0 && now > p.deadline) {
      p.timed_out = true;
      stop(p, now);
    }
    if (p.term_sent >= 0 && !p.killed && now > p.term_sent + options_.kill_grace_s) {
      ::kill(p.pid, SIGKILL);
      p.killed = true;
    }
  }
}

void LocalExecutor::wait_for_output(double until) {
  std::vector<pollfd> fds;
  bool awaiting_reap = false;
  for (auto& p : procs_) {
    if (p.out_fd >= 0) {
      fds.push_back({p.out_fd, POLLIN, 0});
    } else {
      awaiting_reap = true;  // EOF seen: the exit status is due any moment
    }
  }
  const double now = monotonic_seconds();
  double wait = std::max(0.0, until - now);
  for (const auto& p : procs_) {
    const double next = p.term_sent >= 0 ? p.term_sent + options_.kill_grace_s : p.deadline;
    wait = std::min(wait, std::max(0.0, next - now));
  }
  if (awaiting_reap) wait = std::min(wait, 0.005);
  const int ms = static_cast<int>(std::ceil(wait * 1000));
  if (fds.empty()) {
    if (ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(ms));
  } else if (::poll(fds.data(), fds.size(), ms) < 0 && errno != EINTR) {
    throw std::runtime_error("poll: " + std::string(std::strerror(errno)));
  }
}

FinishedJob LocalExecutor::finished_job(Proc& p, int status) {
  if (p.out_fd >= 0) {  // the last lines, written just before exit
    read_output(p);
    if (p.out_fd >= 0) ::close(p.out_fd);
  }
  FinishedJob f;
  f.handle = JobHandle{p.pid};
  f.run_hash = p.job.run_hash;
  f.attempt = p.job.attempt;
  if (status == -1) {  // not our child any more: nobody can tell how it ended
    f.end = FinishedJob::End::lost;
    f.error = "the worker's exit status was lost";
  } else if (WIFEXITED(status)) {
    f.end = FinishedJob::End::exited;
    f.exit_code = WEXITSTATUS(status);
  } else {
    f.end = FinishedJob::End::signalled;
    f.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
  }
  f.timed_out = p.timed_out;
  f.cancelled = p.cancelled;
  f.result_path = worker::attempt_file(p.out_dir, worker::kResultFile);
  f.resumed_from_step = p.resumed_from_step;
  if (f.error.empty()) f.error = p.error;
  if (f.error.empty() && !(f.end == FinishedJob::End::exited && f.exit_code == kExitOk)) {
    const auto log = read_file_if_readable(worker::attempt_file(p.out_dir, worker::kStderrLog));
    f.error = text_tail(log.value_or(""), 600);
  }
  f.wall_s = monotonic_seconds() - p.started;
  return f;
}

std::vector<FinishedJob> LocalExecutor::poll(double wait_s) {
  std::vector<FinishedJob> finished;
  const double until = monotonic_seconds() + std::max(0.0, wait_s);
  while (!procs_.empty()) {
    wait_for_output(until);
    for (auto& p : procs_) read_output(p);
    for (auto it = procs_.begin(); it != procs_.end();) {
      const auto status = reap_if_ended(it->pid);
      if (!status) {
        ++it;
        continue;
      }
      finished.push_back(finished_job(*it, *status));
      it = procs_.erase(it);
    }
    enforce_deadlines(monotonic_seconds());
    if (!finished.empty() || monotonic_seconds() >= until) break;
  }
  return finished;
}

void LocalExecutor::cancel(const JobHandle& handle) {
  for (auto& p : procs_) {
    if (p.pid == handle.id) {
      p.cancelled = true;
      stop(p, monotonic_seconds());
    }
  }
}

std::optional<JobProgress> LocalExecutor::progress(const JobHandle& handle) const {
  for (const auto& p : procs_)
    if (p.pid == handle.id && p.has_progress) return p.progress;
  return std::nullopt;
}

}  // namespace ss::campaign
