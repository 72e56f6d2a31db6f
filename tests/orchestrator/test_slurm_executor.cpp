// The Slurm executor against fake sbatch/squeue/scontrol/scancel scripts that the tests write
// into a temporary directory: what each Slurm state becomes for the scheduler, what may reach
// sbatch, adoption after a restart without a second submission. The fake sbatch either leaves
// its tasks queued (squeue lists them PENDING) or runs the generated task script at once, with
// the real worker, and records the outcome where scontrol reports it. A real Slurm is
// tests/slurm/run.sh's business.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/input_error.hpp"
#include "engine/util/subprocess.hpp"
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
for ((j = 0; j < k; j++)); do [[ "${args[$j]}" == */task.sh ]] && break; done
script="${args[$j]}"; batch="${args[$((j+1))]}"; script_args=("${args[@]:$((j+1))}")
tasks=$(wc -l < "$batch/manifest")
for ((i = 0; i < tasks; i++)); do
  if [ "$(cat "$d/mode" 2>/dev/null)" = run ]; then
    SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_JOB_ID=$n SLURM_JOB_ID=$((n * 1000 + i)) \
      bash "$script" "${script_args[@]}" >/dev/null 2>&1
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
  return Job{
      hash, R"({"kind":"function","name":"ishigami","x1":1,"x2":2,"x3":3})", attempt, 120, {}};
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
  // The script's arguments: batch dir, worker, threads (= CPUs per run), shared dir, and the
  // jobs' checkpoint policy (the default: on, the worker's intervals).
  ASSERT_GE(args.size(), 8u);
  const std::vector<std::string> script_args(args.end() - 8, args.end());
  EXPECT_EQ(script_args[0], script_args[1] + "/task.sh");
  EXPECT_EQ(std::vector<std::string>(script_args.begin() + 2, script_args.end()),
            (std::vector<std::string>{SS_BINARY, "4", fake.shared, "1", "0", "0"}));
  const std::string batch = script_args[1];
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
  const std::string batch = args[args.size() - 7];
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    const std::string cmd = "SLURM_ARRAY_TASK_ID=" + std::to_string(i) + " bash " + batch +
                            "/task.sh " + batch + " " + SS_BINARY + " 1 " + fake.shared +
                            " 1 0 0 >/dev/null 2>&1";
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

// --- checkpoints, the time-limit warning and resubmission (issue 19)

std::string checkpoint_file(const FakeSlurm& fake, const std::string& hash, long long step) {
  char name[64];
  std::snprintf(name, sizeof name, "checkpoint-step-%015lld.ssckpt", step);
  const std::string dir = fake.shared + "/" + hash + "/checkpoints";
  std::filesystem::create_directories(dir);
  write_file(dir + "/" + name, "checkpoint bytes");
  return dir + "/" + name;
}

std::string signal_arg_of(const std::vector<std::string>& args) {
  for (const auto& a : args)
    if (a.rfind("--signal=", 0) == 0) return a;
  return "";
}

// sbatch(1): --signal=[{R|B}:]<sig_num>[@sig_time]; B: for the batch shell, which runs the
// worker itself. sig_time: the flag's seconds, at most half a limit derived from the timeout.
TEST(SlurmCheckpoints, SbatchGetsTheTimeLimitWarning) {
  FakeSlurm fake;
  auto o = fake.options();
  const CheckpointPolicy on;
  {
    SlurmExecutor ex(o);  // default 120 s; run timeout 3600 s: a 60-minute limit
    EXPECT_EQ(signal_arg_of(ex.sbatch_args("/b", 1, 3600, on)), "--signal=B:USR1@120");
    // A 120 s timeout is a 2-minute limit: the warning comes at its half, 60 s before.
    EXPECT_EQ(signal_arg_of(ex.sbatch_args("/b", 1, 120, on)), "--signal=B:USR1@60");
    EXPECT_EQ(ex.signal_arg(30), "--signal=B:USR1@30");  // 1 minute at least
  }
  o.time_limit = "1:00:00";  // given: taken as it is (validation keeps it below the limit)
  o.signal_before_s = 900;
  EXPECT_EQ(SlurmExecutor(o).signal_arg(60), "--signal=B:USR1@900");
  o.signal_before_s = 0;
  EXPECT_EQ(signal_arg_of(SlurmExecutor(o).sbatch_args("/b", 1, 60, on)), "");
  // Through a submission: the argument reaches sbatch before the script.
  auto d = fake.options();
  d.signal_before_s = 45;
  SlurmExecutor ex(d);
  ex.submit(job_for(hash_of(1)));
  ex.poll(0);
  const auto args = fake.sbatch_args(100);
  const auto signal = std::find(args.begin(), args.end(), "--signal=B:USR1@45");
  ASSERT_NE(signal, args.end());
  EXPECT_LT(static_cast<std::size_t>(signal - args.begin()), args.size() - 8);  // the script
}

