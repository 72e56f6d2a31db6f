// The Slurm executor against fake sbatch/squeue/scontrol/scancel scripts that the tests write
// into a temporary directory: what each Slurm state becomes for the scheduler, what may reach
// sbatch, adoption after a restart without a second submission. The fake sbatch either leaves
// its tasks queued (squeue lists them PENDING) or runs the generated task script at once, with
// the real worker, and records the outcome where scontrol reports it. A real Slurm is
// tests/slurm/run.sh's business.

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/input_error.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/execution/executor_factory.hpp"
#include "orchestrator/execution/local_executor.hpp"
#include "orchestrator/execution/scheduler.hpp"
#include "orchestrator/execution/slurm_executor.hpp"

using namespace ss;
using namespace ss::campaign;

namespace {

std::string read_file(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

int count_lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

// The fake Slurm commands. They keep their state in files next to themselves.
constexpr const char* kFakeSbatch = R"SH(#!/bin/bash
d="$(cd "$(dirname "$0")" && pwd)"
if [ -f "$d/sbatch.fail" ]; then echo "sbatch: error: invalid partition specified: nope" >&2; exit 1; fi
n=$(cat "$d/next_id" 2>/dev/null || echo 100)
echo $((n + 1)) > "$d/next_id"
printf '%s\n' "$@" > "$d/sbatch.$n.args"
args=("$@"); k=${#args[@]}
script="${args[$((k-5))]}"; batch="${args[$((k-4))]}"; worker="${args[$((k-3))]}"
threads="${args[$((k-2))]}"; root="${args[$((k-1))]}"
tasks=$(wc -l < "$batch/manifest")
for ((i = 0; i < tasks; i++)); do
  if [ "$(cat "$d/mode" 2>/dev/null)" = run ]; then
    SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_JOB_ID=$n SLURM_JOB_ID=$((n * 1000 + i)) \
      bash "$script" "$batch" "$worker" "$threads" "$root" >/dev/null 2>&1
    rc=$?
    state=COMPLETED; [ $rc -ne 0 ] && state=FAILED
    echo "JobId=$((n * 1000 + i)) ArrayJobId=$n ArrayTaskId=$i JobState=$state Reason=None ExitCode=$rc:0" > "$d/scontrol.${n}_$i"
  else
    echo "$n|$i|PENDING" >> "$d/squeue.out"
    echo "JobId=$((n * 1000 + i)) ArrayJobId=$n ArrayTaskId=$i JobState=PENDING Reason=None ExitCode=0:0" > "$d/scontrol.${n}_$i"
  fi
done
echo "$n;fakecluster"
)SH";
constexpr const char* kFakeSqueue = R"SH(#!/bin/bash
d="$(cd "$(dirname "$0")" && pwd)"
printf '%s ' "$@" >> "$d/squeue.calls"; echo >> "$d/squeue.calls"
if [ -f "$d/down" ]; then echo "slurm_load_jobs error: Unable to contact slurm controller (connect failure)" >&2; exit 1; fi
if [ ! -s "$d/squeue.out" ]; then echo "slurm_load_jobs error: Invalid job id specified" >&2; exit 1; fi
cat "$d/squeue.out"
)SH";
constexpr const char* kFakeScontrol = R"SH(#!/bin/bash
d="$(cd "$(dirname "$0")" && pwd)"
id="${@: -1}"
[[ "$id" =~ ^[0-9_]+$ ]] || exit 3
if [ -f "$d/scontrol.$id" ]; then cat "$d/scontrol.$id"; exit 0; fi
if [ -f "$d/down" ]; then echo "slurm_load_jobs error: Unable to contact slurm controller (connect failure)" >&2; exit 1; fi
if [ -f "$d/scontrol.not_found" ]; then echo "Job $id not found" >&2; exit 1; fi
echo "slurm_load_jobs error: Invalid job id specified" >&2; exit 1
)SH";
constexpr const char* kFakeScancel = R"SH(#!/bin/bash
d="$(cd "$(dirname "$0")" && pwd)"
printf '%s\n' "$@" >> "$d/scancel.calls"
)SH";

