// Tests of the database layer: schema versioning, atomic campaign creation, run dedupe,
// concurrent claims (threads and processes), results, retries, cancellation, crash safety.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <latch>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "db/schema.hpp"
#include "db/sqlite.hpp"
#include "db/store.hpp"
#include "tests/temp_dir.hpp"

namespace {

using namespace ss::db;

std::string hash_of(int i) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016x", 0xabc00000u + static_cast<unsigned>(i));
  return buf;
}

// A design point whose scene and seed follow from the hash, so equal hashes mean equal runs.
PointRun point(std::int64_t index, const std::string& hash, std::int64_t replicate = 0) {
  PointRun p;
  p.point_index = index;
  p.replicate_kind = "none";
  p.replicate_index = replicate;
  p.factors_json = nlohmann::json{{"restitution", 0.1 * static_cast<double>(index)}}.dump();
  p.run_hash = hash;
  p.scene_json = nlohmann::json{{"preset", "blade"}, {"id", hash}}.dump();
  p.seed = 42;
  return p;
}

std::vector<PointRun> points_for(std::initializer_list<int> hashes) {
  std::vector<PointRun> out;
  for (int h : hashes) out.push_back(point(static_cast<std::int64_t>(out.size()), hash_of(h)));
  return out;
}

// Raw read-only look at the file, independent of Store.
std::int64_t scalar(const std::string& path, const char* sql) {
  Connection c(path);
  auto s = c.prepare(sql);
  if (!s.step()) throw std::runtime_error(std::string("no row: ") + sql);
  return s.int64_at(0);
}

RunState status_of(Store& store, const std::string& hash) {
  auto r = store.get_run(hash);
  if (!r) throw std::runtime_error("no run " + hash);
  return r->run.status;
}

class StoreTest : public ::testing::Test {
 protected:
  ss::testing::TempDir dir_{"ss-db-test"};
  std::string path_ = dir_.file("spreadsense.db");
};

// ------------------------------------------------------------------ schema

TEST_F(StoreTest, NewFileGetsCurrentSchemaVersionWalAndForeignKeys) {
  Store store(path_);
  ASSERT_GE(Store::schema_version(), 1);
  {
    Connection raw(path_);
    EXPECT_EQ(read_user_version(raw), Store::schema_version());
    std::set<std::string> tables;
    auto s = raw.prepare("SELECT name FROM sqlite_master WHERE type = 'table'");
    while (s.step()) tables.insert(s.text_at(0));
    for (const char* t : {"campaigns", "runs", "campaign_runs", "metrics", "series", "events"}) {
      EXPECT_TRUE(tables.count(t)) << t;
    }
    // WAL is a property of the file, so a fresh connection sees it without asking for it.
    auto mode = raw.prepare("PRAGMA journal_mode");
    ASSERT_TRUE(mode.step());
    EXPECT_EQ(mode.text_at(0), "wal");
  }
  // Foreign keys are enforced: an event cannot name a campaign that does not exist.
  try {
    store.add_event("note", "orphan", 999);
    FAIL() << "expected a foreign key violation";
  } catch (const DbError& e) {
    EXPECT_TRUE(e.is_constraint()) << e.what();
  }
}

TEST_F(StoreTest, ReopeningKeepsDataAndAppliesNoMigration) {
  std::int64_t id = 0;
  {
    Connection fresh(dir_.file("fresh.db"));
    EXPECT_EQ(migrate(fresh, schema_migrations()), Store::schema_version());
  }
  {
    Store store(path_);
    id = store.create_campaign("first", "{}", points_for({1, 2}));
  }
  {
    Connection raw(path_);
    EXPECT_EQ(migrate(raw, schema_migrations()), 0);  // nothing left to apply
    EXPECT_EQ(read_user_version(raw), Store::schema_version());
  }
  Store again(path_);
  auto c = again.get_campaign(id);
  ASSERT_TRUE(c);
  EXPECT_EQ(c->name, "first");
  EXPECT_EQ(again.campaign_progress(id).total, 2);
}