TEST(SlurmCheckpoints, ScriptArgumentsCarryTheCheckpointPolicy) {
  FakeSlurm fake;
  const auto o = fake.options();
  CheckpointPolicy p;
  EXPECT_EQ(slurm_task_arguments(o, p),
            (std::vector<std::string>{SS_BINARY, "1", fake.shared, "1", "0", "0"}));
  p.every_s = 30;
  p.every_steps = 5000;
  EXPECT_EQ(slurm_task_arguments(o, p),
            (std::vector<std::string>{SS_BINARY, "1", fake.shared, "1", "30", "5000"}));
  p.enabled = false;
  EXPECT_EQ(slurm_task_arguments(o, p)[3], "0");
  // Jobs of different policies go out as different arrays (the arguments are the array's).
  SlurmExecutor ex(o);
  Job a = job_for(hash_of(1)), b = job_for(hash_of(2)), c = job_for(hash_of(3));
  b.checkpoints.every_s = 30;
  ex.submit(a);
  ex.submit(b);
  ex.submit(c);
  ex.poll(0);
  ASSERT_EQ(fake.sbatch_calls(), 2);
  const auto first = fake.sbatch_args(100), second = fake.sbatch_args(101);
  EXPECT_EQ(first[first.size() - 2], "0");
  EXPECT_EQ(second[second.size() - 2], "30");
  EXPECT_EQ(read_file(first[first.size() - 7] + "/manifest"),
            hash_of(1) + " 1\n" + hash_of(3) + " 1\n");
  EXPECT_EQ(read_file(second[second.size() - 7] + "/manifest"), hash_of(2) + " 1\n");
}

// A stand-in worker for the task script: records its arguments and exits 0 with a result, or
// (waiting) runs until SIGTERM, then writes a cancelled result and exits 4, as the real one does.
std::string fake_worker(const FakeSlurm& fake, bool waiting) {
  const std::string path = fake.root + (waiting ? "/waiting-worker" : "/quick-worker");
  write_file(path, std::string(R"SH(#!/bin/bash
out=""; prev=""
for a in "$@"; do [ "$prev" = --out ] && out="$a"; prev="$a"; done
printf '%s\n' "$@" > "$out/argv"
trap 'echo "{\"status\":\"cancelled\"}" > "$out/result.json"; echo "$(date +%s.%N)" > "$out/got_term"; exit 4' TERM
echo '{"event":"start","pid":1}'
)SH") + (waiting ? "touch \"$out/ready\"\nwhile :; do sleep 0.02; done\n" : "") +
                       "echo '{\"status\":\"ok\",\"metrics\":{\"y\":1}}' > \"$out/result.json\"\n");
  std::filesystem::permissions(path, std::filesystem::perms::owner_all);
  return path;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The script builds the worker's command line from the worker protocol: --checkpoint with the
