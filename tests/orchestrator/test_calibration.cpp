// Calibration in-process: the optimisers on analytic residuals (Rosenbrock as a sum of
// squares), the local analysis against closed forms, the surrogates, and the file's validation.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/fit.hpp"
#include "orchestrator/calibration/identifiability.hpp"
#include "orchestrator/calibration/surrogate_gp.hpp"

using namespace ss;
using namespace ss::calibration;

namespace {

using Fn = std::function<std::vector<double>(const std::vector<double>&)>;

// Target values computed in-process from physical parameters.
class FnModel : public TargetModel {
 public:
  FnModel(const CalibrationSpec& spec, Fn f) : spec_(spec), f_(std::move(f)) {}
  std::vector<std::vector<double>> evaluate(const std::vector<EvalRequest>& batch) override {
    std::vector<std::vector<double>> out;
    for (const auto& r : batch) {
      std::vector<double> p;
      for (std::size_t i = 0; i < r.u.size(); ++i)
        p.push_back(spec_.free[i].lo + r.u[i] * (spec_.free[i].hi - spec_.free[i].lo));
      out.push_back(f_(p));
      ++calls;
    }
    return out;
  }
  int calls = 0;

 private:
  const CalibrationSpec& spec_;
  Fn f_;
};

CalibrationSpec analytic_spec(const std::vector<std::array<double, 2>>& bounds,
                              const std::vector<double>& target_values) {
  CalibrationSpec s;
  s.name = "analytic";
  for (std::size_t i = 0; i < bounds.size(); ++i) {
    FreeParam f;
    f.factor.param = "p" + std::to_string(i + 1);
    f.lo = bounds[i][0];
    f.hi = bounds[i][1];
    s.free.push_back(f);
  }
  for (std::size_t k = 0; k < target_values.size(); ++k) {
    Target t;
    t.name = t.metric = "y" + std::to_string(k + 1);
    t.value = target_values[k];
    t.scale = 1;
    s.targets.push_back(t);
  }
  s.analysis.replicates = 0;
  return s;
}

// Rosenbrock as residuals: r1 = 10 (p2 - p1^2), r2 = 1 - p1; the misfit is
// 100 (p2 - p1^2)^2 + (1 - p1)^2, minimum 0 at (1, 1).
std::vector<double> rosenbrock(const std::vector<double>& p) {
  return {10 * (p[1] - p[0] * p[0]), p[0]};
}

}  // namespace

class RosenbrockFit : public ::testing::TestWithParam<std::pair<const char*, std::size_t>> {};

TEST_P(RosenbrockFit, ReachesTheMinimumAndItsClosedFormCovariance) {
  auto spec = analytic_spec({{{-2, 2}}, {{-1, 3}}}, {0, 1});
  spec.method.algorithm = GetParam().first;
  spec.method.max_evaluations = GetParam().second;
  spec.method.xtol = 1e-8;
  spec.free[0].start = -1.2;
  spec.free[1].start = 1.0;
  FnModel model(spec, rosenbrock);
  const auto r = calibrate(spec, model);
  const double tol = is_global_algorithm(spec.method.algorithm) ? 0.03 : 2e-3;
  EXPECT_NEAR(r.best[0], 1.0, tol) << r.stop_reason;
  EXPECT_NEAR(r.best[1], 1.0, 2 * tol) << r.stop_reason;
  EXPECT_LE(r.history.size(), spec.method.max_evaluations + 4);  // fit + 2 d sensitivity runs
  // J = [[-20 p1, 10], [1, 0]] at (1, 1): (J^T J)^-1 = [[1, 2], [2, 4.01]] (dof = 0, unscaled).
  EXPECT_NEAR(r.local.std[0], 1.0, 0.02 + 10 * tol);
  EXPECT_NEAR(r.local.std[1], std::sqrt(4.01), 0.04 + 20 * tol);
  EXPECT_NEAR(r.local.correlation(0, 1), 2 / std::sqrt(4.01), 0.01);
  EXPECT_TRUE(r.local.identifiable[0]);
  EXPECT_TRUE(r.local.identifiable[1]);
}

INSTANTIATE_TEST_SUITE_P(Algorithms, RosenbrockFit,
                         ::testing::Values(std::make_pair("bobyqa", std::size_t{400}),
                                           std::make_pair("cobyla", std::size_t{30000}),
                                           std::make_pair("neldermead", std::size_t{2000}),
                                           std::make_pair("sbplx", std::size_t{3000}),
                                           std::make_pair("direct_l", std::size_t{6000}),
                                           std::make_pair("crs2", std::size_t{6000})),
                         [](const auto& info) { return std::string(info.param.first); });

