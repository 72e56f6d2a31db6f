// The scheduler against a scripted executor: the orchestrator is told to stop while a worker
// is finishing. Found by tests/reliability (server SIGTERM then restart computed a run twice).

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/campaign/campaign_spec.hpp"
#include "orchestrator/execution/local_executor.hpp"
#include "orchestrator/execution/scheduler.hpp"
#include "tests/temp_dir.hpp"

using namespace ss;
using namespace ss::campaign;

namespace {

struct TempDir : ss::testing::TempDir {
  TempDir() : ss::testing::TempDir("ss-sched-faults") {}
};

// One slot. The first poll raises the stop flag (SIGTERM arriving mid-run); cancel() then
// reports the job as it ended: `exit_code`, with `result` (if any) written as its result.json.
class StopWhileFinishing : public Executor {
 public:
  StopWhileFinishing(std::atomic<bool>& stop, std::string dir, int exit_code, std::string result)
      : stop_(stop), dir_(std::move(dir)), exit_code_(exit_code), result_(std::move(result)) {}
  std::size_t slots() const override { return 1; }
  std::size_t running() const override { return job_ ? 1 : 0; }
  JobHandle submit(const Job& job) override {
    job_ = job;
    ++submitted;
    return JobHandle{1000 + submitted};
  }
  std::vector<FinishedJob> poll(double) override {
    stop_.store(true);
    if (!cancelled_ || !job_) return {};
    FinishedJob f;
    f.handle = JobHandle{1000 + submitted};
    f.run_hash = job_->run_hash;
    f.attempt = job_->attempt;
    f.end = FinishedJob::End::exited;
    f.exit_code = exit_code_;
    f.cancelled = true;
    f.result_path = dir_ + "/result.json";
    if (!result_.empty()) std::ofstream(f.result_path) << result_;
    job_.reset();
    return {f};
  }
  void cancel(const JobHandle&) override { cancelled_ = true; }
  std::optional<JobProgress> progress(const JobHandle&) const override { return std::nullopt; }
  bool adopt(const Job&, const JobHandle&) override { return false; }
  int submitted = 0;

 private:
  std::atomic<bool>& stop_;
  std::string dir_;
  int exit_code_;
  std::string result_;
  std::optional<Job> job_;
  bool cancelled_ = false;
};

struct Outcome {
  db::RunState status;
  int attempts;
  std::map<std::string, double> metrics;
  db::CampaignStatus campaign;
  std::int64_t queued;
};

Outcome stop_while_finishing(int exit_code, const std::string& result) {
  TempDir dir;
  db::Store store(dir.path + "/s.db");
  const json file = {{"name", "stop-while-finishing"},
                     {"base", {{"preset", "function"}}},
                     {"factors", {{{"param", "x1"}, {"levels", {0.5, 1.0}}}}},
                     {"design", {{"type", "oat"}}}};
  const auto plan = plan_campaign(parse_campaign_spec(file));
  const auto id = store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  std::atomic<bool> stop{false};
  StopWhileFinishing executor(stop, dir.path, exit_code, result);
  SchedulerOptions options;
  options.stop = &stop;
  options.poll_s = 0.01;
  Scheduler scheduler(store, executor, options);
  Outcome out;
  out.campaign = scheduler.run(id);
  EXPECT_EQ(executor.submitted, 1);
  const auto links = store.campaign_runs(id);
  EXPECT_GE(links.size(), 2u);
  const auto run = store.get_run(links.front().run_hash);
  out.status = run->run.status;
  out.attempts = run->run.attempts;
  out.metrics = run->metrics;
  out.queued = store.campaign_progress(id).queued;
  return out;
}

}  // namespace

TEST(SchedulerFaults, AResultFinishedBeforeTheStopIsKeptNotComputedAgain) {
  // The worker wrote its result and exited 0 just as the orchestrator was told to stop.
  const auto o = stop_while_finishing(
      0, R"({"status": "ok", "reason": "", "metrics": {"y": 2.5}, "series": {}, "timings": {}})");
  EXPECT_EQ(o.status, db::RunState::done);
  EXPECT_EQ(o.attempts, 1);
  ASSERT_EQ(o.metrics.count("y"), 1u);
  EXPECT_EQ(o.metrics.at("y"), 2.5);
  EXPECT_EQ(o.campaign, db::CampaignStatus::running);  // stopped, to resume with the rest
  EXPECT_GE(o.queued, 1);
}