struct FakeSlurm {
  std::string root, bin, shared;
  FakeSlurm() {
    char tmpl[] = "/tmp/ss-slurm-XXXXXX";
    root = ::mkdtemp(tmpl);
    bin = root + "/bin";
    shared = root + "/shared";
    std::filesystem::create_directories(bin);
    for (const auto& [name, text] : {std::pair{"sbatch", kFakeSbatch},
                                     {"squeue", kFakeSqueue},
                                     {"scontrol", kFakeScontrol},
                                     {"scancel", kFakeScancel}}) {
      write_file(bin + "/" + name, text);
      std::filesystem::permissions(bin + "/" + name, std::filesystem::perms::owner_all);
    }
  }
  ~FakeSlurm() { std::filesystem::remove_all(root); }

  SlurmExecutorOptions options() const {
    SlurmExecutorOptions o;
    o.worker_binary = SS_BINARY;
    o.shared_dir = shared;
    o.bin_dir = bin;
    o.poll_interval_s = 0;
    o.lost_after_s = 0;
    return o;
  }
  int sbatch_calls() const {
    int n = 0;
    for (const auto& e : std::filesystem::directory_iterator(bin))
      n += e.path().filename().string().rfind("sbatch.", 0) == 0 && e.path().extension() == ".args";
    return n;
  }
  std::vector<std::string> sbatch_args(int id) const {
    std::vector<std::string> out;
    std::istringstream in(read_file(bin + "/sbatch." + std::to_string(id) + ".args"));
    for (std::string l; std::getline(in, l);) out.push_back(l);
    return out;
  }
  void set_squeue(const std::string& text) const { write_file(bin + "/squeue.out", text); }
  void set_scontrol(const std::string& id, const std::string& state, const std::string& exit) {
    write_file(bin + "/scontrol." + id, "JobId=9 ArrayJobId=" + id.substr(0, id.find('_')) +
                                            " ArrayTaskId=" + id.substr(id.find('_') + 1) +
                                            " JobState=" + state + " Reason=None ExitCode=" + exit +
                                            "\n");
  }
  void set_mode(const std::string& mode) const { write_file(bin + "/mode", mode); }
};

Job job_for(const std::string& hash, int attempt = 1) {
  return Job{hash, R"({"kind":"function","name":"ishigami","x1":1,"x2":2,"x3":3})", attempt, 120, {}};
}

std::string hash_of(int i) { return std::string(63, 'a') + std::to_string(i % 10); }

// Polls until something finishes (the fake's states are already final: one look suffices).
std::vector<FinishedJob> poll_some(SlurmExecutor& ex) {
  for (int i = 0; i < 50; ++i) {
    auto f = ex.poll(0.05);
    if (!f.empty()) return f;
  }
  return {};
}

struct StateCase {
  const char* state;
  const char* exit;                // scontrol ExitCode
  std::optional<int> status_exit;  // status.json written by the task, if any
  bool write_result;
  bool cancel_first;
  FinishedJob::End end;
  int exit_code;  // for exited
  bool timed_out, cancelled;
  const char* error_has;  // "" for no error
};

class SlurmStates : public ::testing::TestWithParam<StateCase> {};

// Every terminal state, as the scheduler's retry policy needs it. Expected values follow the
// Slurm documentation's meaning of each state, not the code: a node failure, preemption, boot
// failure or OOM is no fault of the run's parameters (lost: retried), TIMEOUT/DEADLINE are
// timeouts, a CANCELLED that we asked for is a cancellation.
TEST_P(SlurmStates, MapToFinishedJob) {
  const StateCase c = GetParam();
  FakeSlurm fake;
  SlurmExecutor ex(fake.options());
  const Job job = job_for(hash_of(1));
  const JobHandle h = ex.submit(job);
  EXPECT_TRUE(ex.poll(0).empty());  // sbatch: the fake queues it as PENDING
  ASSERT_EQ(fake.sbatch_calls(), 1);
  EXPECT_EQ(ex.running(), 1u);
  if (c.cancel_first) {
    ex.cancel(h);
    EXPECT_TRUE(ex.poll(0).empty());  // still PENDING in squeue
    EXPECT_EQ(read_file(fake.bin + "/scancel.calls"), "100_0\n");
  }
  const std::string out = fake.shared + "/" + job.run_hash + "/attempt-1";
  if (c.status_exit)
    write_file(out + "/status.json", "{\"exit_code\":" + std::to_string(*c.status_exit) +
                                         ",\"started_s\":10.0,\"ended_s\":12.5}\n");
  if (c.write_result) write_file(out + "/result.json", R"({"status":"ok","metrics":{"y":1}})");
  fake.set_squeue("");  // gone from the queue: scontrol tells how it ended
  fake.set_scontrol("100_0", c.state, c.exit);
  const auto finished = poll_some(ex);
  ASSERT_EQ(finished.size(), 1u) << c.state;
  const FinishedJob& f = finished[0];
  EXPECT_EQ(f.handle, h);
  EXPECT_EQ(f.run_hash, job.run_hash);
  EXPECT_EQ(f.attempt, 1);
  EXPECT_EQ(static_cast<int>(f.end), static_cast<int>(c.end)) << c.state;
  if (c.end == FinishedJob::End::exited) {
    EXPECT_EQ(f.exit_code, c.exit_code) << c.state;
  }
  EXPECT_EQ(f.timed_out, c.timed_out) << c.state;
  EXPECT_EQ(f.cancelled, c.cancelled) << c.state;
  if (std::string(c.error_has).empty()) {
    EXPECT_EQ(f.error, "") << c.state;
  } else {
    EXPECT_NE(f.error.find(c.error_has), std::string::npos) << c.state << ": " << f.error;
  }
  EXPECT_EQ(f.result_path, out + "/result.json");
  if (c.status_exit) {
    EXPECT_DOUBLE_EQ(f.wall_s, 2.5);
  }
  EXPECT_EQ(ex.running(), 0u);
}