TEST(CalibrationFit, SeveralStartsRunSideBySideInBatches) {
  auto spec = analytic_spec({{{-2, 2}}, {{-1, 3}}}, {0, 1});
  spec.method.max_evaluations = 600;
  spec.method.starts = 3;
  spec.method.seed = 4;
  std::size_t largest_batch = 0;
  struct Counting : FnModel {
    using FnModel::FnModel;
    std::size_t* largest = nullptr;
    std::vector<std::vector<double>> evaluate(const std::vector<EvalRequest>& b) override {
      *largest = std::max(*largest, b.size());
      return FnModel::evaluate(b);
    }
  } model(spec, rosenbrock);
  model.largest = &largest_batch;
  const auto r = calibrate(spec, model);
  EXPECT_NEAR(r.best[0], 1.0, 2e-3);
  EXPECT_NEAR(r.best[1], 1.0, 4e-3);
  EXPECT_GE(largest_batch, 3u);  // the three starts' points were evaluated together
}

TEST(CalibrationAnalysis, ASumOfTwoParametersIsNotIdentifiable) {
  // y1 and y2 depend on p1 + p2 only; y3 on p3 alone.
  auto spec = analytic_spec({{{0, 1}}, {{0, 1}}, {{0, 2}}}, {1.0, 1.0, 0.5});
  for (auto& t : spec.targets) t.scale = 0.1;
  spec.method.max_evaluations = 300;
  FnModel model(spec, [](const std::vector<double>& p) {
    const double s = p[0] + p[1];
    return std::vector<double>{s, s * s, p[2]};
  });
  const auto r = calibrate(spec, model);
  EXPECT_NEAR(r.best[0] + r.best[1], 1.0, 1e-3);
  EXPECT_FALSE(r.local.identifiable[0]);
  EXPECT_FALSE(r.local.identifiable[1]);
  EXPECT_TRUE(r.local.identifiable[2]);
  // The undetermined direction is (1, -1, 0) / sqrt 2: half of each of p1 and p2.
  EXPECT_NEAR(r.local.null_share[0], 0.5, 1e-6);
  EXPECT_NEAR(r.local.null_share[1], 0.5, 1e-6);
  EXPECT_NEAR(r.local.null_share[2], 0.0, 1e-9);
  EXPECT_TRUE(std::isnan(r.local.std[0]));
  // p3: residual (p3 - 0.5) / 0.1, dof = 0: std = sigma = 0.1.
  EXPECT_NEAR(r.local.std[2], 0.1, 1e-6);
  const json j = r.to_json(spec);
  EXPECT_EQ(j["identifiable"]["p1"], false);
  EXPECT_TRUE(j["uncertainty"]["p1"].is_null());
  EXPECT_NEAR(j["uncertainty"]["p3"].get<double>(), 0.1, 1e-6);
}

TEST(CalibrationAnalysis, CovarianceIsScaledByTheMisfitPerDegreeOfFreedom) {
  // Straight line through three points that do not lie on one: Gauss-Newton on a linear model
  // is ordinary least squares, whose covariance is s^2 (A^T A)^-1 with s^2 = RSS / (n - 2).
  Eigen::MatrixXd a(3, 2);
  a << 1, 0, 1, 1, 1, 2;
  const Eigen::VectorXd y = (Eigen::VectorXd(3) << 0.0, 1.2, 1.9).finished();
  const Eigen::VectorXd beta = a.colPivHouseholderQr().solve(y);
  const Eigen::VectorXd r = a * beta - y;
  const auto la = analyse_local(a, r, Eigen::VectorXd::Ones(2), 0.01);
  const Eigen::MatrixXd expected = (a.transpose() * a).inverse() * r.squaredNorm() / 1.0;
  EXPECT_EQ(la.dof, 1);
  EXPECT_NEAR(la.covariance(0, 0), expected(0, 0), 1e-12);
  EXPECT_NEAR(la.covariance(0, 1), expected(0, 1), 1e-12);
  EXPECT_NEAR(la.covariance(1, 1), expected(1, 1), 1e-12);
}