// A new file is in rollback mode until the first Store switches it to WAL, and the switch
// needs an exclusive lock. While another connection holds a write lock on the file (as a second
// process opening the same new file does, for a moment), SQLite refuses the switch at once,
// without its busy handler; the Store waits the lock out within its busy timeout, and past the
// timeout fails with a busy error.
TEST_F(StoreTest, OpeningANewFileWaitsOutAnotherConnectionsWriteLock) {
  using namespace std::chrono;
  {
    Connection holder(path_);
    holder.exec("BEGIN IMMEDIATE");
    std::thread release([&] {
      std::this_thread::sleep_for(300ms);
      holder.exec("COMMIT");
    });
    const auto t0 = steady_clock::now();
    try {
      Store store(path_);
      EXPECT_GE(steady_clock::now() - t0, 250ms) << "the Store did not wait for the lock";
      EXPECT_EQ(read_user_version(holder), Store::schema_version());
    } catch (const DbError& e) {
      ADD_FAILURE() << e.what();
    }
    release.join();
    auto mode = holder.prepare("PRAGMA journal_mode");
    ASSERT_TRUE(mode.step());
    EXPECT_EQ(mode.text_at(0), "wal");
  }
  const std::string other = dir_.file("held.db");
  Connection holder(other);
  holder.exec("BEGIN IMMEDIATE");
  StoreOptions options;
  options.busy_timeout_ms = 300;
  const auto t0 = steady_clock::now();
  try {
    Store store(other, options);
    ADD_FAILURE() << "opened a file whose lock was never released";
  } catch (const DbError& e) {
    EXPECT_TRUE(e.is_busy()) << e.what();
    EXPECT_NE(std::string(e.what()).find("database is locked"), std::string::npos) << e.what();
    EXPECT_GE(steady_clock::now() - t0, 200ms) << "gave up before the busy timeout";
  }
  holder.exec("ROLLBACK");
}

TEST(Migrate, FailedStepRollsBackToThePreviousVersion) {
  ss::testing::TempDir dir{"ss-db-test"};
  const std::string path = dir.file("m.db");
  const Migration broken[] = {
      {1, "CREATE TABLE a (x); INSERT INTO a VALUES (1);"},
      {2, "CREATE TABLE b (y); INSERT INTO b VALUES (2); INSERT INTO no_such_table VALUES (3);"},
  };
  {
    Connection c(path);
    try {
      migrate(c, broken);
      FAIL() << "expected the second step to fail";
    } catch (const DbError& e) {
      EXPECT_NE(std::string(e.what()).find("version 2"), std::string::npos) << e.what();
    }
    EXPECT_EQ(read_user_version(c), 1);
  }
  EXPECT_EQ(scalar(path, "SELECT count(*) FROM sqlite_master WHERE name = 'b'"), 0);
  EXPECT_EQ(scalar(path, "SELECT count(*) FROM a"), 1);

  const Migration fixed[] = {
      {1, "CREATE TABLE a (x); INSERT INTO a VALUES (1);"},
      {2, "CREATE TABLE b (y); INSERT INTO b VALUES (2);"},
  };
  Connection c(path);
  EXPECT_EQ(migrate(c, fixed), 1);  // only step 2: step 1 is not re-run
  EXPECT_EQ(read_user_version(c), 2);
  EXPECT_EQ(scalar(path, "SELECT count(*) FROM a"), 1);

  const Migration gap[] = {{1, "SELECT 1"}, {3, "SELECT 1"}};
  EXPECT_THROW(migrate(c, gap), DbError);
}

TEST_F(StoreTest, NewerSchemaVersionIsRefused) {
  { Store store(path_); }
  const int newer = Store::schema_version() + 1;
  {
    Connection raw(path_);
    raw.exec(("PRAGMA user_version = " + std::to_string(newer)).c_str());
  }
  try {
    Store store(path_);
    FAIL() << "a newer database was opened";
  } catch (const DbError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("newer"), std::string::npos) << what;
    EXPECT_NE(what.find(std::to_string(newer)), std::string::npos) << what;
  }
  Connection raw(path_);
  EXPECT_EQ(read_user_version(raw), newer);  // left untouched
}

// ------------------------------------------------------------------ campaigns

