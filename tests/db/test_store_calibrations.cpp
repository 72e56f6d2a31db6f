// The calibrations tables (schema version 2) and campaigns that grow point by point.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "db/store.hpp"

using namespace ss::db;

namespace {

struct Dir {
  std::string path;
  Dir() {
    char tmpl[] = "/tmp/ss-store-cal-XXXXXX";
    path = ::mkdtemp(tmpl);
  }
  ~Dir() { std::filesystem::remove_all(path); }
};

PointRun point(std::int64_t index, const std::string& hash) {
  PointRun p;
  p.point_index = index;
  p.run_hash = hash;
  p.scene_json = "{\"kind\":\"function\",\"name\":\"" + hash + "\"}";
  return p;
}

}  // namespace

TEST(StoreCalibrations, CreateListReadBackAndRecordEvaluations) {
  Dir dir;
  Store store(dir.path + "/s.db");
  const auto a = store.create_calibration("fit-a", R"({"name":"fit-a"})");
  const auto b = store.create_calibration("fit-b", R"({"name":"fit-b"})");
  const auto list = store.list_calibrations();
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0].id, b);  // newest first
  EXPECT_EQ(list[1].status, CalibrationStatus::queued);
  EXPECT_FALSE(list[1].result_json);

  const auto campaign = store.create_campaign("calibration runs", "{}", {});
  store.set_calibration_campaign(a, campaign);
  store.record_calibration_evaluation(a, {0, "fit", R"({"x1":0.5})", R"({"y":1.0})", 2.5});
  store.record_calibration_evaluation(a,
                                      {1, "fit", R"({"x1":0.6})", R"({"y":null})", std::nullopt});
  // A resumed fit replays the same sequence: seq 1 is replaced, not duplicated.
  store.record_calibration_evaluation(a, {1, "fit", R"({"x1":0.6})", R"({"y":1.1})", 0.25});
  const auto evals = store.calibration_evaluations(a);
  ASSERT_EQ(evals.size(), 2u);
  EXPECT_EQ(evals[1].outputs_json, R"({"y":1.1})");
  EXPECT_DOUBLE_EQ(*evals[1].misfit, 0.25);
  EXPECT_EQ(store.calibration_evaluations(a, 0).size(), 1u);

  store.set_calibration_status(a, CalibrationStatus::done, "converged", R"({"best":{"x1":0.6}})");
  const auto got = store.get_calibration(a);
  ASSERT_TRUE(got);
  EXPECT_EQ(got->status, CalibrationStatus::done);
  EXPECT_EQ(got->reason, "converged");
  EXPECT_EQ(*got->campaign_id, campaign);
  EXPECT_EQ(*got->result_json, R"({"best":{"x1":0.6}})");
  EXPECT_FALSE(store.get_calibration(999));
  EXPECT_THROW(store.set_calibration_status(a, CalibrationStatus::done, "", "not json"), DbError);
  EXPECT_THROW(store.record_calibration_evaluation(999, {0, "fit", "{}", "{}", 1.0}), DbError);
}

TEST(StoreCalibrations, CampaignsGrowAndShareRuns) {
  Dir dir;
  Store store(dir.path + "/s.db");
  const auto first = store.create_campaign("first", "{}", {point(0, "aa")});
  const auto grown = store.create_campaign("grown", "{}", {});
  store.add_campaign_points(grown, {point(0, "bb")});
  store.add_campaign_points(grown, {point(1, "aa"), point(2, "cc")});  // "aa" is shared
  EXPECT_EQ(store.campaign_progress(grown).total, 3);
  EXPECT_EQ(store.campaign_runs(grown)[1].run_hash, "aa");
  EXPECT_THROW(store.add_campaign_points(grown, {point(1, "dd")}), DbError);  // index taken
  EXPECT_EQ(store.campaign_progress(grown).total, 3);                         // all or nothing
  store.cancel_campaign(first);
  store.cancel_campaign(grown);
  EXPECT_THROW(store.add_campaign_points(grown, {point(5, "ee")}), DbError);
}