TEST(Surrogates, GaussianProcessInterpolatesASmoothFunction) {
  auto f = [](double x, double y) { return std::sin(5 * x) + y * y; };
  Eigen::MatrixXd x(25, 2);
  Eigen::VectorXd v(25);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      x.row(i * 5 + j) << i / 4.0, j / 4.0;
      v[i * 5 + j] = f(i / 4.0, j / 4.0);
    }
  for (const auto kernel : {Kernel::matern52, Kernel::squared_exponential}) {
    const GaussianProcess gp(x, v, kernel, 1);
    double worst = 0;
    for (double a = 0.05; a < 1; a += 0.1)
      for (double b = 0.05; b < 1; b += 0.1)
        worst = std::max(worst, std::fabs(gp.predict(Eigen::Vector2d(a, b)).mean - f(a, b)));
    EXPECT_LT(worst, 0.05);
    const auto at_data = gp.predict(x.row(7).transpose());
    EXPECT_NEAR(at_data.mean, v[7], 1e-3);
    EXPECT_LT(at_data.var, 1e-4);
    EXPECT_GT(gp.predict(Eigen::Vector2d(0.125, 0.125)).var, at_data.var);
  }
}

TEST(Surrogates, QuadraticSurfaceRecoversAQuadratic) {
  auto f = [](double a, double b) { return 1 + 2 * a - b + 3 * a * a - a * b + 0.5 * b * b; };
  Eigen::MatrixXd x(9, 2);
  Eigen::VectorXd v(9);
  for (int i = 0; i < 9; ++i) {
    x.row(i) << (i % 3) / 2.0, (i / 3) / 2.0 + 0.1 * (i % 2);
    v[i] = f(x(i, 0), x(i, 1));
  }
  const QuadraticSurface q(x, v);
  EXPECT_NEAR(q.predict(Eigen::Vector2d(0.3, 0.7)).mean, f(0.3, 0.7), 1e-10);
  EXPECT_NEAR(q.predict(Eigen::Vector2d(0.3, 0.7)).var, 0.0, 1e-12);
}

TEST(CalibrationFit, SurrogateFindsTheOptimumOfAnAnalyticModel) {
  // y1 = sin(3 p1) + p2, y2 = p1 p2 at (0.4, 0.8).
  auto f = [](const std::vector<double>& p) {
    return std::vector<double>{std::sin(3 * p[0]) + p[1], p[0] * p[1]};
  };
  auto spec = analytic_spec({{{0, 1}}, {{0, 1}}}, f({0.4, 0.8}));
  for (auto& t : spec.targets) t.scale = 0.01;
  spec.method.type = "surrogate";
  spec.method.max_evaluations = 30;
  spec.method.surrogate.initial_points = 10;
  spec.method.surrogate.patience = 3;
  FnModel model(spec, f);
  const auto r = calibrate(spec, model);
  EXPECT_NEAR(r.best[0], 0.4, 5e-3) << r.stop_reason;
  EXPECT_NEAR(r.best[1], 0.8, 5e-3) << r.stop_reason;
  EXPECT_LE(r.history.size(), 30u + 4u);
}

// ------------------------------------------------------------------ the file

namespace {

json linear_scene(std::vector<double> c) {
  json s = {{"kind", "function"}, {"name", "linear"}, {"coefficients", c}, {"seed", 1}};
  for (std::size_t i = 0; i < c.size(); ++i) s["x" + std::to_string(i + 1)] = 0.0;
  return s;
}

json good_file() {
  return {
      {"name", "fit"},
      {"free", json::array({{{"param", "x1"}, {"bounds", {0, 1}}, {"start", 0.2}},
                            {{"param", "x2"}, {"bounds", {0, 1}}}})},
      {"targets",
       json::array(
           {{{"metric", "y"}, {"value", 1.0}, {"sigma", 0.1}, {"scene", linear_scene({1, 2})}},
            {{"metric", "y"}, {"value", 0.5}, {"weight", 4}, {"scene", linear_scene({3, -1})}}})},
      {"method", {{"type", "direct"}, {"algorithm", "bobyqa"}, {"max_evaluations", 50}}}};
}

std::string refusal(const json& file) {
  try {
    parse_calibration_spec(file);
  } catch (const InputError& e) {
    return e.field();
  }
  return "(accepted)";
}

}  // namespace

