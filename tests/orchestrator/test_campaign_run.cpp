// Campaigns end to end: the scheduler drives real `spreadsense worker` processes (SS_BINARY)
// through the local executor, on function scenes (instant runs, closed-form answers) and on a
// short DEM scene where a run must last long enough to be killed.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <thread>

#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/execution/local_executor.hpp"
#include "orchestrator/campaign/report.hpp"
#include "orchestrator/execution/scheduler.hpp"
#include "tests/orchestrator/closed_form_functions.hpp"
#include "tests/temp_dir.hpp"

using namespace ss;
using namespace ss::campaign;
using namespace std::chrono_literals;

namespace {

struct TempDir : ss::testing::TempDir {
  TempDir() : ss::testing::TempDir("ss-campaign") {}
};

std::int64_t create(db::Store& store, const CampaignPlan& plan) {
  return store.create_campaign(plan.spec.name, plan.spec.source.dump(), plan.point_runs());
}

db::CampaignStatus run_local(db::Store& store, std::int64_t id, const CampaignPlan& plan,
                             const std::string& work_dir, std::size_t workers = 2,
                             const std::string& worker_binary = SS_BINARY) {
  LocalExecutor executor({worker_binary, work_dir, workers, 1, 2.0});
  SchedulerOptions options;
  options.max_attempts = plan.spec.limits.max_attempts;
  options.run_timeout_s = plan.spec.limits.run_timeout_s;
  options.store_check_s = 0.1;
  Scheduler scheduler(store, executor, options);
  return scheduler.run(id);
}

std::map<std::string, int> events_per_run(db::Store& store, std::int64_t id,
                                          const std::string& kind) {
  std::map<std::string, int> out;
  for (const auto& e : store.list_events(id, 0, 1000000))
    if (e.kind == kind && e.run_hash) ++out[*e.run_hash];
  return out;
}

// A missing file is an error of its own: parsing a stream that never opened reports
// "unexpected end of input", as if the file were empty.
json read_json_file(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot open " + path);
  return json::parse(f);
}

void write_file(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// The spreadsense binary as a child process, stdout captured, stderr to a file.
struct Cli {
  int code = -1;
  std::string out;
};

pid_t spawn(const std::vector<std::string>& args, int out_fd, const std::string& err_path) {
  std::vector<std::string> argv_s = {SS_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int err = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(out_fd, STDOUT_FILENO);
    ::dup2(err, STDERR_FILENO);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

Cli run_cli(const std::vector<std::string>& args, const std::string& err_path = "/dev/null") {
  int fds[2];
  EXPECT_EQ(::pipe(fds), 0);
  const pid_t pid = spawn(args, fds[1], err_path);
  ::close(fds[1]);
  Cli r;
  char buf[4096];
  ssize_t n;
  while ((n = ::read(fds[0], buf, sizeof buf)) > 0) r.out.append(buf, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return r;
}

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

json function_campaign(const std::string& name, const json& factors, const json& design) {
  return {{"name", name},
          {"base", {{"preset", "function"}}},
          {"factors", factors},
          {"design", design},
          {"limits", {{"max_runs", 5000}, {"run_timeout_s", 60}}}};
}

// pull_off pulled 100x slower than its preset takes about 2 s (1.6e7 steps of a two-particle
// system): long enough to kill, short enough for a unit test.
json pull_off_campaign(const std::string& name, const json& levels) {
  return {{"name", name},
          {"base", {{"preset", "pull_off"}, {"overrides", {{"pull_velocity_m_s", 1e-8}}}}},
          {"factors", {{{"param", "restitution"}, {"contact", "po/po"}, {"levels", levels}}}},
          {"design", {{"type", "oat"}}}};
}

}  // namespace

TEST(CampaignRun, IshigamiSobolIndicesMatchClosedForm) {
  TempDir dir;
  db::Store store(dir.path + "/c.db");
  // The experiment file's design at N = 128: each run costs a few SQLite commits (fsync'd), which
  // here dominate the worker's start-up; 640 runs keep the test near ten seconds.
  json spec =
      read_json_file(std::string(SS_SOURCE_DIR) + "/experiments/campaigns/ishigami-sobol.json");
  spec["design"]["n"] = 128;
  const auto plan = load_campaign(spec);
  ASSERT_EQ(plan.runs.size(), 128u * 5u);
  const auto id = create(store, plan);
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(run_local(store, id, plan, dir.path + "/c.db.work"), db::CampaignStatus::done);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::cerr << "[   info   ] " << plan.runs.size() << " ishigami runs through workers in " << secs
            << " s\n";
  const auto p = store.campaign_progress(id);
  EXPECT_EQ(p.done, p.total);
  for (const auto& link : store.campaign_runs(id)) EXPECT_EQ(link.attempts, 1);

  const json report = campaign_report(store, id);
  ASSERT_TRUE(report.contains("sobol")) << report.dump();
  EXPECT_FALSE(report.contains("oat"));
  const auto exact = sa::ishigami_indices();
  for (int i = 0; i < 3; ++i) {
    const json& f = report["sobol"]["y"]["x" + std::to_string(i + 1)];
    // Within 1.5 x the reported 95 % bootstrap half-width of the closed form, as in
    // test_sensitivity.cpp: six indices checked at once leave room for a 1-in-20 miss.
    EXPECT_NEAR(f["S1"].get<double>(), exact.S1[i], 1.5 * f["S1_conf"].get<double>())
        << "S1 x" << i + 1;
    EXPECT_NEAR(f["ST"].get<double>(), exact.ST[i], 1.5 * f["ST_conf"].get<double>())
        << "ST x" << i + 1;
    EXPECT_GT(f["S1_conf"].get<double>(), 0.0);
    EXPECT_LT(f["ST_conf"].get<double>(), 0.35);  // at N = 128 the CIs are about 0.1 to 0.3
  }
}

TEST(CampaignRun, MorrisOnLinearFunctionHasZeroSigma) {
  TempDir dir;
  db::Store store(dir.path + "/c.db");
  json spec = function_campaign("linear-morris",
                                {{{"param", "x1"}, {"bounds", {0, 1}}},
                                 {{"param", "x2"}, {"bounds", {0, 2}}},
                                 {{"param", "x3"}, {"bounds", {-1, 1}}}},
                                {{"type", "morris"}, {"r", 8}, {"levels", 4}, {"seed", 3}});
  spec["base"]["overrides"] = {
      {"name", "linear"}, {"coefficients", {1.0, -2.0, 3.0}}, {"a", nullptr}, {"b", nullptr}};
  spec["metrics"] = {"y"};
  const auto plan = load_campaign(spec);
  const auto id = create(store, plan);
  ASSERT_EQ(run_local(store, id, plan, dir.path + "/work"), db::CampaignStatus::done);
  const json m = campaign_report(store, id)["morris"]["y"];
  // EE_i = c_i (hi_i - lo_i) on every trajectory (the analyser's per-range convention).
  const std::map<std::string, double> ee = {{"x1", 1.0}, {"x2", -4.0}, {"x3", 6.0}};
  for (const auto& [name, e] : ee) {
    EXPECT_NEAR(m[name]["mu"].get<double>(), e, 1e-9) << name;
    EXPECT_NEAR(m[name]["mu_star"].get<double>(), std::fabs(e), 1e-9) << name;
    EXPECT_NEAR(m[name]["sigma"].get<double>(), 0.0, 1e-9) << name;
  }
}

TEST(CampaignRun, OatEffectsAndNoiseFlagThenDedupe) {
  TempDir dir;
  db::Store store(dir.path + "/c.db");
  // y = 5 x1 + 0 x2 + noise; replicates of the reference measure the noise.
  json spec = function_campaign(
      "linear-oat",
      {{{"param", "x1"}, {"levels", {-1, 1}}}, {{"param", "x2"}, {"levels", {-1, 1}}}},
      {{"type", "oat"}});
  // null removes the Ishigami constants a, b (JSON merge patch) that `linear` does not take.
  spec["base"]["overrides"] = {
      {"name", "linear"}, {"coefficients", {5.0, 0.0}}, {"x1", 0.0},    {"x2", 0.0},
      {"x3", nullptr},    {"noise_std", 0.0},           {"a", nullptr}, {"b", nullptr}};
  spec["replicates"] = {{"same_initial_state", 2}, {"new_generation", 3}};
  const auto plan = load_campaign(spec);
  ASSERT_EQ(plan.runs.size(), 5u + 1u + 3u);
  const auto id = create(store, plan);
  ASSERT_EQ(run_local(store, id, plan, dir.path + "/work"), db::CampaignStatus::done);
  const json oat = campaign_report(store, id)["oat"]["y"];
  // Without noise every replicate agrees: noise 0, the x1 effect is 5 * 2, x2 has none.
  EXPECT_NEAR(oat["x1"]["effect"].get<double>(), 10.0, 1e-12);
  EXPECT_EQ(oat["x1"]["levels"], json({-1.0, 0.0, 1.0}));
  EXPECT_EQ(oat["x1"]["n"], json({1, 5, 1}));  // the reference holds its 4 replicates too
  EXPECT_EQ(oat["x1"]["within_noise"], false);
  EXPECT_EQ(oat["x2"]["effect"].get<double>(), 0.0);
  EXPECT_EQ(oat["x2"]["within_noise"], true);
  EXPECT_EQ(oat["x2"]["noise_std"].get<double>(), 0.0);

  // A second campaign sharing all but one run computes only that one.
  json wider = spec;
  wider["name"] = "linear-oat-wider";
  wider["factors"][0]["levels"] = {-1, 1, 2};
  const auto plan2 = load_campaign(wider);
  std::set<std::string> old_hashes;
  for (const auto& r : plan.runs) old_hashes.insert(r.hash);
  std::size_t new_runs = 0;
  for (const auto& r : plan2.runs) new_runs += old_hashes.count(r.hash) ? 0 : 1;
  ASSERT_EQ(new_runs, 1u);
  const auto id2 = create(store, plan2);
  ASSERT_EQ(run_local(store, id2, plan2, dir.path + "/work"), db::CampaignStatus::done);
  const auto started = events_per_run(store, id2, "run_started");
  ASSERT_EQ(started.size(), 1u);
  EXPECT_EQ(old_hashes.count(started.begin()->first), 0u);
  for (const auto& link : store.campaign_runs(id2)) EXPECT_EQ(link.attempts, 1) << link.run_hash;
  EXPECT_NEAR(campaign_report(store, id2)["oat"]["y"]["x1"]["effect"].get<double>(), 15.0, 1e-12);
}

TEST(CampaignRun, NoisyReplicatesGiveANoiseEstimate) {
  TempDir dir;
  db::Store store(dir.path + "/c.db");
  json spec =
      function_campaign("noisy-oat", {{{"param", "x1"}, {"levels", {-1, 1}}}}, {{"type", "oat"}});
  spec["base"]["overrides"] = {{"name", "linear"}, {"coefficients", {5.0}}, {"x1", 0.0},
                               {"x2", nullptr},    {"x3", nullptr},         {"noise_std", 0.5},
                               {"a", nullptr},     {"b", nullptr}};
  spec["replicates"] = {{"new_generation", 5}};
  const auto plan = load_campaign(spec);
  const auto id = create(store, plan);
  ASSERT_EQ(run_local(store, id, plan, dir.path + "/work"), db::CampaignStatus::done);
  const json x1 = campaign_report(store, id)["oat"]["y"]["x1"];
  // Six draws of N(0, 0.5): their std is 0.5 within a factor 2 with probability > 99 %.
  EXPECT_GT(x1["noise_std"].get<double>(), 0.25);
  EXPECT_LT(x1["noise_std"].get<double>(), 1.0);
  EXPECT_EQ(x1["within_noise"], false);  // an effect of about 10 is far above the noise
}

TEST(CampaignRun, KilledWorkerIsRetriedAndTheCampaignCompletes) {
  TempDir dir;
  const std::string db_path = dir.path + "/c.db";
  db::Store store(db_path);
  const auto plan = load_campaign(pull_off_campaign("kill-worker", {0.6}));
  ASSERT_EQ(plan.runs.size(), 1u);
  const auto id = create(store, plan);
  const std::string hash = plan.runs[0].hash;
  db::CampaignStatus status = db::CampaignStatus::queued;
  std::thread orchestrator([&] {
    db::Store own(db_path);  // one connection per thread
    status = run_local(own, id, plan, dir.path + "/work");
  });
  // Wait for the worker to be recorded, let it get going, then kill it.
  std::optional<std::int64_t> pid;
  for (int i = 0; i < 500 && !pid; ++i) {
    std::this_thread::sleep_for(10ms);
    const auto r = store.get_run(hash);
    if (r && r->run.status == db::RunState::running && r->run.worker_pid &&
        *r->run.worker_pid != ::getpid())
      pid = r->run.worker_pid;
  }
  ASSERT_TRUE(pid);
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(::kill(static_cast<pid_t>(*pid), SIGKILL), 0);
  orchestrator.join();
  EXPECT_EQ(status, db::CampaignStatus::done);
  const auto run = store.get_run(hash);
  EXPECT_EQ(run->run.status, db::RunState::done);
  EXPECT_EQ(run->run.attempts, 2);
  EXPECT_FALSE(run->metrics.empty());
  bool retry_logged = false;
  for (const auto& e : store.list_events(id))
    retry_logged |= e.kind == "run_retry" && e.message.find("signal 9") != std::string::npos;
  EXPECT_TRUE(retry_logged);
}

TEST(CampaignRun, TimeoutsAreRetriedThenTheRunFails) {
  TempDir dir;
  db::Store store(dir.path + "/c.db");
  json spec = pull_off_campaign("timeout", {0.6});
  spec["limits"] = {{"run_timeout_s", 0.3}, {"max_attempts", 2}};
  const auto plan = load_campaign(spec);
  const auto id = create(store, plan);
  EXPECT_EQ(run_local(store, id, plan, dir.path + "/work"), db::CampaignStatus::failed);
  const auto run = store.get_run(plan.runs[0].hash);
  EXPECT_EQ(run->run.status, db::RunState::failed);
  EXPECT_EQ(run->run.attempts, 2);
  EXPECT_NE(run->run.reason.find("timed out"), std::string::npos) << run->run.reason;
  EXPECT_EQ(campaign_state(store, id).to_json()["status"], "failed");
}

TEST(CampaignRun, CancellingACampaignStopsItsWorkers) {
  TempDir dir;
  const std::string db_path = dir.path + "/c.db";
  db::Store store(db_path);
  const auto plan = load_campaign(pull_off_campaign("cancel", {0.2, 0.4, 0.8, 1.0}));
  const auto id = create(store, plan);
  db::CampaignStatus status = db::CampaignStatus::queued;
  std::thread orchestrator([&] {
    db::Store own(db_path);
    status = run_local(own, id, plan, dir.path + "/work");
  });
  for (int i = 0; i < 500 && store.campaign_progress(id).running < 2; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(store.cancel_campaign(id), 3);  // 5 runs: 2 running, 3 queued
  orchestrator.join();
  EXPECT_EQ(status, db::CampaignStatus::cancelled);
  const auto p = store.campaign_progress(id);
  EXPECT_EQ(p.cancelled, p.total);
  // The two launched workers were stopped by SIGTERM, not left to finish. The protocol: a
  // worker writes result.json by rename, so there is none or a whole one. A worker stopped
  // once its SIGTERM handler is in place writes a "cancelled" result; one stopped while still
  // starting up (the cancel can come right after the launch) ends by the signal and writes
  // none. The scheduler's reason for the run says which; the file is the worker's own account.
  int stopped = 0;
  for (const auto& link : store.campaign_runs(id)) {
    if (link.attempts == 0) continue;
    ++stopped;
    const std::string out = dir.path + "/work/" + link.run_hash + "/attempt-1";
    const std::string reason = store.get_run(link.run_hash)->run.reason;
    std::cerr << "[   info   ] " << link.run_hash.substr(0, 12) << ": " << reason << "\n";
    EXPECT_TRUE(reason.starts_with("cancelled with its campaign; the worker ")) << reason;
    for (const auto& entry : std::filesystem::directory_iterator(out))
      EXPECT_FALSE(entry.path().filename().string().starts_with("result.json.tmp"))
          << "a result half written: " << entry.path();
    if (std::filesystem::exists(out + "/result.json")) {
      const json r = json::parse(slurp(out + "/result.json"));  // whole, or this throws
      EXPECT_EQ(r["status"], "cancelled") << link.run_hash;
      EXPECT_TRUE(reason.ends_with(" with a cancelled result")) << reason;
      EXPECT_NE(reason.find("exited with code 4"), std::string::npos) << reason;
    } else {
      EXPECT_TRUE(reason.ends_with(" before it wrote a result")) << reason;
      EXPECT_NE(reason.find("ended by signal"), std::string::npos) << reason;
    }
  }
  EXPECT_EQ(stopped, 2);
}

// The other side of the protocol, made certain: a worker that never gets to install its SIGTERM
// handler (a real one still starting up) ends by the signal, leaves no result.json, and the
// scheduler's reason says so.
TEST(CampaignRun, AWorkerStoppedBeforeItCanAnswerLeavesNoResultAndTheReasonSaysSo) {
  TempDir dir;
  const std::string db_path = dir.path + "/c.db", silent = dir.path + "/silent-worker";
  write_file(silent, "#!/bin/sh\nexec sleep 60\n");  // default SIGTERM action, no result
  ASSERT_EQ(::chmod(silent.c_str(), 0755), 0);
  db::Store store(db_path);
  const auto plan = load_campaign(pull_off_campaign("silent", {0.5}));
  ASSERT_EQ(plan.runs.size(), 2u);
  const auto id = create(store, plan);
  std::thread orchestrator([&] {
    db::Store own(db_path);
    run_local(own, id, plan, dir.path + "/work", 2, silent);
  });
  for (int i = 0; i < 500 && store.campaign_progress(id).running < 2; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(store.cancel_campaign(id), 0);  // both running, none queued
  orchestrator.join();
  for (const auto& run : plan.runs) {
    const std::string reason = store.get_run(run.hash)->run.reason;
    EXPECT_EQ(reason, "cancelled with its campaign; the worker ended by signal " +
                          std::to_string(SIGTERM) + " (" + ::strsignal(SIGTERM) +
                          ") before it wrote a result");
    EXPECT_FALSE(
        std::filesystem::exists(dir.path + "/work/" + run.hash + "/attempt-1/result.json"));
  }
}

TEST(CampaignRun, CancellingOneRunStopsOnlyItsWorker) {
  TempDir dir;
  const std::string db_path = dir.path + "/c.db";
  db::Store store(db_path);
  const auto plan = load_campaign(pull_off_campaign("cancel-one", {0.6}));
  const auto id = create(store, plan);
  const std::string hash = plan.runs[0].hash;
  db::CampaignStatus status = db::CampaignStatus::queued;
  std::thread orchestrator([&] {
    db::Store own(db_path);
    status = run_local(own, id, plan, dir.path + "/work");
  });
  for (int i = 0; i < 500 && store.campaign_progress(id).running < 1; ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_TRUE(store.cancel_run(hash, "not needed"));
  orchestrator.join();
  EXPECT_EQ(status, db::CampaignStatus::done);  // every run ended; none failed
  EXPECT_EQ(store.get_run(hash)->run.status, db::RunState::cancelled);
  EXPECT_FALSE(store.cancel_run(hash, "again")) << "an ended run cannot be cancelled";
}

TEST(CampaignCli, KilledOrchestratorResumesWithEveryRunComputedOnce) {
  TempDir dir;
  const std::string db_path = dir.path + "/c.db", spec_path = dir.path + "/ishigami.json";
  json spec = function_campaign("resume",
                                {{{"param", "x1"}, {"bounds", {-3, 3}}},
                                 {{"param", "x2"}, {"bounds", {-3, 3}}},
                                 {{"param", "x3"}, {"bounds", {-3, 3}}}},
                                {{"type", "sobol"}, {"n", 64}, {"seed", 5}});
  write_file(spec_path, spec.dump());
  const int devnull = ::open("/dev/null", O_WRONLY);
  const pid_t first = spawn({"campaign", "run", spec_path, "--db", db_path, "--workers", "2"},
                            devnull, dir.path + "/first.err");
  // Kill it once a good part, but not all, of the 320 runs are done.
  std::set<std::string> done_before;
  {
    std::optional<db::Store> store;
    for (int i = 0; i < 3000; ++i) {
      std::this_thread::sleep_for(5ms);
      if (!store && std::filesystem::exists(db_path)) store.emplace(db_path);
      if (!store || store->list_campaigns().empty()) continue;
      if (store->campaign_progress(1).done >= 80) break;
    }
    ASSERT_EQ(::kill(first, SIGKILL), 0);
    ::waitpid(first, nullptr, 0);
    ASSERT_TRUE(store) << "no database after 15 s: " << slurp(dir.path + "/first.err");
    ASSERT_FALSE(store->list_campaigns().empty())
        << "no campaign after 15 s: " << slurp(dir.path + "/first.err");
    const auto p = store->campaign_progress(1);
    ASSERT_LT(p.done, p.total) << "the campaign ended before the kill; kill earlier";
    for (const auto& link : store->campaign_runs(1))
      if (link.status == db::RunState::done) done_before.insert(link.run_hash);
  }
  const Cli second =
      run_cli({"campaign", "run", spec_path, "--db", db_path, "--json"}, dir.path + "/second.err");
  ASSERT_EQ(second.code, 0) << slurp(dir.path + "/second.err");
  const json state = json::parse(second.out);
  EXPECT_EQ(state["id"], 1) << "the same campaign was resumed";
  EXPECT_EQ(state["status"], "done");
  EXPECT_EQ(state["done"], 320);
  EXPECT_EQ(state["total"], 320);

  db::Store store(db_path);
  EXPECT_EQ(store.list_campaigns().size(), 1u);
  EXPECT_EQ(store.integrity_check(), "ok");
  int relaunched = 0;
  for (const auto& link : store.campaign_runs(1)) {
    EXPECT_EQ(link.status, db::RunState::done);
    if (done_before.count(link.run_hash)) {
      EXPECT_EQ(link.attempts, 1) << "a finished run ran again";
    }
    EXPECT_LE(link.attempts, 2);
    relaunched += link.attempts - 1;
  }
  // Only the runs in flight when the orchestrator died (at most one per worker) ran again.
  EXPECT_LE(relaunched, 2);
  for (const auto& [hash, n] : events_per_run(store, 1, "run_started")) EXPECT_LE(n, 2) << hash;
  // The status and report commands read the same store.
  const Cli status = run_cli({"campaign", "status", "--db", db_path, "1", "--json"});
  ASSERT_EQ(status.code, 0);
  const json sj = json::parse(status.out);
  for (const char* key : {"id", "status", "total", "done", "failed", "running", "queued"})
    EXPECT_TRUE(sj.contains(key)) << key;
  const Cli report = run_cli({"campaign", "report", "--db", db_path, "1", "--json"});
  ASSERT_EQ(report.code, 0);
  const json rj = json::parse(report.out);
  EXPECT_TRUE(rj["sobol"]["y"].contains("x3"));
  const Cli table = run_cli({"campaign", "report", "--db", db_path, "1"});
  EXPECT_NE(table.out.find("sobol: y"), std::string::npos) << table.out;
  ::close(devnull);
}

TEST(CampaignCli, InvalidCampaignFileIsRefusedAndNothingStored) {
  TempDir dir;
  const std::string db_path = dir.path + "/c.db", bad = dir.path + "/bad.json";
  json spec = pull_off_campaign("bad", {0.3, 1.5});
  write_file(bad, spec.dump());
  const Cli r = run_cli({"campaign", "run", bad, "--db", db_path}, dir.path + "/err");
  EXPECT_EQ(r.code, 2);
  const std::string err = slurp(dir.path + "/err");
  EXPECT_NE(err.find("factors[0].levels[1]"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(db_path)) << "a refused file must not create the database";

  write_file(bad, "{\"name\": ");
  EXPECT_EQ(run_cli({"campaign", "run", bad, "--db", db_path}).code, 2);
  // With a database present, still nothing stored.
  { db::Store store(db_path); }
  write_file(bad, spec.dump());
  EXPECT_EQ(run_cli({"campaign", "run", bad, "--db", db_path}).code, 2);
  db::Store store(db_path);
  EXPECT_TRUE(store.list_campaigns().empty());
  EXPECT_EQ(run_cli({"campaign", "status", "--db", db_path, "--json"}).out, "[]\n");
  EXPECT_EQ(run_cli({"campaign", "report", "--db", db_path, "7"}).code, 2);
  EXPECT_EQ(run_cli({"campaign", "frobnicate", "--db", db_path}).code, 2);
}

TEST(CampaignStore, WorkerPidRunTimesAndRunCancel) {
  TempDir dir;
  db::Store store(dir.path + "/c.db");
  const auto plan = load_campaign(
      function_campaign("store", {{{"param", "x1"}, {"levels", {1, 2}}}}, {{"type", "oat"}}));
  const auto id = create(store, plan);
  EXPECT_EQ(store.campaign_run_times(id).runs, 0);
  const auto run = store.claim_next_run(id, 1);
  ASSERT_TRUE(run);
  EXPECT_TRUE(store.set_run_worker(run->hash, 4242, id));
  EXPECT_EQ(store.get_run(run->hash)->run.worker_pid, 4242);
  const auto events = store.list_events(id);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].kind, "run_started");
  EXPECT_EQ(events[0].message, "attempt 1, worker 4242");
  db::RunResult result;
  result.wall_time_s = 2.0;
  store.record_result(run->hash, result);
  EXPECT_FALSE(store.set_run_worker(run->hash, 1)) << "only a running run takes a worker";
  const auto second = store.claim_next_run(id, 1);
  result.wall_time_s = 4.0;
  store.record_result(second->hash, result);
  EXPECT_EQ(store.campaign_run_times(id).runs, 2);
  EXPECT_DOUBLE_EQ(store.campaign_run_times(id).mean_wall_time_s, 3.0);
  const auto third = store.claim_next_run(id, 1);
  EXPECT_TRUE(store.cancel_run(third->hash, "by hand"));
  EXPECT_EQ(store.get_run(third->hash)->run.status, db::RunState::cancelled);
  EXPECT_TRUE(store.campaign_progress(id).finished());
}

// Waits up to 3 s for a submitted worker to be past execv (its command line is the worker's);
// false if it never was.
bool wait_until_exec(const JobHandle& h) {
  for (int i = 0; i < 300; ++i) {
    std::this_thread::sleep_for(10ms);
    if (slurp("/proc/" + std::to_string(h.id) + "/cmdline").find("worker") != std::string::npos)
      return true;
  }
  return false;
}

// Cancels a worker and waits up to 10 s for the executor to report it finished.
std::vector<FinishedJob> cancel_and_wait(LocalExecutor& executor, const JobHandle& h) {
  executor.cancel(h);
  std::vector<FinishedJob> done;
  for (int i = 0; i < 500 && done.empty(); ++i) done = executor.poll(0.02);
  return done;
}

TEST(LocalExecutorFds, WorkersInheritOnlyTheirStandardStreams) {
  // A descriptor the parent leaves inheritable (as a listening socket or the store might be)
  // must not reach the worker: only stdin, stdout (the progress pipe) and stderr are open there.
  TempDir dir;
  const int leaky = ::open((dir.path + "/leak").c_str(), O_WRONLY | O_CREAT, 0644);
  ASSERT_GE(leaky, 3);
  const auto plan = load_campaign(pull_off_campaign("fds", {0.6}));
  LocalExecutor executor({SS_BINARY, dir.path + "/work", 1, 1, 2.0});
  const JobHandle h = executor.submit({plan.runs[0].hash, plan.runs[0].scene.dump(), 1, 60, {}});
  const std::string fd_dir = "/proc/" + std::to_string(h.id) + "/fd";
  // Once the worker has exec'd (its command line is spreadsense's), list its descriptors.
  std::set<int> fds;
  if (wait_until_exec(h)) {
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(fd_dir, ec))
      fds.insert(std::stoi(e.path().filename().string()));
  }
  cancel_and_wait(executor, h);
  ::close(leaky);
  ASSERT_FALSE(fds.empty()) << "the worker was not seen running";
  EXPECT_EQ(fds.count(leaky), 0u) << "the worker inherited the parent's descriptor " << leaky;
  EXPECT_TRUE(fds.count(1) && fds.count(2));
}

TEST(LocalExecutorNice, WorkersRunNicerThanTheOrchestrator) {
  TempDir dir;
  const auto plan = load_campaign(pull_off_campaign("nice", {0.6}));
  for (const int by : {0, 10}) {
    LocalExecutorOptions o{SS_BINARY, dir.path + "/work" + std::to_string(by), 1, 1, 2.0};
    o.nice = by;
    LocalExecutor executor(o);
    const JobHandle h = executor.submit({plan.runs[0].hash, plan.runs[0].scene.dump(), 1, 60, {}});
    // /proc/PID/stat: field 19 is the nice value (after the command in parentheses).
    long nice = -100;
    if (wait_until_exec(h)) {
      const std::string stat = slurp("/proc/" + std::to_string(h.id) + "/stat");
      std::istringstream rest(stat.substr(stat.rfind(')') + 2));
      std::string field;
      for (int f = 3; f <= 19 && rest >> field; ++f)
        if (f == 19) nice = std::stol(field);
    }
    cancel_and_wait(executor, h);
    const int own = ::getpriority(PRIO_PROCESS, 0);  // this test's own nice value
    ASSERT_NE(nice, -100) << "the worker was not seen running";
    EXPECT_EQ(nice, std::min(19, own + by)) << "nice " << by;
  }
  LocalExecutorOptions bad{SS_BINARY, dir.path + "/bad", 1, 1, 2.0};
  bad.nice = 20;
  EXPECT_THROW(LocalExecutor{bad}, std::runtime_error);
}

// A hex mask line of /proc/PID/status ("SigBlk:", "SigIgn:"), or ~0 when it is missing.
unsigned long long status_mask(const std::string& status, const std::string& field) {
  const auto at = status.find(field);
  if (at == std::string::npos) return ~0ULL;
  return std::stoull(status.substr(at + field.size()), nullptr, 16);
}

TEST(LocalExecutorSpawn, WorkerStartsWithDefaultSignalsAndTheCallerKeepsItsMask) {
  // The worker is started by vfork: it must not inherit what the submitting thread blocks or
  // ignores (a worker deaf to SIGTERM could not be cancelled), and the submitting thread's own
  // mask must be what it was, although it is changed across the vfork.
  TempDir dir;
  const auto plan = load_campaign(pull_off_campaign("spawn", {0.6}));
  LocalExecutorOptions o{SS_BINARY, dir.path + "/work", 1, 1, 2.0};
  LocalExecutor executor(o);
  sigset_t blocked, before, after;
  sigemptyset(&blocked);
  sigaddset(&blocked, SIGTERM);
  sigaddset(&blocked, SIGUSR1);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &blocked, &before), 0);
  struct sigaction ignore {}, old_int {};
  ignore.sa_handler = SIG_IGN;
  sigemptyset(&ignore.sa_mask);
  ASSERT_EQ(sigaction(SIGINT, &ignore, &old_int), 0);

  const JobHandle h = executor.submit({plan.runs[0].hash, plan.runs[0].scene.dump(), 1, 60, {}});
  ASSERT_EQ(pthread_sigmask(SIG_SETMASK, nullptr, &after), 0);
  const bool term_still_blocked = sigismember(&after, SIGTERM) == 1;
  const bool usr1_still_blocked = sigismember(&after, SIGUSR1) == 1;
  const bool hup_not_added = sigismember(&after, SIGHUP) == sigismember(&before, SIGHUP);
  sigaction(SIGINT, &old_int, nullptr);
  pthread_sigmask(SIG_SETMASK, &before, nullptr);

  const std::string status =
      wait_until_exec(h) ? slurp("/proc/" + std::to_string(h.id) + "/status") : std::string();
  // Cancellation works: SIGTERM reaches the worker, which reports the run cancelled.
  const std::vector<FinishedJob> done = cancel_and_wait(executor, h);
  ASSERT_FALSE(status.empty()) << "the worker was not seen running";
  EXPECT_EQ(status_mask(status, "SigBlk:"), 0ULL) << status;
  EXPECT_EQ(status_mask(status, "SigIgn:") & (1ULL << (SIGINT - 1)), 0ULL) << status;
  EXPECT_TRUE(term_still_blocked);
  EXPECT_TRUE(usr1_still_blocked);
  EXPECT_TRUE(hup_not_added);
  ASSERT_EQ(done.size(), 1u);
  // Exited (its handler caught SIGTERM) or killed by SIGTERM itself, never by the SIGKILL
  // that follows the 2 s grace when SIGTERM is blocked or ignored.
  EXPECT_FALSE(done[0].end == FinishedJob::End::signalled && done[0].signal == SIGKILL)
      << "the worker needed SIGKILL: it did not take SIGTERM";
  EXPECT_TRUE(done[0].cancelled);
}