// run's checkpoint folder, and only the intervals that are set.
TEST(SlurmCheckpoints, TaskScriptPassesTheCheckpointFolderAndIntervals) {
  FakeSlurm fake;
  fake.set_mode("run");
  auto o = fake.options();
  o.worker_binary = fake_worker(fake, false);
  SlurmExecutor ex(o);
  Job a = job_for(hash_of(1)), b = job_for(hash_of(2)), c = job_for(hash_of(3));
  b.checkpoints.every_s = 30;
  b.checkpoints.every_steps = 7000;
  c.checkpoints.enabled = false;
  for (const Job& j : {a, b, c}) ex.submit(j);
  std::vector<FinishedJob> finished;
  for (int i = 0; i < 100 && finished.size() < 3; ++i)
    for (auto& f : ex.poll(0.02)) finished.push_back(f);
  ASSERT_EQ(finished.size(), 3u);
  const auto argv = [&](const Job& j) {
    return lines_of(read_file(fake.shared + "/" + j.run_hash + "/attempt-1/argv"));
  };
  const auto out = [&](const Job& j) { return fake.shared + "/" + j.run_hash + "/attempt-1"; };
  const auto plain = [&](const Job& j) {
    return std::vector<std::string>{"worker", "--job", fake.shared + "/" + j.run_hash + "/job.json",
                                    "--out",  out(j),  "--threads",
                                    "1"};
  };
  auto expected = plain(a);
  expected.insert(expected.end(),
                  {"--checkpoint", fake.shared + "/" + a.run_hash + "/checkpoints"});
  EXPECT_EQ(argv(a), expected);
  expected = plain(b);
  expected.insert(expected.end(),
                  {"--checkpoint", fake.shared + "/" + b.run_hash + "/checkpoints",
                   "--checkpoint-every-s", "30", "--checkpoint-every-steps", "7000"});
  EXPECT_EQ(argv(b), expected);
  EXPECT_EQ(argv(c), plain(c));
  for (const Job& j : {a, b, c}) {
    const auto status = json::parse(read_file(out(j) + "/status.json"));
    EXPECT_EQ(status["exit_code"], 0);
    EXPECT_EQ(status["time_limit_signal"], false);
  }
  EXPECT_EQ(ex.checkpoint_dir(a), fake.shared + "/" + a.run_hash + "/checkpoints");
}

// The task script as Slurm runs it: the leader of its own process group (setsid here). The
// time-limit warning (--signal=B:USR1) goes to the shell alone; scancel and the limit itself
// send SIGTERM to every process. Either way the worker gets SIGTERM and exits cancelled, the
// shells outlive it, and status.json has its exit code and says whether the warning came.
TEST(SlurmCheckpoints, TaskScriptPassesTheWarningOnAsSigterm) {
  for (const bool warning : {true, false}) {
    FakeSlurm fake;
    const std::string worker = fake_worker(fake, true);
    const std::string batch = fake.shared + "/batches/1";
    std::filesystem::create_directories(batch);
    write_file(batch + "/manifest", hash_of(4) + " 1\n");
    write_file(batch + "/task.sh", slurm_task_script());
    const std::string out = fake.shared + "/" + hash_of(4) + "/attempt-1";
    SpawnOptions so;
    so.argv = {"/usr/bin/env",
               "SLURM_ARRAY_TASK_ID=0",
               "/usr/bin/setsid",
               "/bin/bash",
               batch + "/task.sh",
               batch,
               worker,
               "1",
               fake.shared,
               "1",
               "0",
               "0"};
    so.err = ChildStream::to_file(fake.root + "/task.err");
    const Child child = spawn(so);
    for (int i = 0; i < 3000 && !std::filesystem::exists(out + "/ready"); ++i) ::usleep(10000);
    ASSERT_TRUE(std::filesystem::exists(out + "/ready")) << read_file(fake.root + "/task.err");
    if (warning) {
      ::kill(child.pid, SIGUSR1);
    } else {
      ::kill(-child.pid, SIGTERM);  // the whole process group, as slurmstepd does
    }
    const int status = reap(child.pid);
    ASSERT_TRUE(WIFEXITED(status)) << status;
    EXPECT_EQ(WEXITSTATUS(status), 4) << read_file(fake.root + "/task.err");
    EXPECT_TRUE(std::filesystem::exists(out + "/got_term"));
    const auto s = json::parse(read_file(out + "/status.json"));
    EXPECT_EQ(s["exit_code"], 4);
    EXPECT_EQ(s["time_limit_signal"], warning);
    EXPECT_FALSE(std::filesystem::exists(out + "/status.json.rc"));
  }
}

