#include "orchestrator/local_executor.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "engine/util/clock.hpp"
#include "engine/util/file_io.hpp"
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
      int status = 0;
      const pid_t r = ::waitpid(it->pid, &status, WNOHANG);
      if (r == it->pid || (r < 0 && errno == ECHILD)) {
        if (it->out_fd >= 0) ::close(it->out_fd);
        it = procs_.erase(it);
      } else {
        ++it;
      }
    }
    enforce_deadlines(monotonic_seconds());
    if (monotonic_seconds() > give_up) break;  // SIGKILLed children are reaped by init after we exit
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

  const int err_fd = ::open(worker::attempt_file(out_dir, worker::kStderrLog).c_str(),
                            O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (err_fd < 0)
    throw std::runtime_error("cannot open stderr.log: " + std::string(std::strerror(errno)));
  int fds[2];
  // CLOEXEC: no other worker inherits this pipe, so EOF comes when this worker exits.
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    ::close(err_fd);
    throw std::runtime_error("pipe2: " + std::string(std::strerror(errno)));
  }
  std::vector<std::string> args =
      worker::worker_command(options_.worker_binary, job_file, out_dir, options_.threads_per_worker);
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = ::getpid();
  const int nice_by = options_.nice;
  sigset_t none;
  sigemptyset(&none);

  // vfork, not fork: the child borrows the parent's memory until execv instead of copying its
  // page tables. A fork of the service (its HTTP threads, SQLite caches) took 1.2-9.5 ms under a
  // campaign's load here, and stalled every other thread's page faults meanwhile and with
  // copy-on-write faults after it, which showed in the API's p99. The parent thread waits only
  // until the child execs. The child therefore touches no memory of the parent's: everything it
  // needs is computed above, and it makes system calls only. Every signal is blocked across the
  // call, so no handler of the service's can run in the borrowed memory; the child puts the
  // handled signals back to default before it unblocks them (its handler table is its own).
  sigset_t all, saved;
  sigfillset(&all);
  ::pthread_sigmask(SIG_SETMASK, &all, &saved);
  const pid_t pid = ::vfork();
  if (pid == 0) {
    ::dup2(fds[1], STDOUT_FILENO);
    ::dup2(err_fd, STDERR_FILENO);
    // Nothing else of the parent's reaches the worker: not the service's listening socket and
    // client connections, not the store, whatever their close-on-exec flag.
    ::close_range(3, ~0U, 0);
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);  // the orchestrator died before prctl
    ::signal(SIGPIPE, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    ::signal(SIGINT, SIG_DFL);
    if (nice_by > 0) (void)::nice(nice_by);  // a thin syscall wrapper; it cannot fail upward
    ::sigprocmask(SIG_SETMASK, &none, nullptr);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  const int spawn_errno = errno;
  ::pthread_sigmask(SIG_SETMASK, &saved, nullptr);
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    ::close(err_fd);
    throw std::runtime_error("vfork: " + std::string(std::strerror(spawn_errno)));
  }
  ::close(fds[1]);
  ::close(err_fd);
  ::fcntl(fds[0], F_SETFL, ::fcntl(fds[0], F_GETFL) | O_NONBLOCK);

  Proc p;
  p.job = job;
  p.pid = pid;
  p.out_fd = fds[0];
  p.out_dir = out_dir;
  p.started = monotonic_seconds();
  p.deadline = p.started + job.timeout_s;
  procs_.push_back(std::move(p));
  return JobHandle{pid};
}

std::string LocalExecutor::result_path(const Job& job) const {
  if (!worker::is_valid_hash(job.run_hash) || !worker::is_valid_attempt(job.attempt)) return {};
  return worker::attempt_file(worker::attempt_dir(options_.work_dir, job.run_hash, job.attempt),
                              worker::kResultFile);
}

void LocalExecutor::handle_line(Proc& p, const std::string& line) {
  const auto event = worker::parse_event_line(line);
  if (!event) return;  // not ours to judge: the result file is
  if (event->kind == worker::Event::Kind::progress) {
    p.progress = {event->phase, event->fraction, event->eta_s};
    p.has_progress = true;
  } else if (event->kind == worker::Event::Kind::error) {
    p.error = event->message.empty() ? "invalid job" : event->message;
  }
}

void LocalExecutor::read_output(Proc& p) {
  char buf[4096];
  while (p.out_fd >= 0) {
    const ssize_t n = ::read(p.out_fd, buf, sizeof buf);
    if (n > 0) {
      p.line_buffer.append(buf, static_cast<std::size_t>(n));
      std::size_t nl;
      while ((nl = p.line_buffer.find('\n')) != std::string::npos) {
        handle_line(p, p.line_buffer.substr(0, nl));
        p.line_buffer.erase(0, nl + 1);
      }
      if (p.line_buffer.size() > (1 << 20)) p.line_buffer.clear();  // a runaway line
    } else if (n == 0) {
      ::close(p.out_fd);
      p.out_fd = -1;
    } else {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) {
        ::close(p.out_fd);
        p.out_fd = -1;
      }
      return;
    }
  }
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

std::vector<FinishedJob> LocalExecutor::poll(double wait_s) {
  std::vector<FinishedJob> finished;
  const double until = monotonic_seconds() + std::max(0.0, wait_s);
  while (!procs_.empty()) {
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
    for (auto& p : procs_) read_output(p);

    for (auto it = procs_.begin(); it != procs_.end();) {
      int status = 0;
      const pid_t r = ::waitpid(it->pid, &status, WNOHANG);
      if (r != it->pid) {
        ++it;
        continue;
      }
      if (it->out_fd >= 0) {  // the last lines, written just before exit
        read_output(*it);
        if (it->out_fd >= 0) ::close(it->out_fd);
      }
      FinishedJob f;
      f.handle = JobHandle{it->pid};
      f.run_hash = it->job.run_hash;
      f.attempt = it->job.attempt;
      if (WIFEXITED(status)) {
        f.end = FinishedJob::End::exited;
        f.exit_code = WEXITSTATUS(status);
      } else {
        f.end = FinishedJob::End::signalled;
        f.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
      }
      f.timed_out = it->timed_out;
      f.cancelled = it->cancelled;
      f.result_path = worker::attempt_file(it->out_dir, worker::kResultFile);
      f.error = it->error;
      if (f.error.empty() && !(f.end == FinishedJob::End::exited && f.exit_code == kExitOk)) {
        const auto log = read_file_if_readable(worker::attempt_file(it->out_dir, worker::kStderrLog));
        f.error = text_tail(log.value_or(""), 600);
      }
      f.wall_s = monotonic_seconds() - it->started;
      finished.push_back(std::move(f));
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