TEST_F(StoreTest, CreateCampaignIsAllOrNothing) {
  Store store(path_);
  const auto first = store.create_campaign("kept", "{}", points_for({1}));
  ASSERT_EQ(store.cancel_campaign(first), 1);  // run 1 is now cancelled
  const auto links_before = scalar(path_, "SELECT count(*) FROM campaign_runs");

  auto duplicate_key = points_for({10, 11, 1, 12});
  duplicate_key[3].point_index = duplicate_key[1].point_index;  // same (point, replicate)
  try {
    store.create_campaign("broken", "{}", duplicate_key);
    FAIL() << "duplicate point key accepted";
  } catch (const DbError& e) {
    EXPECT_TRUE(e.is_constraint()) << e.what();
    EXPECT_NE(std::string(e.what()).find("point 3"), std::string::npos) << e.what();
  }

  auto bad_json = points_for({10, 11, 1, 12});
  bad_json.back().factors_json = "{\"restitution\": ";
  EXPECT_THROW(store.create_campaign("broken", "{}", bad_json), DbError);

  auto bad_hash = points_for({10, 11});
  bad_hash[1].run_hash = "ABC123";  // not lowercase hex
  EXPECT_THROW(store.create_campaign("broken", "{}", bad_hash), DbError);
  EXPECT_THROW(store.create_campaign("broken", "{not json", points_for({10})), DbError);

  // Nothing of the failed calls is left: no campaign, no new run, no link, and the cancelled
  // run 1 that the failed campaigns would have queued again is still cancelled.
  ASSERT_EQ(store.list_campaigns().size(), 1u);
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM runs"), 1);
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM campaign_runs"), links_before);
  EXPECT_EQ(status_of(store, hash_of(1)), RunState::cancelled);
}

TEST_F(StoreTest, CampaignsSharingAHashShareOneRun) {
  Store store(path_);
  const auto a = store.create_campaign("a", "{}", points_for({1, 2, 3}));
  const auto b = store.create_campaign("b", "{}", points_for({2, 3, 4}));
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM runs"), 4);
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM campaign_runs"), 6);

  for (int expected : {1, 2}) {
    auto run = store.claim_next_run(a, 100);
    ASSERT_TRUE(run);
    EXPECT_EQ(run->hash, hash_of(expected));  // first queued point first
    store.record_result(run->hash, RunResult{RunState::done, {{"H_mean_um", 40.0}}, {}, 1.0, ""});
  }
  CampaignProgress pa = store.campaign_progress(a);
  CampaignProgress pb = store.campaign_progress(b);
  EXPECT_EQ(pa.total, 3);
  EXPECT_EQ(pa.done, 2);
  EXPECT_EQ(pa.queued, 1);
  EXPECT_EQ(pb.total, 3);
  EXPECT_EQ(pb.done, 1);  // run 2, computed for a
  EXPECT_EQ(pb.queued, 2);

  auto from_b = store.claim_next_run(b, 200);
  ASSERT_TRUE(from_b);
  EXPECT_EQ(from_b->hash, hash_of(3));  // run 2 is done, so b goes on with run 3
  EXPECT_EQ(store.campaign_progress(a).running, 1);

  // A later campaign over already computed runs needs nothing computed.
  const auto c = store.create_campaign("c", "{}", points_for({1, 2}));
  EXPECT_EQ(store.campaign_progress(c).done, 2);
  EXPECT_FALSE(store.claim_next_run(c, 300));
  EXPECT_EQ(store.get_run(hash_of(1))->run.attempts, 1);

  // A known hash with another scene is refused rather than silently reused.
  auto clash = points_for({1});
  clash[0].scene_json = R"({"preset": "other"})";
  EXPECT_THROW(store.create_campaign("clash", "{}", clash), DbError);
  // Same scene, other formatting: the same run.
  auto reformatted = points_for({1});
  reformatted[0].scene_json = nlohmann::json::parse(reformatted[0].scene_json).dump(2);
  EXPECT_NO_THROW(store.create_campaign("reformatted", "{}", reformatted));
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM runs"), 4);
}