TEST(SlurmCheckpoints, TaskScriptRefusesBadArguments) {
  FakeSlurm fake;
  const std::string batch = fake.shared + "/batches/2";
  std::filesystem::create_directories(batch);
  write_file(batch + "/manifest", hash_of(5) + " 1\n");
  write_file(batch + "/task.sh", slurm_task_script());
  const auto run = [&](std::vector<std::string> args) {
    std::vector<std::string> argv = {"/usr/bin/env", "SLURM_ARRAY_TASK_ID=0", "/bin/bash",
                                     batch + "/task.sh"};
    argv.insert(argv.end(), args.begin(), args.end());
    return run_command(argv, 30);
  };
  const std::string w = fake_worker(fake, false);
  auto r = run({batch, w, "1", fake.shared, "2", "0", "0"});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("checkpoints '2'"), std::string::npos) << r.err;
  r = run({batch, w, "1", fake.shared, "1", "30s", "0"});
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("every_s '30s'"), std::string::npos) << r.err;
  r = run({batch, w, "1", fake.shared, "1", "0", "$(id)"});
  EXPECT_EQ(r.rc, 2);
  r = run({batch, w, "1", fake.shared});  // an old script's arguments
  EXPECT_EQ(r.rc, 2);
  EXPECT_NE(r.err.find("takes 7 arguments, got 4"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(fake.shared + "/" + hash_of(5)));  // nothing ran
}

// What counts as an interruption to continue from (the Slurm states' meanings, sbatch --signal
// and the worker's exit codes), and what progress is.
TEST(SlurmCheckpoints, ResubmitDecision) {
  const auto end = [](SlurmState state, std::optional<int> status_code) {
    TaskEnd e;
    e.state = state;
    e.status_exit_code = status_code;
    return e;
  };
  for (SlurmState s : {SlurmState::timeout, SlurmState::preempted, SlurmState::node_fail})
    EXPECT_TRUE(was_interrupted(end(s, std::nullopt))) << slurm_state_name(s);
  // The worker answered the warning: exit 4, the task FAILED (non-zero exit) or, forgotten by
  // Slurm, known from its status file; Slurm's exit code when there is no status file.
  EXPECT_TRUE(was_interrupted(end(SlurmState::failed, 4)));
  EXPECT_TRUE(was_interrupted(end(SlurmState::unknown, 4)));
  TaskEnd by_slurm_code = end(SlurmState::failed, std::nullopt);
  by_slurm_code.slurm_exit_code = 4;
  EXPECT_TRUE(was_interrupted(by_slurm_code));
  for (int code : {0, 1, 2, 3, 143})
    EXPECT_FALSE(was_interrupted(end(SlurmState::failed, code))) << code;
  for (SlurmState s : {SlurmState::cancelled, SlurmState::out_of_memory, SlurmState::boot_fail,
                       SlurmState::deadline, SlurmState::completed})
    EXPECT_FALSE(was_interrupted(end(s, std::nullopt))) << slurm_state_name(s);
  EXPECT_FALSE(was_interrupted(end(SlurmState::cancelled, 4)));  // a user's scancel
  TaskEnd asked = end(SlurmState::failed, 4);
  asked.cancel_requested = true;  // spreadsense stopped it
  EXPECT_FALSE(was_interrupted(asked));
  TaskEnd finished = end(SlurmState::timeout, std::nullopt);
  finished.result_finished = true;  // the worker was done when the limit came
  EXPECT_FALSE(was_interrupted(finished));

  const TaskEnd timeout = end(SlurmState::timeout, std::nullopt);
  EXPECT_TRUE(continues_from_checkpoint(timeout, 100, std::nullopt));
  EXPECT_TRUE(continues_from_checkpoint(timeout, 101, 100));
  EXPECT_FALSE(continues_from_checkpoint(timeout, 100, 100));  // no progress in this try
  EXPECT_FALSE(continues_from_checkpoint(timeout, std::nullopt, std::nullopt));
  EXPECT_FALSE(continues_from_checkpoint(end(SlurmState::failed, 1), 200, 100));
}

