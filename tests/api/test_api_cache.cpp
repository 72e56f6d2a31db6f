// The API's answer cache for campaign reads: answers follow every change of the store, made
// through any connection, and of the active campaign.
#include <gtest/gtest.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "api/api.hpp"
#include "db/store.hpp"
#include "tests/temp_dir.hpp"

namespace {

using nlohmann::json;

ss::db::PointRun point(const std::string& hash, std::int64_t index) {
  ss::db::PointRun p;
  p.point_index = index;
  p.run_hash = hash;
  p.scene_json = json{{"id", hash}}.dump();
  p.seed = 1;
  return p;
}

json get(ss::api::Api& api, const std::string& path) {
  ss::api::Request req;
  req.method = "GET";
  req.path = path;
  req.raw_target = path;
  const auto r = api.handle(req);
  EXPECT_EQ(r.status, 200) << path << ": " << r.body;
  return json::parse(r.body);
}

}  // namespace

TEST(ApiCache, CampaignReadsFollowWritesFromAnyConnectionAndTheActiveCampaign) {
  ss::testing::TempDir dir{"ss-api-cache"};
  const std::string file = dir.file("store.db");
  ss::db::Store served(file);  // the API's connection
  ss::db::Store other(file);   // e.g. the campaign runner's, or another process
  std::atomic<std::int64_t> active{0};
  ss::api::RunnerControl runner;
  runner.active_campaign = [&] { return active.load(); };
  ss::api::Api api({}, served, runner);

  EXPECT_EQ(get(api, "/api/campaigns").size(), 0u);
  EXPECT_EQ(get(api, "/api/campaigns").size(), 0u);  // answered again, unchanged

  const auto id = other.create_campaign("c1", "{}", {point("00000000000000a1", 0), point("00000000000000a2", 1)});
  const std::string one = "/api/campaigns/" + std::to_string(id);
  ASSERT_EQ(get(api, "/api/campaigns").size(), 1u) << "a campaign created elsewhere was not seen";
  EXPECT_EQ(get(api, one)["status"], "queued");
  EXPECT_EQ(get(api, one)["total"], 2);

  other.set_campaign_status(id, ss::db::CampaignStatus::running);
  EXPECT_EQ(get(api, one)["status"], "running");
  EXPECT_EQ(get(api, "/api/campaigns")[0]["status"], "running");

  // A change through the API's own connection (as POST .../cancel makes).
  served.cancel_campaign(id);
  EXPECT_EQ(get(api, one)["status"], "cancelled");
  EXPECT_EQ(get(api, one + "/runs")["runs"].size(), 2u);

  // Not in the store: which campaign the runner is on.
  EXPECT_EQ(get(api, one)["active"], false);
  active = id;
  EXPECT_EQ(get(api, one)["active"], true);
  EXPECT_EQ(get(api, "/api/campaigns")[0]["active"], true);

  // Refusals are not kept: an unknown id stays 404 and then appears once created.
  ss::api::Request req;
  req.method = "GET";
  req.path = "/api/campaigns/" + std::to_string(id + 1);
  EXPECT_EQ(api.handle(req).status, 404);
  const auto id2 = other.create_campaign("c2", "{}", {point("00000000000000b1", 0)});
  ASSERT_EQ(id2, id + 1);
  EXPECT_EQ(api.handle(req).status, 200);
}

TEST(ApiCache, ConcurrentReadersDuringWritesNeitherHangNorSeeStaleAnswers) {
  // Readers share one computation per change; none may wait forever, and once the writer
  // stops, every reader sees its last write.
  ss::testing::TempDir dir{"ss-api-cache"};
  const std::string file = dir.file("store.db");
  ss::db::Store served(file);
  ss::db::Store other(file);
  ss::api::Api api({}, served, {});
  const auto id = other.create_campaign("c", "{}", {point("00000000000000c1", 0)});
  const std::string path = "/api/campaigns/" + std::to_string(id);
  std::atomic<int> bad{0};
  std::vector<std::thread> readers;
  for (int t = 0; t < 8; ++t)
    readers.emplace_back([&] {
      ss::api::Request req;
      req.method = "GET";
      req.path = path;
      for (int k = 0; k < 300; ++k) {
        const auto r = api.handle(req);
        const auto status = json::parse(r.body).value("status", "");
        if (r.status != 200 || (status != "queued" && status != "running" && status != "done")) ++bad;
      }
    });
  for (int k = 0; k < 60; ++k)
    other.set_campaign_status(id, k % 2 ? ss::db::CampaignStatus::running : ss::db::CampaignStatus::queued);
  other.set_campaign_status(id, ss::db::CampaignStatus::done);
  for (auto& th : readers) th.join();
  EXPECT_EQ(bad.load(), 0);
  EXPECT_EQ(get(api, path)["status"], "done");
}
