// engine/util/subprocess: what a child gets (its argument vector as given, its three streams
// and nothing else, default signals, an empty mask) and what the caller keeps (its own mask).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/util/clock.hpp"
#include "engine/util/subprocess.hpp"

using namespace ss;

namespace {

// The hexadecimal mask on a "Name:\tHEX" line of /proc/PID/status.
unsigned long long status_mask(const std::string& status, const std::string& name) {
  std::istringstream in(status);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(name, 0) == 0) return std::stoull(line.substr(name.size()), nullptr, 16);
  return ~0ULL;
}

}  // namespace

TEST(Subprocess, RunCommandCapturesBothStreamsAndTheExitStatus) {
  const auto r = run_command({"/bin/sh", "-c", "echo out; echo err >&2; exit 3"}, 30);
  EXPECT_EQ(r.rc, 3);
  EXPECT_EQ(r.out, "out\n");
  EXPECT_EQ(r.err, "err\n");
}

TEST(Subprocess, TheArgumentVectorReachesTheProgramUnparsed) {
  const auto r = run_command({"/bin/echo", "$HOME", "a b", ";", "`id`"}, 30);
  EXPECT_EQ(r.rc, 0);
  EXPECT_EQ(r.out, "$HOME a b ; `id`\n");
}

TEST(Subprocess, AProgramThatCannotRunIsReportedNotExited) {
  const auto r = run_command({"/nonexistent/tool", "x"}, 30);
  EXPECT_EQ(r.rc, -1);
  EXPECT_EQ(r.err, "cannot run /nonexistent/tool: No such file or directory");
  try {
    spawn({{"/nonexistent/tool"}, {}, {}, {}});
    FAIL() << "spawned";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "cannot run /nonexistent/tool: No such file or directory");
  }
  // No PATH search: a bare name is a path relative to the working directory.
  EXPECT_EQ(run_command({"echo", "x"}, 30).rc, -1);
}

TEST(Subprocess, ACommandPastItsTimeoutIsKilled) {
  const double start = monotonic_seconds();
  const auto r = run_command({"/bin/sleep", "30"}, 1.0);
  EXPECT_LT(monotonic_seconds() - start, 20.0);
  EXPECT_EQ(r.rc, -1);
  EXPECT_EQ(r.err, "/bin/sleep did not answer within 1 s");
}

TEST(Subprocess, ChildGetsOnlyItsStandardStreamsDefaultSignalsAndAnEmptyMask) {
  const std::string leak = "/tmp/ss-subprocess-leak-" + std::to_string(::getpid());
  std::ofstream keep_open(leak);  // a descriptor of ours without close-on-exec (ofstream sets none)
  sigset_t blocked, before, after;
  sigemptyset(&blocked);
  sigaddset(&blocked, SIGTERM);
  sigaddset(&blocked, SIGUSR1);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &blocked, &before), 0);
  struct sigaction ignore {
  }, old_int{};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  ASSERT_EQ(sigaction(SIGINT, &ignore, &old_int), 0);

  const auto fds = run_command({"/bin/ls", "/proc/self/fd"}, 30);
  const auto status = run_command({"/bin/cat", "/proc/self/status"}, 30);
  ASSERT_EQ(pthread_sigmask(SIG_SETMASK, nullptr, &after), 0);
  const bool usr1_still_blocked = sigismember(&after, SIGUSR1) == 1;
  sigaction(SIGINT, &old_int, nullptr);
  pthread_sigmask(SIG_SETMASK, &before, nullptr);
  keep_open.close();
  std::filesystem::remove(leak);

  // 0, 1, 2 and the descriptor ls opens to read the folder.
  EXPECT_EQ(fds.out, "0\n1\n2\n3\n");
  EXPECT_EQ(status_mask(status.out, "SigBlk:"), 0ULL) << status.out;
  EXPECT_EQ(status_mask(status.out, "SigIgn:") & (1ULL << (SIGINT - 1)), 0ULL) << status.out;
  EXPECT_TRUE(usr1_still_blocked);
}

TEST(Subprocess, SpawnedStreamsGoToAPipeAndAFile) {
  char tmpl[] = "/tmp/ss-subprocess-XXXXXX";
  const std::string dir = ::mkdtemp(tmpl);
  SpawnOptions o;
  o.argv = {"/bin/sh", "-c", "echo to-pipe; echo to-file >&2"};
  o.in = ChildStream::null_device();
  o.out = ChildStream::piped();
  o.err = ChildStream::to_file(dir + "/err.log");
  Child c = spawn(o);
  std::string out;
  while (c.out_fd >= 0) {
    read_available(c.out_fd, out);
    if (c.out_fd >= 0) ::usleep(1000);
  }
  const int status = reap(c.pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_EQ(out, "to-pipe\n");
  std::ifstream f(dir + "/err.log");
  std::stringstream err;
  err << f.rdbuf();
  EXPECT_EQ(err.str(), "to-file\n");
  EXPECT_EQ(reap_if_ended(c.pid), -1);  // reaped already: not our child any more
  std::filesystem::remove_all(dir);
}