TEST(SlurmCheckpoints, NewestCheckpointStepIsTheLargestInTheFolder) {
  FakeSlurm fake;
  const std::string dir = fake.shared + "/x/checkpoints";
  EXPECT_EQ(newest_checkpoint_step(dir), std::nullopt);  // no folder
  std::filesystem::create_directories(dir);
  EXPECT_EQ(newest_checkpoint_step(dir), std::nullopt);
  checkpoint_file(fake, "x", 1200);
  checkpoint_file(fake, "x", 340);
  write_file(dir + "/checkpoint-step-000000000009999.ssckpt.tmp.4242", "unfinished write");
  std::filesystem::create_directories(dir + "/99999");
  EXPECT_EQ(newest_checkpoint_step(dir), 1200);
  checkpoint_file(fake, "x", 0);
  EXPECT_EQ(newest_checkpoint_step(dir), 1200);
}

TEST(SlurmCheckpoints, TimeLimitsInSeconds) {
  EXPECT_EQ(slurm_time_limit_seconds("90"), 5400);
  EXPECT_EQ(slurm_time_limit_seconds("90:30"), 5460);  // rounded up to whole minutes
  EXPECT_EQ(slurm_time_limit_seconds("1:30:00"), 5400);
  EXPECT_EQ(slurm_time_limit_seconds("2-12"), (2 * 24 + 12) * 3600);
  EXPECT_EQ(slurm_time_limit_seconds("2-12:30"), (2 * 24 + 12) * 3600 + 1800);
  EXPECT_EQ(slurm_time_limit_seconds("1-0:0:1"), 86400 + 60);
  EXPECT_EQ(slurm_time_limit_seconds("0"), 0);  // Slurm: no limit
  EXPECT_EQ(slurm_time_limit_seconds("1h"), std::nullopt);
  EXPECT_EQ(slurm_time_limit_seconds(""), std::nullopt);
}

TEST(SlurmCheckpoints, SignalFlagIsValidated) {
  FakeSlurm fake;
  const auto s = parse_flags({"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-signal-s",
                              "300", "--slurm-time", "1:00:00"},
                             fake.root + "/c.db");
  EXPECT_EQ(s.slurm.signal_before_s, 300);
  EXPECT_EQ(parse_flags({"--executor", "slurm", "--slurm-bin", fake.bin}, fake.root + "/c.db")
                .slurm.signal_before_s,
            120);
  expect_flag_refused({"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-signal-s", "-1"},
                      "--slurm-signal-s", "[0, 65535]");
  expect_flag_refused({"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-signal-s", "70000"},
                      "--slurm-signal-s", "[0, 65535]");
  expect_flag_refused({"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-signal-s", "60",
                       "--slurm-time", "1"},
                      "--slurm-signal-s", "less than the time limit");
  expect_flag_refused({"--slurm-signal-s", "60"}, "--slurm-signal-s", "needs --executor slurm");
  expect_flag_refused(
      {"--executor", "slurm", "--slurm-bin", fake.bin, "--slurm-option", "--signal=B:USR1@9"},
      "--slurm-option", "set by spreadsense");
  auto o = fake.options();
  o.signal_before_s = 65536;
  expect_refused(o, "--slurm-signal-s", "[0, 65535]");
}

