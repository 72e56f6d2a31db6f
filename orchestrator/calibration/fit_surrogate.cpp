// The surrogate fit: an initial design (a campaign's points or a fresh Latin hypercube) is
// evaluated by runs, then each round fits one surrogate per target output, proposes the
// minimum of the predicted misfit (confirm) and of a lower confidence bound (explore), and runs
// them, until the confirmed misfit stops improving or the budget is spent.
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <nlopt.hpp>
#include <optional>
#include <stdexcept>

#include "orchestrator/calibration/fit_history.hpp"
#include "orchestrator/calibration/nlopt_algorithms.hpp"
#include "orchestrator/calibration/normalised_box.hpp"
#include "orchestrator/calibration/surrogate_gp.hpp"
#include "engine/util/rng.hpp"
#include "orchestrator/designs/problem.hpp"

namespace ss::calibration {

namespace {

using Point = std::vector<double>;
using Models = std::vector<std::unique_ptr<Surrogate>>;
using WarmStarts = std::vector<std::optional<GaussianProcess::Hyper>>;  // per target

double max_distance(const Point& a, const Point& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::fabs(a[i] - b[i]));
  return d;
}

// Minimises f over [0, 1]^d: DIRECT-L over the box, then the local algorithm from its optimum
// and from each of `local_starts`.
Point minimise(const std::function<double(const Point&)>& f, std::size_t d,
               const std::string& local, const std::vector<Point>& local_starts) {
  using Fn = std::function<double(const Point&)>;
  auto call = [](const Point& u, Point&, void* data) { return (*static_cast<const Fn*>(data))(u); };
  auto run = [&](nlopt::algorithm a, Point u, int maxeval) {
    nlopt::opt opt(a, static_cast<unsigned>(d));
    opt.set_lower_bounds(Point(d, 0.0));
    opt.set_upper_bounds(Point(d, 1.0));
    opt.set_min_objective(call, const_cast<Fn*>(&f));
    opt.set_maxeval(maxeval);
    opt.set_xtol_abs(1e-7);
    double v = 0;
    try {
      opt.optimize(u, v);
    } catch (const std::exception&) {
      v = f(u);  // roundoff limited: keep the point reached
    }
    return std::make_pair(v, u);
  };
  const auto local_alg = is_global_algorithm(local) ? nlopt::LN_BOBYQA : nlopt_algorithm(local);
  auto best = run(nlopt::GN_DIRECT_L, Point(d, 0.5), static_cast<int>(300 * d));
  std::vector<Point> from = {best.second};
  from.insert(from.end(), local_starts.begin(), local_starts.end());
  for (const auto& u : from) {
    auto r = run(local_alg, u, static_cast<int>(200 * d));
    if (r.first < best.first) best = r;
  }
  return best.second;
}

// One model per target output, on the points where every run succeeded. Round `round` seeds
// the Gaussian processes' hyperparameter search; `warm` carries each one's last optimum.
Models fit_models(const FitHistory& h, std::size_t round, WarmStarts& warm) {
  const auto& spec = h.spec();
  const auto& m = spec.method;
  const std::size_t d = h.dim();
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < h.entries().size(); ++i)
    if (std::isfinite(h.entries()[i].misfit) && h.entries()[i].replicate == 0) rows.push_back(i);
  const auto n = static_cast<Eigen::Index>(rows.size());
  const std::size_t needed = m.surrogate.model == "quadratic" ? QuadraticSurface::terms(d) : 2;
  if (rows.size() < needed)
    throw std::runtime_error("the surrogate needs " + std::to_string(needed) +
                             " successful points, only " + std::to_string(rows.size()) +
                             " of the design succeeded");
  Eigen::MatrixXd x(n, static_cast<Eigen::Index>(d));
  for (Eigen::Index i = 0; i < n; ++i)
    for (std::size_t j = 0; j < d; ++j)
      x(i, static_cast<Eigen::Index>(j)) = h.units()[rows[static_cast<std::size_t>(i)]][j];
  Models models;
  for (std::size_t k = 0; k < spec.targets.size(); ++k) {
    Eigen::VectorXd y(n);
    for (Eigen::Index i = 0; i < n; ++i)
      y[i] = h.entries()[rows[static_cast<std::size_t>(i)]].outputs[k];
    if (m.surrogate.model == "quadratic") {
      models.push_back(std::make_unique<QuadraticSurface>(x, y));
    } else {
      auto gp = std::make_unique<GaussianProcess>(
          x, y, m.surrogate.kernel == "matern52" ? Kernel::matern52 : Kernel::squared_exponential,
          m.seed + round, warm[k] ? &*warm[k] : nullptr);
      warm[k] = gp->hyper();
      models.push_back(std::move(gp));
    }
  }
  return models;
}