TEST_F(StoreTest, ListGetAndStatusOfCampaigns) {
  Store store(path_);
  const auto a = store.create_campaign("a", R"({"design": "oat"})", points_for({1}));
  const auto b = store.create_campaign("b", R"({"design": "lhs"})", points_for({2}));
  auto all = store.list_campaigns();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].id, b);  // newest first
  EXPECT_EQ(all[1].spec_json, R"({"design": "oat"})");
  EXPECT_EQ(all[1].status, CampaignStatus::queued);

  store.set_campaign_status(a, CampaignStatus::running);
  auto got = store.get_campaign(a);
  ASSERT_TRUE(got);
  EXPECT_EQ(got->status, CampaignStatus::running);
  EXPECT_GE(got->updated_at, got->created_at);
  EXPECT_FALSE(store.get_campaign(12345));
  EXPECT_THROW(store.set_campaign_status(12345, CampaignStatus::done), DbError);
  EXPECT_THROW(store.campaign_progress(12345), DbError);
  EXPECT_THROW(store.claim_next_run(12345, 1), DbError);

  auto links = store.campaign_runs(a);
  ASSERT_EQ(links.size(), 1u);
  EXPECT_EQ(links[0].run_hash, hash_of(1));
  EXPECT_EQ(links[0].status, RunState::queued);
}

// ------------------------------------------------------------------ claims

TEST_F(StoreTest, ConcurrentClaimsFromThreadsNeverShareARun) {
  constexpr int kRuns = 200;
  constexpr int kThreads = 4;
  std::int64_t id = 0;
  {
    Store store(path_);
    std::vector<PointRun> points;
    for (int i = 0; i < kRuns; ++i) points.push_back(point(i, hash_of(i)));
    id = store.create_campaign("race", "{}", points);
  }
  std::vector<std::vector<std::string>> claimed(kThreads);
  std::latch start(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      Store mine(path_);  // one connection per thread, as separate processes would have
      start.arrive_and_wait();
      while (auto run = mine.claim_next_run(id, 1000 + t)) claimed[t].push_back(run->hash);
    });
  }
  for (auto& th : threads) th.join();

  std::set<std::string> unique;
  size_t total = 0;
  for (const auto& list : claimed) {
    total += list.size();
    unique.insert(list.begin(), list.end());
  }
  EXPECT_EQ(total, static_cast<size_t>(kRuns));
  EXPECT_EQ(unique.size(), static_cast<size_t>(kRuns));
  Store store(path_);
  for (const auto& link : store.campaign_runs(id)) {
    EXPECT_EQ(link.status, RunState::running);
    EXPECT_EQ(link.attempts, 1) << link.run_hash;
  }
}