TEST(SchedulerFaults, AWorkerStoppedMidRunGoesBackToTheQueue) {
  // SIGTERM reached the worker in time: it exits 4 (cancelled) with a cancelled result.
  const auto o = stop_while_finishing(
      4, R"({"status": "cancelled", "reason": "cancelled by SIGTERM", "metrics": {}})");
  EXPECT_EQ(o.status, db::RunState::queued);
  EXPECT_TRUE(o.metrics.empty());
}

TEST(SchedulerFaults, AStoppedWorkerWithABrokenResultGoesBackToTheQueue) {
  // Exit 0 but a half-written result: nothing to keep.
  const auto o = stop_while_finishing(0, R"({"status": "ok", "metrics": {"y": 2)");
  EXPECT_EQ(o.status, db::RunState::queued);
  EXPECT_TRUE(o.metrics.empty());
}

namespace {

// A run left `running` by an orchestrator that died (claimed as attempt 1), whose worker may
// have written `result_text` as its result.json; then a new orchestrator runs the campaign.
struct Resumed {
  db::RunRecord left;               // the run that was left running
  std::vector<db::RunRecord> rest;  // the others
  int kept_events = 0;
};

Resumed resume_after_death(const std::string& result_text) {
  TempDir dir;
  db::Store store(dir.path + "/s.db");
  const json file = {{"name", "resume-keeps-results"},
                     {"base", {{"preset", "function"}}},
                     {"factors", {{{"param", "x1"}, {"levels", {0.5, 1.0}}}}},
                     {"design", {{"type", "oat"}}}};
  const auto plan = plan_campaign(parse_campaign_spec(file));
  const auto id = store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
  const auto claimed = store.claim_next_run(id, 999999);  // the dead orchestrator's claim
  EXPECT_TRUE(claimed);
  const std::string work = dir.path + "/work";
  if (!result_text.empty()) {
    std::filesystem::create_directories(work + "/" + claimed->hash + "/attempt-1");
    std::ofstream(work + "/" + claimed->hash + "/attempt-1/result.json") << result_text;
  }
  LocalExecutor executor({SS_BINARY, work, 1, 1, 2.0});
  Scheduler scheduler(store, executor, SchedulerOptions{});
  EXPECT_EQ(scheduler.run(id), db::CampaignStatus::done);
  Resumed out;
  for (const auto& link : store.campaign_runs(id)) {
    const auto rec = store.get_run(link.run_hash);
    if (link.run_hash == claimed->hash)
      out.left = *rec;
    else
      out.rest.push_back(*rec);
  }
  for (const auto& e : store.list_events(id, 0, 1000))
    out.kept_events += e.kind == "run_result_kept";
  return out;
}

}  // namespace

TEST(SchedulerFaults, AResultWrittenWhileNoOrchestratorWatchedIsKept) {
  // y = 42 is not what the run computes (Ishigami at x2 = x3 = 0 gives sin(x1)): kept, not redone.
  const auto r = resume_after_death(R"({"status": "ok", "metrics": {"y": 42.0}, "series": {}})");
  EXPECT_EQ(r.left.run.status, db::RunState::done);
  EXPECT_EQ(r.left.run.attempts, 1);
  EXPECT_EQ(r.left.metrics.at("y"), 42.0);
  EXPECT_EQ(r.kept_events, 1);
  ASSERT_FALSE(r.rest.empty());
  for (const auto& rec : r.rest) {
    EXPECT_EQ(rec.run.status, db::RunState::done);
    EXPECT_EQ(rec.run.attempts, 1);
  }
}

TEST(SchedulerFaults, AHalfWrittenOrMissingResultIsComputedAgain) {
  for (const std::string& text :
       {std::string(R"({"status": "ok", "metrics": {"y": 4)"), std::string()}) {
    const auto r = resume_after_death(text);
    EXPECT_EQ(r.left.run.status, db::RunState::done) << text;
    EXPECT_EQ(r.left.run.attempts, 2) << text;
    EXPECT_EQ(r.kept_events, 0) << text;
    // Computed by a real worker: the closed form, not 4 or 42.
    const json scene = json::parse(r.left.run.scene_json);
    EXPECT_NEAR(r.left.metrics.at("y"), std::sin(scene["x1"].get<double>()), 1e-12) << text;
  }
}