using E = FinishedJob::End;
INSTANTIATE_TEST_SUITE_P(
    AllStates, SlurmStates,
    ::testing::Values(
        StateCase{"COMPLETED", "0:0", 0, true, false, E::exited, 0, false, false, ""},
        // Success without a result is a failure: the scheduler refuses exit 0 without result.
        StateCase{"COMPLETED", "0:0", 0, false, false, E::exited, 0, false, false,
                  "no valid result.json"},
        // The status file's code wins (it is the worker's); Slurm's is the fallback.
        StateCase{"FAILED", "1:0", 1, false, false, E::exited, 1, false, false, ""},
        StateCase{"FAILED", "3:0", 3, true, false, E::exited, 3, false, false, ""},
        StateCase{"FAILED", "2:0", std::nullopt, false, false, E::exited, 2, false, false, ""},
        StateCase{"FAILED", "0:9", std::nullopt, false, false, E::signalled, 0, false, false, ""},
        StateCase{"TIMEOUT", "0:15", std::nullopt, false, false, E::signalled, 0, true, false, ""},
        StateCase{"DEADLINE", "0:0", std::nullopt, false, false, E::signalled, 0, true, false, ""},
        StateCase{"NODE_FAIL", "0:0", std::nullopt, false, false, E::lost, 0, false, false,
                  "NODE_FAIL"},
        StateCase{"PREEMPTED", "0:15", std::nullopt, false, false, E::lost, 0, false, false,
                  "PREEMPTED"},
        StateCase{"BOOT_FAIL", "0:0", std::nullopt, false, false, E::lost, 0, false, false,
                  "BOOT_FAIL"},
        StateCase{"OUT_OF_MEMORY", "0:125", std::nullopt, false, false, E::lost, 0, false, false,
                  "OUT_OF_MEMORY"},
        StateCase{"CANCELLED", "0:15", 4, false, true, E::signalled, 0, false, true, ""},
        // scontrol prints "CANCELLED by UID" in some versions' JobState.
        StateCase{"CANCELLED+", "0:15", std::nullopt, false, true, E::signalled, 0, false, true,
                  ""},
        // Someone else's scancel is counted against the run's attempts, not a cancellation.
        StateCase{"CANCELLED", "0:15", std::nullopt, false, false, E::lost, 0, false, false,
                  "cancelled outside spreadsense"}));

TEST(SlurmExecutor, UnfinishedStatesInSqueueKeepTheJob) {
  FakeSlurm fake;
  SlurmExecutor ex(fake.options());
  ex.submit(job_for(hash_of(2)));
  ex.poll(0);
  for (const char* state : {"PENDING", "RUNNING", "COMPLETING", "SUSPENDED", "CONFIGURING"}) {
    fake.set_squeue(std::string("100|0|") + state + "\n");
    EXPECT_TRUE(ex.poll(0.02).empty()) << state;
    EXPECT_EQ(ex.running(), 1u) << state;
  }
  // Off the queue but scontrol still says RUNNING (the two commands race): not over either.
  fake.set_squeue("");
  fake.set_scontrol("100_0", "RUNNING", "0:0");
  EXPECT_TRUE(ex.poll(0.02).empty());
  EXPECT_EQ(fake.sbatch_calls(), 1);
}

