// The process layer: vfork/execv with prepared file descriptors, the exec-error pipe, reading
// pipes without blocking, reaping, and run-to-completion for short commands.
#include "engine/util/subprocess.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "engine/util/clock.hpp"

namespace ss {

namespace {

std::string errno_text(const std::string& what, int e) { return what + ": " + std::strerror(e); }

// Moves a descriptor to 3 or above (close-on-exec), so that the child's dup2 onto 0-2 can never
// clobber it even in a process started with a standard stream closed.
void lift_above_stdio(int& fd) {
  if (fd < 0 || fd > 2) return;
  const int moved = ::fcntl(fd, F_DUPFD_CLOEXEC, 3);
  const int e = errno;
  ::close(fd);
  fd = moved;
  if (moved < 0) throw std::runtime_error(errno_text("fcntl", e));
}

void close_if_open(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

// Every descriptor spawn() opens, closed on any path that does not hand them over.
struct Fds {
  int in = -1, out = -1, err = -1;   // the child's ends
  int out_read = -1, err_read = -1;  // the parent's ends of pipes
  int exec_error_read = -1, exec_error_write = -1;
  ~Fds() {
    for (int* fd : {&in, &out, &err, &out_read, &err_read, &exec_error_read, &exec_error_write})
      close_if_open(*fd);
  }
};

// The child's end of one standard stream, and for a pipe the parent's end.
void open_stream(const ChildStream& s, int flags, int& child_end, int* parent_end) {
  switch (s.kind) {
    case ChildStream::Kind::inherit:
      return;
    case ChildStream::Kind::null_device:
      child_end = ::open("/dev/null", flags | O_CLOEXEC);
      if (child_end < 0) throw std::runtime_error(errno_text("cannot open /dev/null", errno));
      lift_above_stdio(child_end);
      return;
    case ChildStream::Kind::file:
      child_end = ::open(s.path.c_str(), flags | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
      if (child_end < 0) throw std::runtime_error(errno_text("cannot open " + s.path, errno));
      lift_above_stdio(child_end);
      return;
    case ChildStream::Kind::pipe: {
      if (!parent_end) throw std::logic_error("spawn: stdin cannot be a pipe");
      int fds[2];
      // Close-on-exec: no other child inherits this pipe, so EOF comes when this one exits.
      if (::pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error(errno_text("pipe2", errno));
      *parent_end = fds[0];
      child_end = fds[1];
      lift_above_stdio(*parent_end);
      lift_above_stdio(child_end);
      ::fcntl(*parent_end, F_SETFL, ::fcntl(*parent_end, F_GETFL) | O_NONBLOCK);
      return;
    }
  }
}

// What the child does between vfork and execv: system calls only, on values prepared by the
// parent. Never returns.
[[noreturn]] void run_child(const Fds& fds, const std::vector<char*>& argv, pid_t parent,
                            bool die_with_parent, int nice_by) {
  if (fds.in >= 0) ::dup2(fds.in, STDIN_FILENO);
  if (fds.out >= 0) ::dup2(fds.out, STDOUT_FILENO);
  if (fds.err >= 0) ::dup2(fds.err, STDERR_FILENO);
  // Nothing else of the parent's reaches the child (not the service's listening socket and
  // client connections, not the store), whatever their close-on-exec flag; only the exec-error
  // pipe stays, and execv closes it.
  const unsigned keep = static_cast<unsigned>(fds.exec_error_write);
  if (keep > 3) ::close_range(3, keep - 1, 0);
  ::close_range(keep + 1, ~0U, 0);
  if (die_with_parent) {
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);  // the parent died before prctl
  }
  // The child's handler table is its own: no handler of the parent's may run in the borrowed
  // memory once the mask below lets signals in.
  for (int sig = 1; sig < NSIG; ++sig) {
    struct sigaction old {};
    if (sig == SIGKILL || sig == SIGSTOP || ::sigaction(sig, nullptr, &old) != 0) continue;
    const bool handled = old.sa_handler != SIG_DFL && old.sa_handler != SIG_IGN;
    if (handled || sig == SIGPIPE || sig == SIGTERM || sig == SIGINT) ::signal(sig, SIG_DFL);
  }
  if (nice_by > 0) (void)::nice(nice_by);  // a thin syscall wrapper; it cannot fail upward
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  ::execv(argv[0], argv.data());
  const int e = errno;
  (void)!::write(fds.exec_error_write, &e, sizeof e);
  ::_exit(127);
}

}  // namespace

Child spawn(const SpawnOptions& options) {
  if (options.argv.empty()) throw std::logic_error("spawn: empty argument vector");
  Fds fds;
  open_stream(options.in, O_RDONLY, fds.in, nullptr);
  open_stream(options.out, O_WRONLY, fds.out, &fds.out_read);
  open_stream(options.err, O_WRONLY, fds.err, &fds.err_read);
  int error_pipe[2];
  if (::pipe2(error_pipe, O_CLOEXEC) != 0) throw std::runtime_error(errno_text("pipe2", errno));
  fds.exec_error_read = error_pipe[0];
  fds.exec_error_write = error_pipe[1];
  lift_above_stdio(fds.exec_error_write);

  std::vector<std::string> args = options.argv;
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = ::getpid();

  // Every signal is blocked across vfork, so no handler of the parent's runs in the borrowed
  // memory; the child unblocks them once its dispositions are its own.
  sigset_t all, saved;
  sigfillset(&all);
  ::pthread_sigmask(SIG_SETMASK, &all, &saved);
  const pid_t pid = ::vfork();
  if (pid == 0) run_child(fds, argv, parent, options.die_with_parent, options.nice);
  const int vfork_errno = errno;
  ::pthread_sigmask(SIG_SETMASK, &saved, nullptr);
  if (pid < 0) throw std::runtime_error(errno_text("vfork", vfork_errno));

  // The child has exec'd (the pipe reads as closed) or failed to (it wrote its errno).
  close_if_open(fds.exec_error_write);
  int exec_errno = 0;
  ssize_t got;
  while ((got = ::read(fds.exec_error_read, &exec_errno, sizeof exec_errno)) < 0 &&
         errno == EINTR) {
  }
  if (got == static_cast<ssize_t>(sizeof exec_errno)) {
    reap(pid);
    throw std::runtime_error(errno_text("cannot run " + options.argv[0], exec_errno));
  }
  Child child;
  child.pid = pid;
  std::swap(child.out_fd, fds.out_read);
  std::swap(child.err_fd, fds.err_read);
  return child;
}

void read_available(int& fd, std::string& sink) {
  char buf[4096];
  while (fd >= 0) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n > 0) {
      sink.append(buf, static_cast<std::size_t>(n));
    } else if (n == 0) {
      close_if_open(fd);
    } else if (errno == EINTR) {
      continue;
    } else {
      if (errno != EAGAIN && errno != EWOULDBLOCK) close_if_open(fd);
      return;
    }
  }
}

std::optional<int> reap_if_ended(pid_t pid) {
  int status = 0;
  const pid_t r = ::waitpid(pid, &status, WNOHANG);
  if (r == pid) return status;
  if (r < 0 && errno == ECHILD) return -1;
  return std::nullopt;
}

int reap(pid_t pid) {
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return status;
}

CommandResult run_command(const std::vector<std::string>& argv, double timeout_s) {
  CommandResult r;
  Child child;
  try {
    child = spawn({argv, ChildStream::null_device(), ChildStream::piped(), ChildStream::piped()});
  } catch (const std::exception& e) {
    r.err = e.what();
    return r;
  }
  constexpr std::size_t kMaxCaptured = 4 << 20;
  const double until = monotonic_seconds() + timeout_s;
  bool timed_out = false;
  while (child.out_fd >= 0 || child.err_fd >= 0) {
    pollfd p[2];
    nfds_t n = 0;
    for (int fd : {child.out_fd, child.err_fd})
      if (fd >= 0) p[n++] = {fd, POLLIN, 0};
    const double left = until - monotonic_seconds();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    if (::poll(p, n, static_cast<int>(std::ceil(left * 1000))) < 0 && errno != EINTR) break;
    read_available(child.out_fd, r.out);
    read_available(child.err_fd, r.err);
    if (r.out.size() > kMaxCaptured) r.out.resize(kMaxCaptured);
    if (r.err.size() > kMaxCaptured) r.err.resize(kMaxCaptured);
  }
  close_if_open(child.out_fd);
  close_if_open(child.err_fd);
  if (timed_out) ::kill(child.pid, SIGKILL);
  const int status = reap(child.pid);
  if (timed_out) {
    r.err = argv[0] + " did not answer within " + std::to_string(int(timeout_s)) + " s";
  } else if (WIFEXITED(status)) {
    r.rc = WEXITSTATUS(status);
  } else {
    r.err += argv[0] + " killed by signal " + std::to_string(WTERMSIG(status));
  }
  return r;
}

}  // namespace ss
