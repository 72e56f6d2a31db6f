// The test-only hooks of the reliability suite: the function scene's `delay_s` and the
// worker's SPREADSENSE_FAULT, both refused clearly when malformed.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "engine/fault_injection.hpp"
#include "engine/scene.hpp"

using namespace ss;

namespace {

json ishigami_at(double x1, double x2, double x3) {
  json s = preset_scene("function");
  s["x1"] = x1;
  s["x2"] = x2;
  s["x3"] = x3;
  return s;
}

std::string error_of(const json& s) {
  try {
    parse_scene(s);
  } catch (const InputError& e) {
    return std::string(e.what()) + " |field=" + e.field();
  }
  return "";
}

}  // namespace

TEST(FunctionDelay, TakesTheWallTimeAskedAndKeepsTheValue) {
  json s = ishigami_at(1.0, 2.0, 3.0);
  s["delay_s"] = 0.2;
  const double t0 = monotonic_seconds();
  const Result r = parse_scene(s)->run(RunOptions{});
  const double took = monotonic_seconds() - t0;
  EXPECT_GE(took, 0.2);
  EXPECT_LT(took, 2.0);
  ASSERT_EQ(r.status, RunOutcome::Ok);
  // Ishigami (a = 7, b = 0.1) in closed form.
  const double y =
      std::sin(1.0) + 7 * std::pow(std::sin(2.0), 2) + 0.1 * std::pow(3.0, 4) * std::sin(1.0);
  EXPECT_NEAR(r.metrics["y"].get<double>(), y, 1e-12);
}

TEST(FunctionDelay, StopsAtCancel) {
  json s = ishigami_at(0, 0, 0);
  s["delay_s"] = 30;
  std::atomic<bool> cancel{false};
  RunOptions o;
  o.cancel = &cancel;
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    cancel.store(true);
  });
  const double t0 = monotonic_seconds();
  const Result r = parse_scene(s)->run(o);
  stopper.join();
  EXPECT_LT(monotonic_seconds() - t0, 5.0);
  EXPECT_EQ(r.status, RunOutcome::Cancelled);
  EXPECT_FALSE(r.metrics.contains("y"));
}

TEST(FunctionDelay, OutsideZeroToSixtyIsRefused) {
  for (double d : {-0.5, 60.5}) {
    json s = ishigami_at(0, 0, 0);
    s["delay_s"] = d;
    const std::string msg = error_of(s);
    EXPECT_NE(msg.find("|field=delay_s"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[0, 60]"), std::string::npos) << msg;
  }
  json s = ishigami_at(0, 0, 0);
  s["delay_s"] = "1";
  EXPECT_NE(error_of(s).find("delay_s"), std::string::npos);
}

TEST(WorkerFault, AbsentOrEmptyMeansNone) {
  EXPECT_EQ(worker_fault_from_env(nullptr, "/w/a/attempt-1"), WorkerFault::none);
  EXPECT_EQ(worker_fault_from_env("", "/w/a/attempt-1"), WorkerFault::none);
}

TEST(WorkerFault, ProbabilityOneAlwaysAndZeroNever) {
  for (int i = 0; i < 50; ++i) {
    const std::string dir = "/w/run/attempt-" + std::to_string(i);
    EXPECT_EQ(worker_fault_from_env("hang:1", dir), WorkerFault::hang);
    EXPECT_EQ(worker_fault_from_env("partial_result:0,corrupt_result:1", dir),
              WorkerFault::corrupt_result);
    EXPECT_EQ(worker_fault_from_env("hang:0,corrupt_result:0,partial_result:0", dir),
              WorkerFault::none);
  }
}

TEST(WorkerFault, AFractionOfAttemptsAndTheSameOneEachTime) {
  int hit = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    const std::string dir = "/tmp/store.db.work/abc/attempt-" + std::to_string(i);
    const auto f = worker_fault_from_env("corrupt_result:0.25", dir);
    EXPECT_EQ(f, worker_fault_from_env("corrupt_result:0.25", dir));  // a draw, not a coin
    hit += f == WorkerFault::corrupt_result;
  }
  // Binomial(2000, 0.25): mean 500, sd 19.4; 5 sd either side.
  EXPECT_GT(hit, 403);
  EXPECT_LT(hit, 597);
}

TEST(WorkerFault, MalformedValuesAreRefusedByName) {
  for (const char* bad : {"hang", "hang:2", "hang:-0.1", "hang:x", "crash:0.5", "hang:0.5,", ":0.5",
                          "hang:1,bogus:0.5", "hang:nan"}) {
    try {
      worker_fault_from_env(bad, "/w/a/attempt-1");
      ADD_FAILURE() << "accepted \"" << bad << "\"";
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), "SPREADSENSE_FAULT") << bad;
    }
  }
}
