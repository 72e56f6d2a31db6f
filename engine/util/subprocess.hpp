#pragma once
// Starting programs, the one way every module does it (after Ninja's subprocess-posix.cc):
// execv of an argument vector, never a shell and never a PATH search, so nothing a user typed
// is ever parsed as a command line. The child gets default dispositions for the signals its
// parent handles (and for SIGPIPE, SIGTERM and SIGINT even where the parent ignores them), an
// empty signal mask, and none of the parent's file descriptors but its three standard streams;
// the calling thread's own signal mask is left as it was.
//
// vfork, not fork: the child borrows the parent's memory until execv instead of copying its
// page tables. A fork of the service (its HTTP threads, SQLite caches) took 1.2-9.5 ms under a
// campaign's load, and stalled every other thread's page faults meanwhile and with copy-on-write
// faults after it, which showed in the API's p99. So the child touches no memory of the
// parent's: everything it needs is prepared before vfork, and it makes system calls only.
#include <sys/types.h>

#include <optional>
#include <string>
#include <vector>

namespace ss {

// Where one of the child's standard streams goes.
struct ChildStream {
  enum class Kind { inherit, null_device, pipe, file };
  Kind kind = Kind::inherit;
  std::string path;  // for file: created or truncated (mode 0644)

  static ChildStream inherited() { return {}; }
  static ChildStream null_device() { return {Kind::null_device, {}}; }
  static ChildStream piped() { return {Kind::pipe, {}}; }  // not for stdin
  static ChildStream to_file(std::string path) { return {Kind::file, std::move(path)}; }
};

struct SpawnOptions {
  std::vector<std::string> argv;  // argv[0]: the program's path
  ChildStream in, out, err;
  // PR_SET_PDEATHSIG: SIGTERM reaches the child when the thread that started it exits with its
  // process, and a child whose parent is already gone exits (127) before it runs.
  bool die_with_parent = false;
  int nice = 0;  // added to the child's niceness (0 to 19)
};

// A started child. The read ends of its piped streams are non-blocking and close-on-exec; -1
// where the stream is not piped. The caller closes them and reaps the child.
struct Child {
  pid_t pid = -1;
  int out_fd = -1;
  int err_fd = -1;
};

// std::runtime_error when the child cannot be started, including when execv fails (the child
// reports its errno through a close-on-exec pipe and is reaped): "cannot run PROGRAM: REASON".
Child spawn(const SpawnOptions& options);

// Appends to `sink` what the non-blocking `fd` holds now. At end of file, or on a read error,
// closes it and sets it to -1.
void read_available(int& fd, std::string& sink);

// The wait status of a child that has ended (waitpid with WNOHANG), nullopt while it runs.
// A pid that is not (or no longer) our child reads as ended, with status -1.
std::optional<int> reap_if_ended(pid_t pid);
// Waits for the child to end and returns its wait status (-1 if it is not our child).
int reap(pid_t pid);

// A short command run to completion: stdin from /dev/null, stdout and stderr captured (up to
// 4 MiB each), SIGKILL after timeout_s.
struct CommandResult {
  int rc = -1;  // exit status; -1 when it could not start, was killed or timed out
  std::string out, err;
};
CommandResult run_command(const std::vector<std::string>& argv, double timeout_s);

}  // namespace ss