TEST(SlurmExecutor, StatusFileSpeaksWhenSlurmForgotTheTask) {
  FakeSlurm fake;
  auto o = fake.options();
  SlurmExecutor ex(o);
  const Job job = job_for(hash_of(3));
  ex.submit(job);
  ex.poll(0);
  std::filesystem::remove(fake.bin + "/scontrol.100_0");  // past MinJobAge
  fake.set_squeue("");
  const std::string out = fake.shared + "/" + job.run_hash + "/attempt-1";
  write_file(out + "/status.json", R"({"exit_code":1,"started_s":1,"ended_s":2})");
  const auto f = poll_some(ex);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].end, FinishedJob::End::exited);
  EXPECT_EQ(f[0].exit_code, 1);
}

TEST(SlurmExecutor, TaskUnknownToSlurmWithoutStatusFileIsLostAfterTheGrace) {
  FakeSlurm fake;
  auto o = fake.options();
  o.lost_after_s = 0.3;
  SlurmExecutor ex(o);
  ex.submit(job_for(hash_of(4)));
  ex.poll(0);
  std::filesystem::remove(fake.bin + "/scontrol.100_0");
  fake.set_squeue("");
  EXPECT_TRUE(ex.poll(0).empty());  // the first look starts the grace period
  const auto f = poll_some(ex);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].end, FinishedJob::End::lost);
  EXPECT_NE(f[0].error.find("no longer knows"), std::string::npos) << f[0].error;
}

// A controller that does not answer is no news: nothing is concluded, however long it lasts.
TEST(SlurmExecutor, UnreachableControllerConcludesNothing) {
  FakeSlurm fake;
  SlurmExecutor ex(fake.options());  // lost_after_s = 0: any conclusion would come at once
  ex.submit(job_for(hash_of(4)));
  ex.poll(0);
  write_file(fake.bin + "/down", "");
  fake.set_squeue("");
  std::filesystem::remove(fake.bin + "/scontrol.100_0");
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(ex.poll(0.02).empty());
  EXPECT_EQ(ex.running(), 1u);
  std::filesystem::remove(fake.bin + "/down");  // back, and the task is gone without a trace
  const auto f = poll_some(ex);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].end, FinishedJob::End::lost);
}

TEST(SlurmExecutor, SubmitsBufferedJobsAsOneArrayWithTheSettings) {
  FakeSlurm fake;
  auto o = fake.options();
  o.partition = "gpu.long_2-a";
  o.cpus_per_run = 4;
  o.array_throttle = 2;
  o.extra_sbatch = {"--account=proj_1", "--mem=4G", "--constraint=a&b"};
  SlurmExecutor ex(o);
  for (int i = 0; i < 3; ++i) ex.submit(job_for(hash_of(i), i + 1));
  EXPECT_EQ(fake.sbatch_calls(), 0);  // buffered until poll
  EXPECT_EQ(ex.running(), 3u);
  ex.poll(0);
  ASSERT_EQ(fake.sbatch_calls(), 1);
  const auto args = fake.sbatch_args(100);
  const auto has = [&](const std::string& a) {
    return std::find(args.begin(), args.end(), a) != args.end();
  };
  EXPECT_TRUE(has("--parsable"));
  EXPECT_TRUE(has("--array=0-2%2"));
  EXPECT_TRUE(has("--partition=gpu.long_2-a"));
  EXPECT_TRUE(has("--cpus-per-task=4"));
  EXPECT_TRUE(has("--time=2"));  // run timeout 120 s: 2 minutes
  EXPECT_TRUE(has("--account=proj_1"));
  EXPECT_TRUE(has("--constraint=a&b"));
  // The script's arguments: batch dir, worker, threads (= CPUs per run), shared dir.
  ASSERT_GE(args.size(), 5u);
  EXPECT_EQ(args[args.size() - 3], SS_BINARY);
  EXPECT_EQ(args[args.size() - 2], "4");
  EXPECT_EQ(args.back(), fake.shared);
  const std::string batch = args[args.size() - 4];
  // One manifest line per task, in array order, with each job's attempt.
  EXPECT_EQ(read_file(batch + "/manifest"),
            hash_of(0) + " 1\n" + hash_of(1) + " 2\n" + hash_of(2) + " 3\n");
  // The script is the constant text whatever the settings: no value was spliced into it.
  EXPECT_EQ(read_file(batch + "/task.sh"), slurm_task_script());
  const auto record =
      json::parse(read_file(fake.shared + "/" + hash_of(1) + "/attempt-2/slurm.json"));
  EXPECT_EQ(record["array_job_id"], "100");
  EXPECT_EQ(record["array_task_id"], 1);
}