// Predicted misfit at u (kappa = 0: the mean), or a lower confidence bound that favours
// uncertain regions (kappa > 0).
double predicted_misfit(const CalibrationSpec& spec, const Models& models, const Point& u,
                        double kappa) {
  const Eigen::Map<const Eigen::VectorXd> xu(u.data(), static_cast<Eigen::Index>(u.size()));
  double mean = 0, var = 0;
  for (std::size_t k = 0; k < spec.targets.size(); ++k) {
    const auto p = models[k]->predict(xu);
    const double sc = spec.targets[k].scale;
    const double r = (p.mean - spec.targets[k].value) / sc, v = p.var / (sc * sc);
    mean += r * r + (kappa > 0 ? v : 0);
    var += 4 * r * r * v + 2 * v * v;
  }
  return mean - kappa * std::sqrt(var);
}

// A round's points: the predicted minimum and the bound's minimum where they are new, else a
// uniform random point; cut to the budget left.
std::vector<EvalRequest> propose(const FitHistory& h, const Models& models, Rng& rng,
                                 std::vector<std::string>& phases) {
  const auto& spec = h.spec();
  const std::vector<Point> local_starts = {h.units()[h.best_index()]};
  const auto minimum = [&](double kappa) {
    return minimise([&](const Point& u) { return predicted_misfit(spec, models, u, kappa); },
                    h.dim(), spec.method.algorithm, local_starts);
  };
  const auto u_mean = minimum(0), u_lcb = minimum(2);
  auto is_new = [&](const Point& u, double tol) {
    for (const auto& seen : h.units())
      if (max_distance(seen, u) < tol) return false;
    return true;
  };
  std::vector<Point> batch;
  if (is_new(u_mean, 1e-6)) batch.push_back(u_mean), phases.push_back("confirm");
  if (is_new(u_lcb, 1e-3) && (batch.empty() || max_distance(u_lcb, u_mean) > 1e-3))
    batch.push_back(u_lcb), phases.push_back("explore");
  if (batch.empty()) {
    Point u(h.dim());
    for (auto& v : u) v = rng.uniform();
    batch.push_back(u), phases.push_back("explore");
  }
  const std::size_t room = spec.method.max_evaluations - h.entries().size();
  if (batch.size() > room) batch.resize(room), phases.resize(room);
  std::vector<EvalRequest> requests;
  for (const auto& u : batch) requests.push_back({u, 0});
  return requests;
}

}  // namespace

std::string fit_surrogate(FitHistory& h) {
  const auto& m = h.spec().method;
  const auto& s = m.surrogate;
  auto design = h.options().initial_design;
  if (design.empty()) design = unit_lhs(h.dim(), s.initial_points, m.seed);
  if (design.size() > m.max_evaluations) design.resize(m.max_evaluations);
  h.evaluate(design, "design");

  WarmStarts warm(h.spec().targets.size());
  std::size_t stale = 0, rounds = 0;
  double best = h.best_misfit();
  std::string reason = "max_evaluations reached";
  Rng rng = Rng::for_design(mix64(m.seed) + 5);
  while (h.entries().size() < m.max_evaluations) {
    const Models models = fit_models(h, rounds, warm);
    std::vector<std::string> phases;
    const auto requests = propose(h, models, rng, phases);
    h.evaluate(requests, phases);
    ++rounds;
    const double now_best = h.best_misfit();
    if (std::isfinite(now_best) &&
        (!std::isfinite(best) || now_best < best - std::max(1e-3 * best, 1e-6))) {
      best = now_best;
      stale = 0;
    } else if (++stale >= s.patience) {
      reason = "confirmed misfit stopped improving (" + std::to_string(stale) +
               " rounds without improvement)";
      break;
    }
  }
  return "surrogate (" + s.model + "), " + std::to_string(rounds) + " rounds: " + reason;
}

}  // namespace ss::calibration