// One job through the fake cluster: try 1 is warned, checkpoints at step 500 and exits
// cancelled; it goes out again as the same attempt and handle; try 2 resumes and finishes.
TEST(SlurmCheckpoints, InterruptedTryContinuesAsTheSameAttempt) {
  FakeSlurm fake;
  SlurmExecutor ex(fake.options());
  const Job job = job_for(hash_of(6), 2);
  const JobHandle h = ex.submit(job);
  ex.poll(0);
  ASSERT_EQ(fake.sbatch_calls(), 1);
  const std::string out = fake.shared + "/" + job.run_hash + "/attempt-2";
  // Try 1: warned, checkpointed, exited cancelled (the script exits 4: Slurm says FAILED).
  checkpoint_file(fake, job.run_hash, 500);
  write_file(out + "/stdout.log", R"({"event":"start","pid":7})"
                                  "\n");
  write_file(out + "/stderr.log", "try 1 stderr\n");
  write_file(out + "/result.json", R"({"status":"cancelled"})");
  write_file(out + "/status.json",
             R"({"exit_code":4,"started_s":100,"ended_s":130,"time_limit_signal":true})");
  fake.set_squeue("");
  fake.set_scontrol("100_0", "FAILED", "4:0");
  EXPECT_TRUE(ex.poll(0.05).empty());  // not over: submitted again
  ASSERT_EQ(fake.sbatch_calls(), 2);
  EXPECT_EQ(ex.running(), 1u);
  const auto args = fake.sbatch_args(101);
  EXPECT_EQ(read_file(args[args.size() - 7] + "/manifest"), job.run_hash + " 2\n");
  EXPECT_FALSE(std::filesystem::exists(out + "/result.json"));  // try 1's is not try 2's
  EXPECT_FALSE(std::filesystem::exists(out + "/status.json"));
  EXPECT_EQ(read_file(out + "/try-1.stderr.log"), "try 1 stderr\n");
  auto record = json::parse(read_file(out + "/slurm.json"));
  EXPECT_EQ(record["handle"], h.id);
  EXPECT_EQ(record["array_job_id"], "101");
  EXPECT_EQ(record["try"], 2);
  EXPECT_EQ(record["checkpoint_step_at_submit"], 500);
  ASSERT_EQ(record["earlier_tries"].size(), 1u);
  const json& try1 = record["earlier_tries"][0];
  EXPECT_EQ(try1["slurm_job"], "100_0");
  EXPECT_EQ(try1["state"], "FAILED");
  EXPECT_EQ(try1["exit_code"], 4);
  EXPECT_EQ(try1["time_limit_signal"], true);
  EXPECT_EQ(try1["checkpoint_step_at_submit"], nullptr);
  EXPECT_EQ(try1["checkpoint_step_at_end"], 500);
  // Try 2 resumes from step 500 and finishes.
  write_file(out + "/stdout.log", R"({"event":"resumed","step":500})"
                                  "\n");
  write_file(out + "/result.json", R"({"status":"ok","metrics":{"y":2}})");
  write_file(out + "/status.json", R"({"exit_code":0,"started_s":200,"ended_s":212.5})");
  fake.set_squeue("");
  fake.set_scontrol("101_0", "COMPLETED", "0:0");
  const auto f = poll_some(ex);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].handle, h);
  EXPECT_EQ(f[0].attempt, 2);
  EXPECT_EQ(f[0].end, FinishedJob::End::exited);
  EXPECT_EQ(f[0].exit_code, 0);
  EXPECT_EQ(f[0].resumed_from_step, 500);
  EXPECT_DOUBLE_EQ(f[0].wall_s, 30 + 12.5);  // both tries
  EXPECT_EQ(fake.sbatch_calls(), 2);
}