TEST(SlurmExecutor, LooksAtSqueueAtAModestRate) {
  FakeSlurm fake;
  auto o = fake.options();
  o.poll_interval_s = 1.0;
  SlurmExecutor ex(o);
  ex.submit(job_for(hash_of(5)));
  for (int i = 0; i < 5; ++i) ex.poll(0);  // five scheduler turns within a fraction of a second
  EXPECT_EQ(count_lines(read_file(fake.bin + "/squeue.calls")), 1);
}

TEST(SlurmExecutor, SbatchFailureEndsTheJobsWithItsMessage) {
  FakeSlurm fake;
  write_file(fake.bin + "/sbatch.fail", "");
  SlurmExecutor ex(fake.options());
  ex.submit(job_for(hash_of(6)));
  ex.submit(job_for(hash_of(7)));
  const auto f = ex.poll(0);
  ASSERT_EQ(f.size(), 2u);
  for (const auto& j : f) {
    EXPECT_EQ(j.end, FinishedJob::End::lost);
    EXPECT_NE(j.error.find("invalid partition specified"), std::string::npos) << j.error;
  }
  EXPECT_EQ(ex.running(), 0u);
}

// Real Slurm 22.05: once the pending rest of an array is cancelled, `scontrol show job 12_5`
// answers "Job 12_5 not found" and no status file will ever come.
TEST(SlurmExecutor, CancelledPendingTaskThatSlurmDroppedIsCancelledAtOnce) {
  FakeSlurm fake;
  auto o = fake.options();
  o.lost_after_s = 3600;  // it must not take the lost-task route
  SlurmExecutor ex(o);
  const auto h = ex.submit(job_for(hash_of(3)));
  ex.poll(0);
  ex.cancel(h);
  EXPECT_TRUE(ex.poll(0).empty());  // scancel sent; squeue still lists it
  EXPECT_EQ(read_file(fake.bin + "/scancel.calls"), "100_0\n");
  fake.set_squeue("");
  std::filesystem::remove(fake.bin + "/scontrol.100_0");
  write_file(fake.bin + "/scontrol.not_found", "");
  const auto f = poll_some(ex);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_TRUE(f[0].cancelled);
  EXPECT_EQ(f[0].end, FinishedJob::End::signalled);
}

TEST(SlurmExecutor, CancelBeforeSubmissionNeverReachesSlurm) {
  FakeSlurm fake;
  SlurmExecutor ex(fake.options());
  const auto h = ex.submit(job_for(hash_of(8)));
  ex.cancel(h);
  const auto f = ex.poll(0);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_TRUE(f[0].cancelled);
  EXPECT_EQ(fake.sbatch_calls(), 0);
}

TEST(SlurmExecutor, AdoptsAStillQueuedJobWithoutResubmitting) {
  FakeSlurm fake;
  const Job job = job_for(hash_of(9), 2);
  JobHandle h;
  {
    SlurmExecutor first(fake.options());
    h = first.submit(job);
    first.poll(0);
  }  // the orchestrator dies; the job stays queued on the cluster
  ASSERT_EQ(fake.sbatch_calls(), 1);
  SlurmExecutor second(fake.options());
  EXPECT_FALSE(second.adopt(job, JobHandle{h.id + 1}));   // not this submission's ticket
  EXPECT_FALSE(second.adopt(job_for(hash_of(9), 1), h));  // another attempt's directory
  EXPECT_TRUE(second.adopt(job, h));
  EXPECT_EQ(second.running(), 1u);
  EXPECT_TRUE(second.poll(0.02).empty());  // still PENDING
  EXPECT_EQ(fake.sbatch_calls(), 1);
  // It runs and ends on the cluster; the adopting orchestrator reports it.
  const std::string out = fake.shared + "/" + job.run_hash + "/attempt-2";
  write_file(out + "/status.json", R"({"exit_code":0,"started_s":1,"ended_s":2})");
  write_file(out + "/result.json", R"({"status":"ok","metrics":{"y":2}})");
  fake.set_squeue("");
  fake.set_scontrol("100_0", "COMPLETED", "0:0");
  const auto f = poll_some(second);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].handle, h);
  EXPECT_EQ(f[0].end, FinishedJob::End::exited);
  EXPECT_EQ(f[0].exit_code, 0);
  EXPECT_EQ(fake.sbatch_calls(), 1);
}

