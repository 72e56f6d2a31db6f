#pragma once
// A pool of `spreadsense worker` processes on this machine (after Ninja's subprocess-posix.cc):
// started by the shared process layer (engine/util/subprocess.hpp: vfork/execv, never a shell);
// the worker protocol's events read from each worker's stdout pipe; timeouts and cancellation by
// SIGTERM, then SIGKILL after a grace period. Workers die with the orchestrator
// (PR_SET_PDEATHSIG), so a restarted orchestrator never races an orphan for a run.
#include <sys/types.h>

#include <string>
#include <vector>

#include "orchestrator/execution/executor.hpp"

namespace ss::campaign {

struct LocalExecutorOptions {
  std::string worker_binary;  // the spreadsense binary
  std::string work_dir;       // jobs run in work_dir/<hash>/, one attempt-N/ out dir each
  std::size_t workers = 0;    // 0: the number of cores
  int threads_per_worker = 1;
  double kill_grace_s = 5;  // SIGTERM to SIGKILL
  // Workers run this much nicer than the orchestrator (0 to 19): the service, its API and the
  // scheduler on the same machine come first when every core computes (they need little CPU);
  // an otherwise idle machine runs the workers as fast.
  int nice = 10;
};

class LocalExecutor : public Executor {
 public:
  explicit LocalExecutor(LocalExecutorOptions options);
  ~LocalExecutor() override;  // stops (SIGTERM, then SIGKILL) and reaps every worker left
  LocalExecutor(const LocalExecutor&) = delete;
  LocalExecutor& operator=(const LocalExecutor&) = delete;

  std::size_t slots() const override { return options_.workers; }
  std::size_t running() const override { return procs_.size(); }
  JobHandle submit(const Job& job) override;
  std::vector<FinishedJob> poll(double wait_s) override;
  void cancel(const JobHandle& handle) override;
  std::optional<JobProgress> progress(const JobHandle& handle) const override;
  // A local worker dies with the orchestrator that started it: nothing to take over.
  bool adopt(const Job&, const JobHandle&) override { return false; }
  std::string result_path(const Job& job) const override;
  std::string checkpoint_dir(const Job& job) const override;

 private:
  struct Proc {
    Job job;
    pid_t pid = -1;
    int out_fd = -1;  // read end of the worker's stdout; -1 after EOF
    std::string line_buffer;
    std::string out_dir;
    double started = 0, deadline = 0;
    double term_sent = -1;  // when SIGTERM went out; SIGKILL follows after the grace period
    bool killed = false;
    bool timed_out = false, cancelled = false;
    JobProgress progress;
    bool has_progress = false;
    std::string error;  // from an {"event":"error"} line
    std::int64_t resumed_from_step = -1;  // from a {"event":"resumed"} line
  };
  void read_output(Proc& p);
  // Waits until a worker writes, the next deadline or `until`, whichever comes first.
  void wait_for_output(double until);
  FinishedJob finished_job(Proc& p, int wait_status);
  void handle_line(Proc& p, const std::string& line);
  void stop(Proc& p, double now);
  void enforce_deadlines(double now);

  LocalExecutorOptions options_;
  std::vector<Proc> procs_;
};

}  // namespace ss::campaign
