// Calibration through real `spreadsense worker` runs (SS_BINARY): the store, the scheduler and
// the local executor evaluate every point. Targets are produced at known parameters (closed
// forms for the function scene, the simulator itself for DEM scenes) and recovered from
// elsewhere.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/service.hpp"
#include "tests/temp_dir.hpp"

using namespace ss;
using namespace ss::calibration;

namespace {

struct TempDir : ss::testing::TempDir {
  TempDir() : ss::testing::TempDir("ss-calibration") {}
};

json linear_scene(std::vector<double> c, double noise = 0) {
  json s = {{"kind", "function"}, {"name", "linear"}, {"coefficients", c},
            {"noise_std", noise}, {"seed", 1},        {"replicate", 0}};
  for (std::size_t i = 0; i < c.size(); ++i) s["x" + std::to_string(i + 1)] = 0.0;
  return s;
}

json free_param(const std::string& name, double lo, double hi, double start) {
  return {{"param", name}, {"bounds", {lo, hi}}, {"start", start}};
}

struct Fitted {
  CalibrationSpec spec;
  CalibrationResult result;
  db::CalibrationStatus status;
  std::int64_t id;
};

Fitted fit(const TempDir& dir, const json& file) {
  Fitted f{parse_calibration_spec(file), {}, db::CalibrationStatus::queued, 0};
  db::Store store(dir.file("c.db"));
  f.id = submit_calibration(store, f.spec).id;
  ExecutionOptions o;
  o.worker_binary = SS_BINARY;
  o.work_dir = dir.file("c.db.work");
  o.workers = 2;
  o.poll_s = 0.05;
  o.store_check_s = 0.1;
  f.status = run_calibration(store, f.id, f.spec, o, &f.result);
  return f;
}

// Runs the binary, returning its exit code and stdout.
std::pair<int, std::string> run_binary(const std::string& args) {
  const std::string cmd = std::string(SS_BINARY) + " " + args;
  FILE* p = ::popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

}  // namespace

TEST(CalibrationRuns, RecoversTwoLinearParametersWithinTheirUncertainty) {
  // y_A = x1 + 2 x2, y_B = 3 x1 - x2 at x = (0.3, 0.7), each run offset by seeded noise.
  TempDir dir;
  const double sigma = 0.02, noise = 0.01;
  const json file = {
      {"name", "linear"},
      {"free", json::array({free_param("x1", 0, 1, 0.8), free_param("x2", 0, 1, 0.2)})},
      {"targets", json::array({{{"name", "A"},
                                {"metric", "y"},
                                {"value", 0.3 + 1.4},
                                {"sigma", sigma},
                                {"scene", linear_scene({1, 2}, noise)}},
                               {{"name", "B"},
                                {"metric", "y"},
                                {"value", 0.9 - 0.7},
                                {"sigma", sigma},
                                {"scene", linear_scene({3, -1}, noise)}}})},
      {"method", {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", 40}}},
      {"analysis", {{"replicates", 3}}}};
  const auto f = fit(dir, file);
  ASSERT_EQ(f.status, db::CalibrationStatus::done);
  const auto& r = f.result;
  // Gauss-Newton on a linear model: cov = (A^T W A)^-1, W = diag(1 / sigma_eff^2), dof = 0.
  Eigen::Matrix2d a;
  a << 1, 2, 3, -1;
  const Eigen::Vector2d w(1 / std::pow(r.effective_scale[0], 2),
                          1 / std::pow(r.effective_scale[1], 2));
  const Eigen::Matrix2d cov = (a.transpose() * w.asDiagonal() * a).inverse();
  EXPECT_NEAR(r.local.std[0], std::sqrt(cov(0, 0)), 1e-3 * std::sqrt(cov(0, 0)));
  EXPECT_NEAR(r.local.std[1], std::sqrt(cov(1, 1)), 1e-3 * std::sqrt(cov(1, 1)));
  // The replicates saw the noise: sigma_eff > sigma.
  EXPECT_GT(r.effective_scale[0], sigma);
  EXPECT_GT(r.replicate_std[0], 0.2 * noise);
  EXPECT_LT(std::fabs(r.best[0] - 0.3), 3 * r.local.std[0]);
  EXPECT_LT(std::fabs(r.best[1] - 0.7), 3 * r.local.std[1]);
  EXPECT_TRUE(r.local.identifiable[0] && r.local.identifiable[1]);

  // Stored: the result and the history read back from the store.
  db::Store store(dir.file("c.db"));
  const json c = calibration_json(store, f.id, true);
  EXPECT_EQ(c["status"], "done");
  EXPECT_EQ(c["result"]["evaluations"], r.history.size());
  EXPECT_EQ(c["history"].size(), r.history.size());
  EXPECT_DOUBLE_EQ(c["result"]["best"]["x1"].get<double>(), r.best[0]);
  EXPECT_EQ(list_calibrations_json(store).size(), 1u);
  // Each distinct point ran once per scene: cached repeats add no run.
  const auto campaign_id = *store.get_calibration(f.id)->campaign_id;
  const auto progress = store.campaign_progress(campaign_id);
  EXPECT_EQ(progress.failed, 0);
  // Its campaign says whose runs it holds (a campaign scheduler leaves it alone); others do not.
  EXPECT_EQ(calibration_of_campaign(*store.get_campaign(campaign_id)), f.id);
  db::Campaign plain;
  plain.spec_json = R"({"name": "x", "design": {"type": "oat"}})";
  EXPECT_FALSE(calibration_of_campaign(plain));
  plain.spec_json = "not json";
  EXPECT_FALSE(calibration_of_campaign(plain));
  EXPECT_LE(progress.total, static_cast<std::int64_t>(2 * r.history.size()));
}

TEST(CalibrationRuns, AParameterNoTargetDependsOnIsNotIdentifiable) {
  TempDir dir;
  const json file = {
      {"name", "unidentifiable"},
      {"free", json::array({free_param("x1", 0, 1, 0.8), free_param("x2", 0, 1, 0.2),
                            free_param("x3", 0, 1, 0.5)})},
      {"targets",
       json::array(
           {{{"metric", "y"}, {"value", 1.7}, {"sigma", 0.01}, {"scene", linear_scene({1, 2, 0})}},
            {{"metric", "y"},
             {"value", 0.2},
             {"sigma", 0.01},
             {"scene", linear_scene({3, -1, 0})}}})},
      {"method", {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", 60}}},
      {"analysis", {{"replicates", 1}}}};
  const auto f = fit(dir, file);
  ASSERT_EQ(f.status, db::CalibrationStatus::done);
  const auto& r = f.result;
  EXPECT_NEAR(r.best[0], 0.3, 1e-3);
  EXPECT_NEAR(r.best[1], 0.7, 1e-3);
  EXPECT_TRUE(r.local.identifiable[0]);
  EXPECT_TRUE(r.local.identifiable[1]);
  EXPECT_FALSE(r.local.identifiable[2]);
  EXPECT_NEAR(r.local.null_share[2], 1.0, 1e-9);
  const json j = r.to_json(f.spec);
  EXPECT_TRUE(j["uncertainty"]["x3"].is_null());
  EXPECT_EQ(j["identifiable"]["x3"], false);
}

TEST(CalibrationRuns, SurrogateRecoversAKnownOptimum) {
  // Ishigami's sin x1 + 7 sin^2 x2 (x3 = 0) and x1 - x2, at (0.5, 1.0); unique in the box.
  TempDir dir;
  json ishigami = {{"kind", "function"}, {"name", "ishigami"}, {"x1", 0.0},
                   {"x2", 0.0},          {"x3", 0.0},          {"seed", 1}};
  const double y1 = std::sin(0.5) + 7 * std::pow(std::sin(1.0), 2);
  const json file = {
      {"name", "surrogate"},
      {"free", json::array({{{"param", "x1"}, {"bounds", {-1.5, 1.5}}},
                            {{"param", "x2"}, {"bounds", {0, 1.5}}}})},
      {"targets",
       json::array({{{"metric", "y"}, {"value", y1}, {"sigma", 0.05}, {"scene", ishigami}},
                    {{"metric", "y"},
                     {"value", -0.5},
                     {"sigma", 0.05},
                     {"scene", linear_scene({1, -1})}}})},
      {"method",
       {{"type", "surrogate"},
        {"max_evaluations", 30},
        {"seed", 2},
        {"surrogate", {{"initial_points", 10}, {"patience", 3}}}}},
      {"analysis", {{"replicates", 0}}}};
  const auto f = fit(dir, file);
  ASSERT_EQ(f.status, db::CalibrationStatus::done);
  EXPECT_NEAR(f.result.best[0], 0.5, 0.01) << f.result.stop_reason;
  EXPECT_NEAR(f.result.best[1], 1.0, 0.01) << f.result.stop_reason;
  EXPECT_LE(f.result.history.size(), 30u + 4u);
}

TEST(CalibrationRuns, RecoversDemContactParametersFromACollisionAndARoll) {
  // restitution@po/pl from a particle-plate collision, sliding_friction@po/pl from when a
  // sliding particle starts to roll; rolling_friction@po/po acts in neither scene.
  TempDir dir;
  const json collision = {{"preset", "collision"},
                          {"overrides", {{"target", "plate"}, {"radii_um", {10.0}}}}};
  const json rolling = {{"preset", "rolling"}, {"overrides", {{"max_time_s", 0.008}}}};
  // The measurements: the simulator at the true parameters.
  const double e_true = 0.45, mu_true = 0.3;
  auto measure = [&](json scene_ref, const std::string& metric) {
    json probe = {
        {"name", "probe"},
        {"base", scene_ref},
        {"free",
         json::array(
             {{{"param", "restitution"}, {"contact", "po/pl"}, {"bounds", {0.2, 0.9}}},
              {{"param", "sliding_friction"}, {"contact", "po/pl"}, {"bounds", {0.1, 0.8}}}})},
        {"targets", json::array({{{"metric", metric}, {"value", 0}, {"sigma", 1}}})},
        {"method", {{"type", "direct"}}}};
    const auto spec = parse_calibration_spec(probe);
    db::Store store(dir.file("truth.db"));
    const auto campaign = store.create_campaign("truth", "{}", {});
    ExecutionOptions o;
    o.worker_binary = SS_BINARY;
    o.work_dir = dir.file("truth.work");
    o.workers = 1;
    RunModel model(store, spec, campaign, o);
    const auto y = model.evaluate({{{(e_true - 0.2) / 0.7, (mu_true - 0.1) / 0.7}, 0}});
    return y[0][0];
  };
  const double e_measured = measure(collision, "restitution_measured");
  const double t_roll = measure(rolling, "roll_start_time_s");
  ASSERT_TRUE(std::isfinite(e_measured) && std::isfinite(t_roll));

  const json file = {
      {"name", "dem"},
      {"free",
       json::array(
           {{{"param", "restitution"},
             {"contact", "po/pl"},
             {"bounds", {0.2, 0.9}},
             {"start", 0.7}},
            {{"param", "sliding_friction"},
             {"contact", "po/pl"},
             {"bounds", {0.1, 0.8}},
             {"start", 0.6}},
            {{"param", "rolling_friction"}, {"contact", "po/po"}, {"bounds", {0.0, 0.2}}}})},
      {"targets", json::array({{{"metric", "restitution_measured"},
                                {"value", e_measured},
                                {"sigma", 0.005},
                                {"scene", collision}},
                               {{"metric", "roll_start_time_s"},
                                {"value", t_roll},
                                {"sigma", 0.02 * t_roll},
                                {"scene", rolling}}})},
      {"method", {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", 40}}},
      {"analysis", {{"replicates", 1}}}};
  const auto f = fit(dir, file);
  ASSERT_EQ(f.status, db::CalibrationStatus::done);
  const auto& r = f.result;
  EXPECT_NEAR(r.best[0], e_true, std::max(3 * r.local.std[0], 1e-3)) << r.stop_reason;
  EXPECT_NEAR(r.best[1], mu_true, std::max(3 * r.local.std[1], 1e-3)) << r.stop_reason;
  EXPECT_LT(r.local.std[0], 0.05);
  EXPECT_LT(r.local.std[1], 0.05);
  EXPECT_TRUE(r.local.identifiable[0]);
  EXPECT_TRUE(r.local.identifiable[1]);
  EXPECT_FALSE(r.local.identifiable[2]);
}

TEST(CalibrationCli, JsonResultResumesAndRefusesBadFiles) {
  TempDir dir;
  const json file = {
      {"name", "cli"},
      {"free", json::array({free_param("x1", 0, 1, 0.8), free_param("x2", 0, 1, 0.2)})},
      {"targets",
       json::array(
           {{{"metric", "y"}, {"value", 1.7}, {"sigma", 0.01}, {"scene", linear_scene({1, 2})}},
            {{"metric", "y"}, {"value", 0.2}, {"sigma", 0.01}, {"scene", linear_scene({3, -1})}}})},
      {"method", {{"type", "direct"}, {"algorithm", "sbplx"}, {"max_evaluations", 80}}},
      {"analysis", {{"replicates", 1}}}};
  std::ofstream(dir.file("fit.json")) << file.dump();
  const std::string db = dir.file("c.db");
  const auto [rc, out] =
      run_binary("calibrate " + dir.file("fit.json") + " --db " + db + " --workers 2 --json");
  ASSERT_EQ(rc, 0) << out;
  const json j = json::parse(out);
  EXPECT_EQ(j["status"], "done");
  EXPECT_NEAR(j["best"]["x1"].get<double>(), 0.3, 1e-3);
  EXPECT_NEAR(j["best"]["x2"].get<double>(), 0.7, 1e-3);
  EXPECT_TRUE(j["residuals"].contains("y[0]"));
  EXPECT_TRUE(j["uncertainty"]["x1"].is_number());
  EXPECT_EQ(j["identifiable"]["x2"], true);
  EXPECT_GT(j["evaluations"].get<int>(), 4);

  // The same file again: the stored calibration is found and read back, nothing reruns.
  const auto [rc2, out2] =
      run_binary("calibrate " + dir.file("fit.json") + " --db " + db + " --json");
  ASSERT_EQ(rc2, 0) << out2;
  EXPECT_EQ(json::parse(out2)["best"], j["best"]);
  const auto [rc3, out3] =
      run_binary("calibrate show --db " + db + " " + std::to_string(j["id"].get<int>()));
  EXPECT_EQ(rc3, 0);
  EXPECT_NE(out3.find("identifiable"), std::string::npos) << out3;

  // A bad file: exit 2, the field named, no database created.
  json bad = file;
  bad["targets"][1]["sigma"] = -1;
  std::ofstream(dir.file("bad.json")) << bad.dump();
  const std::string bad_db = dir.file("bad.db");
  const auto [rc4, out4] =
      run_binary("calibrate " + dir.file("bad.json") + " --db " + bad_db + " 2>&1");
  EXPECT_EQ(rc4, 2);
  EXPECT_NE(out4.find("targets[1].sigma"), std::string::npos) << out4;
  EXPECT_FALSE(std::filesystem::exists(bad_db));
}