TEST(SlurmExecutor, DoesNotAdoptAJobSlurmNeverHeardOf) {
  FakeSlurm fake;
  const Job job = job_for(hash_of(1));
  JobHandle h;
  {
    SlurmExecutor first(fake.options());
    h = first.submit(job);
    first.poll(0);
  }
  std::filesystem::remove(fake.bin + "/scontrol.100_0");  // unknown, and no status file
  SlurmExecutor second(fake.options());
  EXPECT_FALSE(second.adopt(job, h));
  // Died before sbatch: no slurm.json at all.
  SlurmExecutor third(fake.options());
  const Job other = job_for(hash_of(2));
  const auto h2 = third.submit(other);
  SlurmExecutor fourth(fake.options());
  EXPECT_FALSE(fourth.adopt(other, h2));
}

void expect_refused(SlurmExecutorOptions o, const std::string& field, const std::string& says) {
  try {
    validate(o);
    ADD_FAILURE() << "accepted; expected a refusal naming " << field;
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
  }
}

TEST(SlurmExecutor, RefusesBadPartitionsOptionsAndPaths) {
  FakeSlurm fake;
  const auto base = fake.options();
  EXPECT_NO_THROW(validate(base));
  for (const char* bad :
       {"a b", "debug;rm -rf /", "$(id)", "`id`", "p\n#SBATCH --x", "a'b", "a,", ",a"}) {
    auto o = base;
    o.partition = bad;
    expect_refused(o, "--slurm-partition", "letters, digits");
  }
  for (const char* good : {"debug", "gpu.long_2-a", "short,long"}) {
    auto o = base;
    o.partition = good;
    EXPECT_NO_THROW(validate(o)) << good;
  }
  for (const char* bad : {"--wrap=rm", "--array=0-9", "--output=/tmp/x", "--partition=debug",
                          "--time=5", "-p", "--mem 4G", "--mem", "mem=4G", "--comment=$(id)",
                          "--comment=a b", "--comment=a;b", "--Mem=4G", "--comment='x'"}) {
    auto o = base;
    o.extra_sbatch = {"--mem=4G", bad};
    expect_refused(o, "--slurm-option", "");
  }
  for (const char* good : {"--mem=4G", "--account=proj_1", "--gres=gpu:1", "--qos=normal",
                           "--constraint=a&b|c", "--mail-user=me@example.org"}) {
    auto o = base;
    o.extra_sbatch = {good};
    EXPECT_NO_THROW(validate(o)) << good;
  }
  for (const char* good : {"90", "90:30", "1:30:00", "2-12", "2-12:30", "2-12:30:00"}) {
    auto o = base;
    o.time_limit = good;
    EXPECT_NO_THROW(validate(o)) << good;
  }
  for (const char* bad : {"1h", "-5", "1:2:3:4", "1-", "a", "1 2"}) {
    auto o = base;
    o.time_limit = bad;
    expect_refused(o, "--slurm-time", "Slurm time limit");
  }
  {
    auto bad = base;
    bad.partition = "x;id";
    EXPECT_THROW(SlurmExecutor{bad}, InputError);  // the executor validates what it is given
    EXPECT_FALSE(std::filesystem::exists(fake.shared));
  }
  auto o = base;
  o.shared_dir = "relative/dir";
  expect_refused(o, "--slurm-dir", "absolute");
  o.shared_dir = "/tmp/a%jdir";
  expect_refused(o, "--slurm-dir", "'%'");
  o = base;
  o.cpus_per_run = 0;
  expect_refused(o, "--slurm-cpus", "[1, 256]");
  o = base;
  o.array_throttle = -1;
  expect_refused(o, "--slurm-throttle", "[0, 100000]");
  o = base;
  o.bin_dir = fake.root + "/nowhere";
  expect_refused(o, "--slurm-bin", "no executable sbatch");
}

// The flags both CLIs share.
ExecutorSettings parse_flags(const std::vector<std::string>& args, const std::string& db) {
  ExecutorSettings s;
  for (std::size_t i = 0; i < args.size(); ++i)
    if (!parse_executor_flag(args, i, s)) throw std::runtime_error("not a flag: " + args[i]);
  finish_executor_settings(s, db, SS_BINARY);
  return s;
}

