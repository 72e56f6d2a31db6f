// Campaign runs that resume from their checkpoints (issue 19): a worker killed mid-run, and an
// orchestrator stopped mid-run and started again, both finish the run from the checkpoint the
// run's folder holds, and the result is the one an uninterrupted worker gives (result.json
// without its timings, and final_state.data byte for byte). Real `spreadsense worker` processes
// (SS_BINARY) through the local executor, on a small packing bed.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "engine/worker/protocol.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/execution/local_executor.hpp"
#include "orchestrator/execution/scheduler.hpp"
#include "tests/temp_dir.hpp"

using namespace ss;
using namespace ss::campaign;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

struct TempDir : ss::testing::TempDir {
  TempDir() : ss::testing::TempDir("ss-resume") {}
};

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A packing bed of a few hundred particles settling for a fixed number of steps, checkpointed
// every 400 steps: a second or two of work, so that a stop after the second checkpoint (step
// 800) lands part-way even when the scheduler takes its 0.2 s poll to notice it.
json packing_campaign(const std::string& name, const json& limits) {
  return {{"name", name},
          {"base",
           {{"preset", "packing"},
            {"overrides", {{"particles", 300}, {"steps", 60000}}}}},
          {"factors",
           {{{"param", "sliding_friction"}, {"contact", "po/po"}, {"levels", {0.5}}}}},
          {"design", {{"type", "oat"}}},
          {"limits", limits}};
}

struct Campaign {
  TempDir dir;
  std::string db_path = dir.path + "/c.db";
  std::string work = dir.path + "/work";
  db::Store store{db_path};
  CampaignPlan plan;
  std::int64_t id = 0;
  std::string hash;

  explicit Campaign(const json& spec) : plan(load_campaign(spec)) {
    id = store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
    hash = plan.runs.at(0).hash;
  }
  std::string checkpoints() const { return worker::checkpoint_dir(work, hash); }
  std::string attempt(int n) const { return worker::attempt_dir(work, hash, n); }

  // Runs the scheduler on its own store connection until the campaign ends or `stop` is set.
  db::CampaignStatus run(const std::atomic<bool>* stop = nullptr) {
    db::Store own(db_path);
    LocalExecutor executor({SS_BINARY, work, 1, 1, 5.0});
    SchedulerOptions options;
    options.max_attempts = plan.spec.limits.max_attempts;
    options.run_timeout_s = plan.spec.limits.run_timeout_s;
    options.checkpoints = plan.spec.limits.checkpoints;
    options.store_check_s = 0.1;
    options.stop = stop;
    Scheduler scheduler(own, executor, options);
    return scheduler.run(id);
  }

  // Waits until the run's worker is recorded and has written a checkpoint past its first.
  std::int64_t worker_with_checkpoints() {
    for (int i = 0; i < 3000; ++i) {
      const auto r = store.get_run(hash);
      std::size_t files = 0;
      std::error_code ec;
      for (const auto& e : fs::directory_iterator(checkpoints(), ec))
        files += e.path().extension() == ".ssckpt";
      if (r && r->run.status == db::RunState::running && r->run.worker_pid &&
          *r->run.worker_pid != ::getpid() && files >= 2)
        return *r->run.worker_pid;
      std::this_thread::sleep_for(10ms);
    }
    return 0;
  }

  std::vector<std::string> events(const std::string& kind) {
    std::vector<std::string> out;
    for (const auto& e : store.list_events(id, 0, 100000))
      if (e.kind == kind) out.push_back(e.message);
    return out;
  }

  // The same job, run once by a worker that is never stopped (no checkpoints).
  std::string straight_run() const {
    const std::string job = worker::job_file(work, hash), out = dir.path + "/straight";
    const pid_t pid = ::fork();
    if (pid == 0) {
      const auto argv_s = worker::worker_command(SS_BINARY, job, out, 1);
      std::vector<char*> argv;
      for (const auto& a : argv_s) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      if (!std::freopen("/dev/null", "w", stdout)) ::_exit(126);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    return out;
  }
};

json without_timings(const std::string& result_path) {
  json j = json::parse(slurp(result_path));
  j.erase("timings");
  return j;
}

void expect_same_result(const Campaign& c, int attempt) {
  const std::string straight = c.straight_run();
  EXPECT_EQ(without_timings(c.attempt(attempt) + "/result.json"),
            without_timings(straight + "/result.json"));
  const std::string resumed_state = slurp(c.attempt(attempt) + "/final_state.data");
  EXPECT_FALSE(resumed_state.empty());
  EXPECT_TRUE(resumed_state == slurp(straight + "/final_state.data"))
      << "final_state.data of the resumed run differs from the uninterrupted run's";
}

}  // namespace