TEST_F(StoreTest, ConcurrentClaimsFromProcessesNeverShareARun) {
  constexpr int kRuns = 120;
  constexpr int kChildren = 3;
  std::int64_t id = 0;
  {
    Store store(path_);
    std::vector<PointRun> points;
    for (int i = 0; i < kRuns; ++i) points.push_back(point(i, hash_of(i)));
    id = store.create_campaign("race", "{}", points);
  }  // closed before fork: an SQLite connection must not cross fork()
  std::set<std::int64_t> pids;
  for (int c = 0; c < kChildren; ++c) {
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      int rc = 0;
      try {
        Store mine(path_);
        while (mine.claim_next_run(id, getpid())) {
        }
      } catch (...) {
        rc = 2;
      }
      _exit(rc);
    }
    pids.insert(pid);
  }
  for (std::int64_t pid : pids) {
    int status = 0;
    ASSERT_EQ(waitpid(static_cast<pid_t>(pid), &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  Store store(path_);
  int claimed = 0;
  for (const auto& link : store.campaign_runs(id)) {
    auto run = store.get_run(link.run_hash);
    EXPECT_EQ(run->run.status, RunState::running);
    EXPECT_EQ(run->run.attempts, 1);
    ASSERT_TRUE(run->run.worker_pid);
    EXPECT_TRUE(pids.count(*run->run.worker_pid));
    ++claimed;
  }
  EXPECT_EQ(claimed, kRuns);
}

// ------------------------------------------------------------------ results

TEST_F(StoreTest, RecordedResultReadsBack) {
  Store store(path_);
  auto points = points_for({1, 2});
  points[0].seed = std::numeric_limits<std::uint64_t>::max();  // survives the int64 column
  const auto id = store.create_campaign("results", "{}", points);
  auto run = store.claim_next_run(id, 77);
  ASSERT_TRUE(run);
  EXPECT_EQ(run->seed, std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(run->worker_pid, 77);
  ASSERT_TRUE(run->started_at);

  const double inf = std::numeric_limits<double>::infinity();
  RunResult result;
  result.status = RunState::done;
  result.metrics = {{"H_mean_um", 41.5},
                    {"coverage", 0.93},
                    {"tiny", -1e-300},
                    {"undefined", std::nan("")},
                    {"huge", inf}};
  result.series = {{"profile", "[[0,1.5],[1e-3,2.5]]"}, {"energy", R"({"t":[0,1],"e":[3,4]})"}};
  result.wall_time_s = 12.5;
  store.record_result(run->hash, result);

  auto rec = store.get_run(run->hash);
  ASSERT_TRUE(rec);
  EXPECT_EQ(rec->run.status, RunState::done);
  EXPECT_EQ(rec->run.wall_time_s, 12.5);
  ASSERT_TRUE(rec->run.ended_at);
  EXPECT_GE(*rec->run.ended_at, *rec->run.started_at);
  ASSERT_EQ(rec->metrics.size(), 5u);
  EXPECT_EQ(rec->metrics.at("H_mean_um"), 41.5);
  EXPECT_EQ(rec->metrics.at("coverage"), 0.93);
  EXPECT_EQ(rec->metrics.at("tiny"), -1e-300);
  EXPECT_TRUE(std::isnan(rec->metrics.at("undefined")));
  EXPECT_EQ(rec->metrics.at("huge"), inf);
  EXPECT_EQ(rec->series, result.series);

  auto rows = store.campaign_metrics(id);
  ASSERT_EQ(rows.size(), 5u);           // only the finished run has metrics
  EXPECT_EQ(rows[0].key, "H_mean_um");  // sorted by key within the point
  EXPECT_EQ(rows[0].point_index, 0);
  EXPECT_EQ(rows[0].factors_json, points[0].factors_json);
  EXPECT_EQ(rows[0].run_status, RunState::done);
  EXPECT_EQ(rows[0].value, 41.5);

  EXPECT_THROW(store.record_result(run->hash, result), DbError);  // done, not running
  EXPECT_THROW(store.record_result("ffff", result), DbError);     // unknown

  // A result whose series is not JSON is refused as a whole: no metric of it is kept.
  auto second = store.claim_next_run(id, 78);
  ASSERT_TRUE(second);
  RunResult bad = result;
  bad.series["broken"] = "[1, 2";
  EXPECT_THROW(store.record_result(second->hash, bad), DbError);
  auto after = store.get_run(second->hash);
  EXPECT_EQ(after->run.status, RunState::running);
  EXPECT_TRUE(after->metrics.empty());
  EXPECT_TRUE(after->series.empty());
  RunResult not_a_result;
  not_a_result.status = RunState::queued;
  EXPECT_THROW(store.record_result(second->hash, not_a_result), DbError);
}

TEST_F(StoreTest, RequeueRunningAfterOrchestratorCrash) {
  std::int64_t id = 0;
  std::int64_t abandoned = 0;
  {
    Store store(path_);
    id = store.create_campaign("resumable", "{}", points_for({1, 2, 3, 4, 5}));
    abandoned = store.create_campaign("abandoned", "{}", points_for({9}));
  }
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    // The "orchestrator": claims three runs and its abandoned campaign's run, then dies.
    try {
      Store mine(path_);
      for (int i = 0; i < 3; ++i) mine.claim_next_run(id, getpid());
      mine.claim_next_run(abandoned, getpid());
      mine.cancel_campaign(abandoned);
    } catch (...) {
      _exit(2);
    }
    raise(SIGKILL);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFSIGNALED(status));

  Store store(path_);
  EXPECT_EQ(store.campaign_progress(id).running, 3);
  EXPECT_EQ(store.requeue_running(), 3);  // the abandoned campaign's run is not queued again
  CampaignProgress p = store.campaign_progress(id);
  EXPECT_EQ(p.queued, 5);
  EXPECT_EQ(p.running, 0);
  EXPECT_EQ(status_of(store, hash_of(9)), RunState::cancelled);
  auto r1 = store.get_run(hash_of(1));
  EXPECT_FALSE(r1->run.worker_pid);
  EXPECT_EQ(r1->run.attempts, 1);
  auto again = store.claim_next_run(id, 5);
  ASSERT_TRUE(again);
  EXPECT_EQ(again->hash, hash_of(1));
  EXPECT_EQ(again->attempts, 2);
  EXPECT_EQ(store.requeue_running(), 1);
}

TEST_F(StoreTest, RetryPolicyCountsAttemptsAndKeepsTheReason) {
  constexpr int kMaxAttempts = 3;
  Store store(path_);
  const auto id = store.create_campaign("flaky", "{}", points_for({1}));
  for (int attempt = 1; attempt <= kMaxAttempts; ++attempt) {
    auto run = store.claim_next_run(id, 10);
    ASSERT_TRUE(run) << attempt;
    EXPECT_EQ(run->attempts, attempt);
    const std::string reason = "worker exited with code " + std::to_string(attempt);
    const RunState next = store.fail_or_requeue(run->hash, reason, kMaxAttempts);
    EXPECT_EQ(next, attempt < kMaxAttempts ? RunState::queued : RunState::failed);
    EXPECT_EQ(store.get_run(run->hash)->run.reason, reason);
  }
  EXPECT_FALSE(store.claim_next_run(id, 10));
  auto rec = store.get_run(hash_of(1));
  EXPECT_EQ(rec->run.status, RunState::failed);
  EXPECT_EQ(rec->run.attempts, kMaxAttempts);
  EXPECT_EQ(rec->run.reason, "worker exited with code 3");
  EXPECT_EQ(store.campaign_progress(id).failed, 1);
  EXPECT_THROW(store.fail_or_requeue(hash_of(1), "again", kMaxAttempts), DbError);
  EXPECT_THROW(store.fail_or_requeue(hash_of(1), "again", 0), DbError);
}

TEST_F(StoreTest, CancelSparesRunsAnotherActiveCampaignNeeds) {
  Store store(path_);
  const auto a = store.create_campaign("a", "{}", points_for({1, 2, 3}));
  const auto b = store.create_campaign("b", "{}", points_for({3, 4}));
  auto running = store.claim_next_run(a, 1);
  ASSERT_TRUE(running);
  ASSERT_EQ(running->hash, hash_of(1));

  EXPECT_EQ(store.cancel_campaign(a), 1);  // run 2 only: 1 is running, 3 is b's too
  EXPECT_EQ(status_of(store, hash_of(1)), RunState::running);
  EXPECT_EQ(status_of(store, hash_of(2)), RunState::cancelled);
  EXPECT_EQ(status_of(store, hash_of(3)), RunState::queued);
  EXPECT_EQ(store.get_campaign(a)->status, CampaignStatus::cancelled);
  CampaignProgress pa = store.campaign_progress(a);
  EXPECT_EQ(pa.running, 1);
  EXPECT_EQ(pa.cancelled, 1);
  EXPECT_EQ(pa.queued, 1);
  EXPECT_FALSE(store.claim_next_run(a, 1));  // a cancelled campaign hands out nothing
  EXPECT_EQ(store.cancel_campaign(a), 0);    // idempotent
  EXPECT_THROW(store.set_campaign_status(a, CampaignStatus::running), DbError);
  EXPECT_THROW(store.set_campaign_status(b, CampaignStatus::cancelled), DbError);

  // The running run of a cancelled campaign is not retried for nobody.
  EXPECT_EQ(store.fail_or_requeue(hash_of(1), "stopped by cancel", 3), RunState::cancelled);

  auto b1 = store.claim_next_run(b, 2);
  auto b2 = store.claim_next_run(b, 2);
  ASSERT_TRUE(b1 && b2);
  EXPECT_EQ(b1->hash, hash_of(3));
  EXPECT_EQ(b2->hash, hash_of(4));

  // A new campaign that needs a cancelled run queues it again.
  const auto c = store.create_campaign("c", "{}", points_for({2}));
  EXPECT_EQ(status_of(store, hash_of(2)), RunState::queued);
  auto c1 = store.claim_next_run(c, 3);
  ASSERT_TRUE(c1);
  EXPECT_EQ(c1->hash, hash_of(2));
  EXPECT_EQ(c1->attempts, 1);

  store.set_campaign_status(b, CampaignStatus::done);
  EXPECT_THROW(store.cancel_campaign(b), DbError);
  EXPECT_THROW(store.cancel_campaign(12345), DbError);
}

// ------------------------------------------------------------------ crash safety

TEST_F(StoreTest, ProcessDyingInsideAWriteTransactionLeavesNothingBehind) {
  Store(path_).create_campaign("before", "{}", points_for({1}));
  for (bool use_sigkill : {true, false}) {
    int ready[2];
    ASSERT_EQ(pipe(ready), 0);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(ready[0]);
      try {
        Connection c(path_);
        c.set_busy_timeout(5000);
        // A tiny page cache makes SQLite spill uncommitted pages into the WAL, so the file
        // really holds frames of a transaction that never commits.
        c.exec("PRAGMA cache_size = 2");
        c.exec("BEGIN IMMEDIATE");
        auto ins = c.prepare(
            "INSERT INTO runs (hash, scene_json, seed) VALUES (printf('%016x', ?), "
            "'{\"pad\":\"' || hex(randomblob(200)) || '\"}', 1)");
        for (int i = 0; i < 3000; ++i) {
          ins.bind_all(0xd0000000LL + i).run();
          ins.reset();
        }
        c.exec("UPDATE runs SET status = 'running', attempts = 7");
        c.exec("DELETE FROM campaign_runs");
        // Die here, with the connection open: no COMMIT, no ROLLBACK, no close.
        if (!use_sigkill) _exit(0);
        const char byte = 1;
        if (write(ready[1], &byte, 1) != 1) _exit(3);
        pause();
      } catch (...) {
        _exit(2);
      }
      _exit(4);
    }
    close(ready[1]);
    if (use_sigkill) {
      char byte = 0;
      ASSERT_EQ(read(ready[0], &byte, 1), 1);  // the child is inside its transaction
      kill(pid, SIGKILL);
    }
    close(ready[0]);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    if (use_sigkill) {
      ASSERT_TRUE(WIFSIGNALED(status));
    } else {
      ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    }
    EXPECT_GT(std::filesystem::file_size(path_ + "-wal"), 100'000u) << "no uncommitted frames";

    Store store(path_, StoreOptions{.busy_timeout_ms = 1000});  // the lock died with the child
    EXPECT_EQ(store.integrity_check(), "ok");
    EXPECT_EQ(scalar(path_, "SELECT count(*) FROM runs"), 1);
    EXPECT_EQ(scalar(path_, "SELECT count(*) FROM campaign_runs"), 1);
    EXPECT_EQ(status_of(store, hash_of(1)), RunState::queued);
    EXPECT_NO_THROW(store.add_event("check", "writable after the crash"));
  }
}

TEST_F(StoreTest, KillsAtArbitraryMomentsLeaveEveryResultWhole) {
  constexpr int kRuns = 150;
  constexpr int kMetrics = 20;
  std::int64_t id = 0;
  {
    Store store(path_);
    std::vector<PointRun> points;
    for (int i = 0; i < kRuns; ++i) points.push_back(point(i, hash_of(i)));
    id = store.create_campaign("killed", "{}", points);
  }
  for (int delay_ms : {5, 25, 60, 120}) {
    int ready[2];
    ASSERT_EQ(pipe(ready), 0);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(ready[0]);
      try {
        Store mine(path_);
        const char byte = 1;
        if (write(ready[1], &byte, 1) != 1) _exit(3);
        RunResult r;
        r.series["profile"] = "[1,2,3]";
        for (int k = 0; k < kMetrics; ++k) r.metrics["m" + std::to_string(k)] = k;
        while (auto run = mine.claim_next_run(id, getpid())) mine.record_result(run->hash, r);
      } catch (...) {
        _exit(2);
      }
      _exit(0);
    }
    close(ready[1]);
    char byte = 0;
    ASSERT_EQ(read(ready[0], &byte, 1), 1);
    close(ready[0]);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);

    Store store(path_);
    ASSERT_EQ(store.integrity_check(), "ok");
    // A run is done exactly when all of its results are stored.
    for (const auto& link : store.campaign_runs(id)) {
      auto rec = store.get_run(link.run_hash);
      const bool done = rec->run.status == RunState::done;
      EXPECT_EQ(rec->metrics.size(), done ? size_t{kMetrics} : 0u) << link.run_hash;
      EXPECT_EQ(rec->series.size(), done ? 1u : 0u) << link.run_hash;
      EXPECT_TRUE(done || rec->run.status == RunState::running ||
                  rec->run.status == RunState::queued);
    }
    CampaignProgress p = store.campaign_progress(id);
    EXPECT_LE(p.running, 1);  // one claimer: at most the run it was working on
    EXPECT_EQ(p.done + p.running + p.queued, kRuns);
    store.requeue_running();
  }
}