void expect_flag_refused(const std::vector<std::string>& args, const std::string& field,
                         const std::string& says) {
  try {
    parse_flags(args, "/tmp/x.db");
    ADD_FAILURE() << "accepted; expected a refusal naming " << field;
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
  }
}

TEST(ExecutorFlags, ParseAndRefuse) {
  FakeSlurm fake;
  const auto s = parse_flags(
      {"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-partition", "debug", "--slurm-cpus",
       "8", "--slurm-throttle", "3", "--slurm-option", "--mem=2G", "--slurm-option", "--qos=low",
       "--slurm-time", "1:00:00", "--slurm-max-jobs", "7"},
      fake.root + "/c.db");
  EXPECT_EQ(s.kind, ExecutorSettings::Kind::slurm);
  EXPECT_EQ(s.slurm.partition, "debug");
  EXPECT_EQ(s.slurm.cpus_per_run, 8);
  EXPECT_EQ(s.slurm.array_throttle, 3);
  EXPECT_EQ(s.slurm.max_jobs, 7u);
  EXPECT_EQ(s.slurm.time_limit, "1:00:00");
  EXPECT_EQ(s.slurm.extra_sbatch, (std::vector<std::string>{"--mem=2G", "--qos=low"}));
  EXPECT_EQ(s.slurm.shared_dir, fake.root + "/c.db.work");  // the default: DB.work
  EXPECT_EQ(parse_flags({"--workers", "3"}, "/tmp/x.db").workers, 3u);

  expect_flag_refused({"--executor", "pbs"}, "--executor", "local or slurm");
  expect_flag_refused({"--executor"}, "--executor", "needs a value");
  expect_flag_refused({"--slurm-partition", "debug"}, "--slurm-partition",
                      "needs --executor slurm");
  expect_flag_refused({"--executor", "slurm", "--slurm-bin", fake.bin, "--workers", "2"},
                      "--workers", "--slurm-max-jobs");
  expect_flag_refused({"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-cpus", "0"},
                      "--slurm-cpus", "[1, 256]");
  expect_flag_refused({"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-partition", "a;b"},
                      "--slurm-partition", "letters");
  expect_flag_refused(
      {"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-option", "--wrap=id"},
      "--slurm-option", "set by spreadsense");
}

json function_campaign(const std::string& name) {
  return {{"name", name},
          {"base", {{"preset", "function"}, {"overrides", {{"noise_std", 0.25}}}}},
          {"factors",
           {{{"param", "x1"}, {"levels", {-3, 0, 3}}}, {{"param", "x2"}, {"levels", {-3, 3}}}}},
          {"design", {{"type", "oat"}}},
          {"replicates", {{"new_generation", 2}}},
          {"metrics", {"y"}},
          {"limits", {{"max_runs", 100}, {"run_timeout_s", 60}, {"max_attempts", 2}}}};
}

std::map<std::string, double> metrics_by_run(db::Store& store, const CampaignPlan& plan) {
  std::map<std::string, double> out;
  for (const auto& r : plan.runs) {
    const auto rec = store.get_run(r.hash);
    if (rec && rec->metrics.count("y")) out[r.hash] = rec->metrics.at("y");
  }
  return out;
}

db::CampaignStatus run_with(db::Store& store, std::int64_t id, Executor& ex,
                            const std::atomic<bool>* stop = nullptr) {
  SchedulerOptions so;
  so.max_attempts = 2;
  so.run_timeout_s = 60;
  so.poll_s = 0.02;
  so.stop = stop;
  Scheduler scheduler(store, ex, so);
  return scheduler.run(id);
}

// The generated task script, run by the fake sbatch with the real worker, gives the same
// metrics as the local pool, per run.
TEST(SlurmExecutor, TaskScriptRunsTheWorkerAndMatchesTheLocalPool) {
  FakeSlurm fake;
  fake.set_mode("run");
  const auto plan = load_campaign(function_campaign("fn-slurm-vs-local"));
  db::Store slurm_store(fake.root + "/slurm.db"), local_store(fake.root + "/local.db");
  const auto a =
      slurm_store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  const auto b =
      local_store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  SlurmExecutor slurm(fake.options());
  EXPECT_EQ(run_with(slurm_store, a, slurm), db::CampaignStatus::done);
  LocalExecutor local({SS_BINARY, fake.root + "/local.work", 2, 1, 2.0});
  EXPECT_EQ(run_with(local_store, b, local), db::CampaignStatus::done);
  const auto ms = metrics_by_run(slurm_store, plan), ml = metrics_by_run(local_store, plan);
  EXPECT_EQ(ms.size(), plan.runs.size());
  EXPECT_EQ(ms, ml);
  EXPECT_EQ(fake.sbatch_calls(), 1);  // one array for the whole (small) campaign
  for (const auto& r : plan.runs) {
    const auto status =
        json::parse(read_file(fake.shared + "/" + r.hash + "/attempt-1/status.json"));
    EXPECT_EQ(status["exit_code"], 0);
    EXPECT_GE(status["ended_s"].get<double>(), status["started_s"].get<double>());
  }
}