TEST(CampaignResume, AKilledWorkerIsRetriedFromItsCheckpointWithTheSameResult) {
  Campaign c(packing_campaign("resume-kill", {{"checkpoint_every_steps", 400}}));
  db::CampaignStatus status = db::CampaignStatus::queued;
  std::thread orchestrator([&] { status = c.run(); });
  const std::int64_t pid = c.worker_with_checkpoints();
  ASSERT_GT(pid, 0) << "no worker wrote two checkpoints";
  ASSERT_EQ(::kill(static_cast<pid_t>(pid), SIGKILL), 0);
  orchestrator.join();

  EXPECT_EQ(status, db::CampaignStatus::done);
  const auto run = c.store.get_run(c.hash);
  EXPECT_EQ(run->run.status, db::RunState::done);
  EXPECT_EQ(run->run.attempts, 2);
  const auto resumed = c.events("run_resumed");
  ASSERT_EQ(resumed.size(), 1u);
  EXPECT_NE(resumed[0].find("attempt 2 resumed from step "), std::string::npos) << resumed[0];
  EXPECT_EQ(resumed[0].find("from step 0 "), std::string::npos) << resumed[0];
  // The result says so too, and the run's checkpoints went once the result was stored.
  const json timings = json::parse(slurp(c.attempt(2) + "/result.json"))["timings"];
  EXPECT_GE(timings["checkpoints"]["resumed_from_step"].get<std::int64_t>(), 800);
  EXPECT_FALSE(fs::exists(c.checkpoints()));
  expect_same_result(c, 2);
}

TEST(CampaignResume, AStoppedOrchestratorsRunResumesOnTheNextStartAndKeepsItsLastCheckpoint) {
  Campaign c(packing_campaign("resume-stop",
                              {{"checkpoint_every_steps", 400}, {"keep_checkpoint", true}}));
  std::atomic<bool> stop{false};
  db::CampaignStatus first = db::CampaignStatus::queued;
  std::thread orchestrator([&] { first = c.run(&stop); });
  ASSERT_GT(c.worker_with_checkpoints(), 0) << "no worker wrote two checkpoints";
  stop = true;  // as SIGTERM to `campaign run` or the service does
  orchestrator.join();
  EXPECT_EQ(first, db::CampaignStatus::running);
  EXPECT_EQ(c.store.get_run(c.hash)->run.status, db::RunState::queued);

  EXPECT_EQ(c.run(), db::CampaignStatus::done);
  const auto resumed = c.events("run_resumed");
  ASSERT_EQ(resumed.size(), 1u);
  EXPECT_NE(resumed[0].find("attempt 2 resumed from step "), std::string::npos) << resumed[0];
  // keep_checkpoint: the newest checkpoint stays, alone.
  std::size_t left = 0;
  for (const auto& e : fs::directory_iterator(c.checkpoints())) {
    EXPECT_EQ(e.path().extension(), ".ssckpt") << e.path();
    ++left;
  }
  EXPECT_EQ(left, 1u);
  expect_same_result(c, 2);
}

TEST(CampaignResume, CheckpointLimitsAreReadAndCheckedNotPartOfTheRunsIdentity) {
  const auto plain = load_campaign(packing_campaign("ids", json::object()));
  EXPECT_TRUE(plain.spec.limits.checkpoints.enabled);
  EXPECT_EQ(plain.spec.limits.checkpoints.every_s, 0);
  EXPECT_FALSE(plain.spec.limits.checkpoints.keep_last);
  const auto tuned = load_campaign(packing_campaign(
      "ids", {{"checkpoint_every_s", 60}, {"checkpoints", false}, {"keep_checkpoint", true}}));
  EXPECT_EQ(tuned.spec.limits.checkpoints.every_s, 60);
  EXPECT_FALSE(tuned.spec.limits.checkpoints.enabled);
  EXPECT_EQ(tuned.runs.at(0).hash, plain.runs.at(0).hash);
  for (const json& bad : {json{{"checkpoint_every_s", 0}}, json{{"checkpoint_every_steps", -3}},
                          json{{"checkpoints", "yes"}}, json{{"keep_checkpoint", 1}}}) {
    try {
      load_campaign(packing_campaign("bad", bad));
      ADD_FAILURE() << "accepted " << bad.dump();
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), "limits." + bad.begin().key()) << e.what();
    }
  }
}