// ------------------------------------------------------------------ input handling

TEST_F(StoreTest, InjectionTextIsStoredVerbatimAndHarmless) {
  const std::string evil = "x'); DROP TABLE runs;--";
  const std::string with_nul("a\0b'\"", 5);
  Store store(path_);
  auto points = points_for({1});
  points[0].replicate_kind = evil;
  points[0].factors_json = nlohmann::json{{"f", evil}}.dump();
  const std::string spec = nlohmann::json{{"note", evil}, {"nul", with_nul}}.dump();
  const auto id = store.create_campaign(evil, spec, points);

  auto run = store.claim_next_run(id, 1);
  ASSERT_TRUE(run);
  RunResult r;
  r.metrics[evil] = 1.5;
  r.series[evil] = nlohmann::json{evil}.dump();
  r.reason = with_nul;
  store.record_result(run->hash, r);
  store.add_event(evil, with_nul, id, run->hash);

  auto c = store.get_campaign(id);
  EXPECT_EQ(c->name, evil);
  EXPECT_EQ(c->spec_json, spec);
  EXPECT_EQ(store.campaign_runs(id).at(0).replicate_kind, evil);
  auto rec = store.get_run(run->hash);
  EXPECT_EQ(rec->metrics.at(evil), 1.5);
  EXPECT_EQ(rec->series.at(evil), nlohmann::json{evil}.dump());
  EXPECT_EQ(rec->run.reason, with_nul);
  auto events = store.list_events(id);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].kind, evil);
  EXPECT_EQ(events[0].message, with_nul);
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM sqlite_master WHERE name = 'runs'"), 1);
  EXPECT_EQ(scalar(path_, "SELECT count(*) FROM runs"), 1);
  EXPECT_EQ(store.integrity_check(), "ok");
}