// Success without a valid result.json, through the scheduler: the run fails (after its
// attempts), it is not recorded done.
TEST(SlurmExecutor, SuccessWithoutResultFailsTheRun) {
  FakeSlurm fake;
  fake.set_mode("run");
  // A "worker" that exits 0 and writes nothing.
  const std::string fake_worker = fake.root + "/silent-worker";
  write_file(fake_worker, "#!/bin/sh\nexit 0\n");
  std::filesystem::permissions(fake_worker, std::filesystem::perms::owner_all);
  auto o = fake.options();
  o.worker_binary = fake_worker;
  json spec = function_campaign("fn-no-result");
  spec["factors"] = json::array({{{"param", "x1"}, {"levels", {-3, 3}}}});
  spec.erase("replicates");
  const auto plan = load_campaign(spec);
  db::Store store(fake.root + "/c.db");
  const auto id = store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  SlurmExecutor ex(o);
  EXPECT_EQ(run_with(store, id, ex), db::CampaignStatus::failed);
  const auto p = store.campaign_progress(id);
  EXPECT_EQ(p.done, 0);
  EXPECT_EQ(p.failed, p.total);
  for (const auto& r : plan.runs) {
    const auto rec = store.get_run(r.hash);
    ASSERT_TRUE(rec);
    EXPECT_EQ(rec->run.attempts, 2);  // max_attempts: the policy retried it once
    EXPECT_NE(rec->run.reason.find("no valid result.json"), std::string::npos) << rec->run.reason;
  }
}

// A stopped scheduler leaves Slurm jobs queued; the next one adopts them and submits nothing
// again: every run computed once.
TEST(SlurmExecutor, StopAndRestartAdoptsQueuedJobs) {
  FakeSlurm fake;
  const auto plan = load_campaign(function_campaign("fn-restart"));
  db::Store store(fake.root + "/c.db");
  const auto id = store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  std::atomic<bool> stop{false};
  {
    SlurmExecutor ex(fake.options());
    // Stops once the first array is out: the fake keeps its tasks PENDING.
    SchedulerOptions so;
    so.poll_s = 0.02;
    so.stop = &stop;
    so.on_progress = [&](const CampaignState&) {
      if (fake.sbatch_calls() > 0) stop.store(true);
    };
    Scheduler scheduler(store, ex, so);
    EXPECT_EQ(scheduler.run(id), db::CampaignStatus::running);
  }
  ASSERT_EQ(fake.sbatch_calls(), 1);
  EXPECT_EQ(store.campaign_progress(id).running, static_cast<std::int64_t>(plan.runs.size()));
  // The cluster runs them while no orchestrator watches.
  const auto args = fake.sbatch_args(100);
  const std::string batch = args[args.size() - 4];
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    const std::string cmd = "SLURM_ARRAY_TASK_ID=" + std::to_string(i) + " bash " + batch +
                            "/task.sh " + batch + " " + SS_BINARY + " 1 " + fake.shared +
                            " >/dev/null 2>&1";
    const int rc = std::system(cmd.c_str());  // test-owned paths only
    fake.set_scontrol("100_" + std::to_string(i), rc == 0 ? "COMPLETED" : "FAILED", "0:0");
  }
  fake.set_squeue("");
  SlurmExecutor ex(fake.options());
  EXPECT_EQ(run_with(store, id, ex), db::CampaignStatus::done);
  EXPECT_EQ(fake.sbatch_calls(), 1);
  for (const auto& r : plan.runs) {
    const auto rec = store.get_run(r.hash);
    ASSERT_TRUE(rec);
    EXPECT_EQ(rec->run.status, db::RunState::done);
    EXPECT_EQ(rec->run.attempts, 1);
  }
}

}  // namespace