// No checkpoint later than at its submission: the try ends as it would without checkpoints.
TEST(SlurmCheckpoints, InterruptedTryWithoutProgressEnds) {
  FakeSlurm fake;
  SlurmExecutor ex(fake.options());
  const Job job = job_for(hash_of(7));
  checkpoint_file(fake, job.run_hash, 800);  // from an earlier attempt
  ex.submit(job);
  ex.poll(0);
  const std::string out = fake.shared + "/" + job.run_hash + "/attempt-1";
  fake.set_squeue("");
  fake.set_scontrol("100_0", "TIMEOUT", "0:15");  // killed before it wrote another
  const auto f = poll_some(ex);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_TRUE(f[0].timed_out);
  EXPECT_EQ(fake.sbatch_calls(), 1);
  // With progress but checkpoints off for the campaign (nothing of this run's to continue).
  Job off = job_for(hash_of(8));
  off.checkpoints.enabled = false;
  ex.submit(off);
  ex.poll(0);
  checkpoint_file(fake, off.run_hash, 900);
  fake.set_squeue("");
  fake.set_scontrol("101_0", "TIMEOUT", "0:15");
  const auto g = poll_some(ex);
  ASSERT_EQ(g.size(), 1u);
  EXPECT_TRUE(g[0].timed_out);
  // A user's scancel is not an interruption to continue from.
  const Job user = job_for(hash_of(9));
  ex.submit(user);
  ex.poll(0);
  checkpoint_file(fake, user.run_hash, 100);
  fake.set_squeue("");
  fake.set_scontrol("102_0", "CANCELLED", "0:15");
  const auto u = poll_some(ex);
  ASSERT_EQ(u.size(), 1u);
  EXPECT_EQ(u[0].end, FinishedJob::End::lost);
  EXPECT_EQ(fake.sbatch_calls(), 3);
}

// A restarted orchestrator adopts a job between two tries (the decision taken, sbatch not yet
// asked) and during its second try, with its tries so far.
TEST(SlurmCheckpoints, AdoptionKeepsTheTries) {
  FakeSlurm fake;
  const Job job = job_for(hash_of(1));
  const std::string out = fake.shared + "/" + job.run_hash + "/attempt-1";
  JobHandle h;
  {
    auto o = fake.options();
    SlurmExecutor first(o);
    h = first.submit(job);
    first.poll(0);
    checkpoint_file(fake, job.run_hash, 300);
    write_file(out + "/status.json", R"({"exit_code":4,"started_s":1,"ended_s":31})");
    fake.set_squeue("");
    fake.set_scontrol("100_0", "FAILED", "4:0");
    write_file(fake.bin + "/sbatch.fail", "");  // the resubmission does not get through
    EXPECT_TRUE(first.poll(0.05).empty());
  }  // the orchestrator dies with the resubmission decided
  std::filesystem::remove(fake.bin + "/sbatch.fail");
  EXPECT_EQ(json::parse(read_file(out + "/slurm.json"))["resubmitting"], true);
  {
    SlurmExecutor second(fake.options());
    ASSERT_TRUE(second.adopt(job, h));
    EXPECT_TRUE(second.poll(0.02).empty());  // submits try 2
  }
  ASSERT_EQ(fake.sbatch_calls(), 2);  // the refused call is not one
  auto record = json::parse(read_file(out + "/slurm.json"));
  EXPECT_EQ(record["try"], 2);
  EXPECT_EQ(record["array_job_id"], "101");
  EXPECT_EQ(record["checkpoint_step_at_submit"], 300);
  ASSERT_EQ(record["earlier_tries"].size(), 1u);
  // Adopted again while try 2 runs; it ends without a later checkpoint: reported, not resubmitted.
  fake.set_squeue("101|0|RUNNING\n");
  fake.set_scontrol("101_0", "RUNNING", "0:0");
  SlurmExecutor third(fake.options());
  ASSERT_TRUE(third.adopt(job, h));
  EXPECT_TRUE(third.poll(0.02).empty());
  write_file(out + "/status.json", R"({"exit_code":4,"started_s":40,"ended_s":50})");
  fake.set_squeue("");
  fake.set_scontrol("101_0", "FAILED", "4:0");
  const auto f = poll_some(third);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].end, FinishedJob::End::exited);
  EXPECT_EQ(f[0].exit_code, 4);
  EXPECT_DOUBLE_EQ(f[0].wall_s, 30 + 10);
  EXPECT_EQ(fake.sbatch_calls(), 2);
}

}  // namespace