TEST_F(StoreTest, EventsAreListedInOrderAndFiltered) {
  Store store(path_);
  const auto id = store.create_campaign("events", "{}", points_for({1}));
  const auto e1 = store.add_event("server", "started");
  const auto e2 = store.add_event("campaign", "created", id);
  const auto e3 = store.add_event("run", "claimed", id, hash_of(1));
  EXPECT_LT(e1, e2);
  EXPECT_LT(e2, e3);

  auto all = store.list_events();
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[0].id, e1);
  EXPECT_FALSE(all[0].campaign_id);
  EXPECT_EQ(all[2].run_hash, hash_of(1));
  EXPECT_GT(all[2].ts, 1.6e9);  // unix seconds, not a counter

  auto mine = store.list_events(id);
  ASSERT_EQ(mine.size(), 2u);
  EXPECT_EQ(mine[0].id, e2);
  auto later = store.list_events(std::nullopt, e2);
  ASSERT_EQ(later.size(), 1u);
  EXPECT_EQ(later[0].id, e3);
  EXPECT_EQ(store.list_events(std::nullopt, 0, 1).size(), 1u);
  EXPECT_THROW(store.add_event("run", "unknown run", std::nullopt, std::string("ffff")), DbError);
}

}  // namespace

TEST_F(StoreTest, ChangeStampMovesWithEveryWriteFromAnyConnection) {
  // The API reuses answers while the stamp stays the same, so every write must move it:
  // through the reading connection itself and through any other one (another thread's store,
  // another process); reads must not.
  Store reader(path_);
  Store writer(path_);
  const auto s0 = reader.change_stamp();
  reader.list_campaigns();
  reader.get_campaign(1);
  EXPECT_EQ(reader.change_stamp(), s0) << "a read moved the stamp";
  const auto id = writer.create_campaign("other connection", "{}", points_for({1, 2}));
  const auto s1 = reader.change_stamp();
  EXPECT_NE(s1, s0) << "a commit by another connection was not seen";
  writer.set_campaign_status(id, CampaignStatus::running);
  const auto s2 = reader.change_stamp();
  EXPECT_NE(s2, s1);
  reader.set_campaign_status(id, CampaignStatus::done);
  const auto s3 = reader.change_stamp();
  EXPECT_NE(s3, s2) << "a write through the reading connection was not seen";
  EXPECT_EQ(reader.change_stamp(), s3);
}