TEST(CalibrationSpecFile, AGoodFileParses) {
  const auto s = parse_calibration_spec(good_file());
  ASSERT_EQ(s.scenes.size(), 2u);
  EXPECT_EQ(s.targets[0].name, "y[0]");
  EXPECT_EQ(s.targets[1].name, "y[1]");
  EXPECT_DOUBLE_EQ(s.targets[1].scale, 0.5);  // weight 4
  EXPECT_EQ(s.scene_params[0], (std::vector<std::size_t>{0, 1}));
  EXPECT_DOUBLE_EQ(*s.free[0].start, 0.2);

  // A DEM preset base, a contact parameter, and a target with its own preset scene.
  const json dem = {
      {"name", "dem"},
      {"base", {{"preset", "collision"}, {"overrides", {{"target", "plate"}, {"radii_um", {10}}}}}},
      {"free",
       json::array({{{"param", "restitution"}, {"contact", "po/pl"}, {"bounds", {0.2, 0.9}}}})},
      {"targets",
       json::array({{{"metric", "restitution_measured"}, {"value", 0.5}, {"sigma", 0.01}},
                    {{"metric", "roll_start_time_s"},
                     {"value", 1e-3},
                     {"sigma", 1e-5},
                     {"scene", {{"preset", "rolling"}}}}})},
      {"method", {{"type", "direct"}}}};
  const auto d = parse_calibration_spec(dem);
  EXPECT_EQ(d.scenes.size(), 2u);
  EXPECT_EQ(d.free[0].name(), "restitution@po/pl");
}

TEST(CalibrationSpecFile, BadFilesAreRefusedWithTheirField) {
  auto with = [](const std::function<void(json&)>& edit) {
    json f = good_file();
    edit(f);
    return f;
  };
  EXPECT_EQ(refusal(with([](json& f) { f["method"]["algorithm"] = "lbfgs"; })), "method.algorithm");
  EXPECT_EQ(refusal(with([](json& f) { f["free"][1]["bounds"] = {1, 0}; })), "free[1].bounds");
  EXPECT_EQ(refusal(with([](json& f) { f["free"][0]["start"] = 1.5; })), "free[0].start");
  EXPECT_EQ(refusal(with([](json& f) { f["targets"] = json::array(); })), "targets");
  EXPECT_EQ(refusal(with([](json& f) { f["targets"][0]["sigma"] = 0; })), "targets[0].sigma");
  EXPECT_EQ(refusal(with([](json& f) { f["targets"][1]["weight"] = -1; })), "targets[1].weight");
  EXPECT_EQ(refusal(with([](json& f) { f["targets"][0]["weight"] = 1; })), "targets[0]");
  EXPECT_EQ(refusal(with([](json& f) { f["free"][0]["param"] = "x9"; })), "free[0].param");
  EXPECT_EQ(refusal(with([](json& f) { f["free"][0]["param"] = "seed"; })), "free[0].param");
  EXPECT_EQ(refusal(with([](json& f) { f["free"][1]["param"] = "x1"; })), "free[1]");
  EXPECT_EQ(refusal(with([](json& f) { f["free"][0].erase("bounds"); })), "free[0].bounds");
  EXPECT_EQ(refusal(with([](json& f) { f["targets"][0].erase("scene"); })), "targets[0].scene");
  EXPECT_EQ(refusal(with([](json& f) {
              f["targets"][0]["scene"] = {{"preset", "nope"}};
            })),
            "targets[0].scene.preset");
  EXPECT_EQ(
      refusal(with([](json& f) { f["method"]["starts"] = 2, f["method"]["algorithm"] = "crs2"; })),
      "method.starts");
  EXPECT_EQ(refusal(with([](json& f) { f["method"]["surrogate"] = json::object(); })),
            "method.surrogate");
  EXPECT_EQ(refusal(with([](json& f) { f["colour"] = "blue"; })), "colour");

  // A bound outside the scene's range is refused with the scene's own reason.
  json dem = {
      {"name", "dem"},
      {"base", {{"preset", "collision"}}},
      {"free",
       json::array({{{"param", "restitution"}, {"contact", "po/pl"}, {"bounds", {0.2, 1.5}}}})},
      {"targets",
       json::array({{{"metric", "restitution_measured"}, {"value", 0.5}, {"sigma", 0.01}}})},
      {"method", {{"type", "direct"}}}};
  try {
    parse_calibration_spec(dem);
    FAIL() << "accepted a restitution of 1.5";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "free[0].bounds[1]");
    EXPECT_NE(std::string(e.what()).find("[0, 1]"), std::string::npos) << e.what();
  }
  dem["free"][0] = {{"param", "radii_um"}, {"bounds", {5, 20}}};
  EXPECT_NE(refusal(dem), "(accepted)");
  dem["free"][0] = {{"param", "steps_after_stop"}, {"bounds", {5, 20}}};
  dem["base"] = {{"preset", "rolling"}};
  EXPECT_EQ(refusal(dem), "free[0].param");  // an integer field
}
