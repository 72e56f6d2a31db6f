#include "orchestrator/calibrate.hpp"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <map>
#include <mutex>
#include <nlopt.hpp>
#include <set>
#include <thread>

#include "engine/scene.hpp"
#include "orchestrator/campaign_plan.hpp"
#include "orchestrator/design_lhs.hpp"
#include "orchestrator/local_executor.hpp"
#include "orchestrator/sha256.hpp"
#include "orchestrator/surrogate_gp.hpp"

namespace ss::calibration {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

nlopt::algorithm nlopt_algorithm(const std::string& name) {
  if (name == "bobyqa") return nlopt::LN_BOBYQA;
  if (name == "cobyla") return nlopt::LN_COBYLA;
  if (name == "neldermead") return nlopt::LN_NELDERMEAD;
  if (name == "sbplx") return nlopt::LN_SBPLX;
  if (name == "direct_l") return nlopt::GN_DIRECT_L;
  if (name == "crs2") return nlopt::GN_CRS2_LM;
  throw std::invalid_argument("unknown algorithm '" + name + "'");
}

std::string nlopt_reason(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS:
      return "converged";
    case nlopt::STOPVAL_REACHED:
      return "stop value reached";
    case nlopt::FTOL_REACHED:
      return "misfit change below tolerance";
    case nlopt::XTOL_REACHED:
      return "step below xtol";
    case nlopt::MAXEVAL_REACHED:
      return "max_evaluations reached";
    case nlopt::MAXTIME_REACHED:
      return "time limit reached";
    default:
      return "NLopt code " + std::to_string(static_cast<int>(r));
  }
}

std::vector<double> physical(const CalibrationSpec& spec, const std::vector<double>& u) {
  std::vector<double> p(u.size());
  for (std::size_t i = 0; i < u.size(); ++i)
    p[i] = spec.free[i].lo + std::clamp(u[i], 0.0, 1.0) * (spec.free[i].hi - spec.free[i].lo);
  return p;
}

std::vector<double> start_point(const CalibrationSpec& spec) {
  std::vector<double> u;
  for (const auto& f : spec.free) u.push_back(f.start ? (*f.start - f.lo) / (f.hi - f.lo) : 0.5);
  return u;
}

doe::Points unit_lhs(std::size_t dim, std::size_t n, std::uint64_t seed) {
  doe::Problem p;
  for (std::size_t i = 0; i < dim; ++i)
    p.factors.push_back({"u" + std::to_string(i), 0, 1, {}, {}});
  return doe::lhs(p, n, seed);
}

double max_distance(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::fabs(a[i] - b[i]));
  return d;
}

// Several NLopt runs in threads whose objective calls are evaluated together: each time every
// optimiser still running waits for a value, their points go to the model as one batch, on the
// thread that calls serve(), so all runs start from one thread.
class BatchGate {
 public:
  explicit BatchGate(std::size_t clients) : active_(clients) {}

  double request(std::size_t client, const std::vector<double>& u) {
    std::unique_lock lock(mutex_);
    pending_[client] = u;
    cv_.notify_all();
    cv_.wait(lock, [&] { return ready_.count(client) || aborted_; });
    if (aborted_) throw nlopt::forced_stop();
    const double v = ready_[client];
    ready_.erase(client);
    return v;
  }

  void leave() {
    std::lock_guard lock(mutex_);
    --active_;
    cv_.notify_all();
  }

  void serve(
      const std::function<std::vector<double>(const std::vector<std::vector<double>>&)>& evaluate) {
    std::unique_lock lock(mutex_);
    for (;;) {
      cv_.wait(lock,
               [&] { return active_ == 0 || (!pending_.empty() && pending_.size() == active_); });
      if (active_ == 0) return;
      std::vector<std::size_t> clients;
      std::vector<std::vector<double>> points;
      for (auto& [c, u] : pending_) clients.push_back(c), points.push_back(std::move(u));
      pending_.clear();
      lock.unlock();
      std::vector<double> values;
      try {
        values = evaluate(points);
      } catch (...) {
        lock.lock();
        aborted_ = true;
        cv_.notify_all();
        cv_.wait(lock, [&] { return active_ == 0; });
        throw;
      }
      lock.lock();
      for (std::size_t k = 0; k < clients.size(); ++k) ready_[clients[k]] = values[k];
      cv_.notify_all();
    }
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::size_t active_;
  std::map<std::size_t, std::vector<double>> pending_;
  std::map<std::size_t, double> ready_;
  bool aborted_ = false;
};

class Fit {
 public:
  Fit(const CalibrationSpec& spec, TargetModel& model, const CalibrateOptions& options)
      : spec_(spec), model_(model), options_(options), d_(spec.free.size()) {}

  CalibrationResult run() {
    if (spec_.method.type == "direct") {
      fit_direct();
    } else {
      fit_surrogate();
    }
    return analyse();
  }

 private:
  double misfit(const std::vector<double>& y) const {
    double m = 0;
    for (std::size_t k = 0; k < y.size(); ++k) {
      const double r = (y[k] - spec_.targets[k].value) / spec_.targets[k].scale;
      m += r * r;
    }
    return m;  // NaN if any value is NaN
  }

  std::vector<Evaluation> evaluate(const std::vector<EvalRequest>& batch,
                                   const std::vector<std::string>& phases) {
    const auto rows = model_.evaluate(batch);
    std::vector<Evaluation> out;
    for (std::size_t i = 0; i < batch.size(); ++i) {
      Evaluation e;
      e.seq = static_cast<std::int64_t>(result_.history.size());
      e.phase = phases[i];
      e.params = physical(spec_, batch[i].u);
      e.outputs = rows[i];
      e.misfit = misfit(rows[i]);
      e.replicate = batch[i].replicate;
      if (std::isfinite(e.misfit)) worst_ = std::max(worst_, e.misfit);
      units_.push_back(batch[i].u);
      result_.history.push_back(e);
      if (options_.on_evaluation) options_.on_evaluation(e);
      out.push_back(std::move(e));
    }
    return out;
  }

  std::vector<Evaluation> evaluate(const std::vector<std::vector<double>>& points,
                                   const std::string& phase) {
    std::vector<EvalRequest> batch;
    for (const auto& u : points) batch.push_back({u, 0});
    return evaluate(batch, std::vector<std::string>(points.size(), phase));
  }

  // A failed point must not attract an optimiser: it scores worse than every point seen.
  double for_optimiser(double m) const { return std::isfinite(m) ? m : 10 * (worst_ + 1); }

  // Index of the best finite-misfit point of the fit (not the analysis), or npos.
  std::size_t best_index() const {
    std::size_t best = std::string::npos;
    for (std::size_t i = 0; i < result_.history.size(); ++i) {
      const auto& e = result_.history[i];
      if (e.phase == "sensitivity" || e.phase == "replicate" || !std::isfinite(e.misfit)) continue;
      if (best == std::string::npos || e.misfit < result_.history[best].misfit) best = i;
    }
    return best;
  }

  void fit_direct() {
    const auto& m = spec_.method;
    std::vector<std::vector<double>> starts = {start_point(spec_)};
    if (m.starts > 1) {
      for (auto& u : unit_lhs(d_, m.starts - 1, m.seed)) starts.push_back(u);
    }
    const std::size_t budget = std::max<std::size_t>(1, m.max_evaluations / starts.size());
    BatchGate gate(starts.size());
    std::vector<std::string> reasons(starts.size());
    std::vector<std::thread> threads;
    for (std::size_t k = 0; k < starts.size(); ++k) {
      threads.emplace_back([&, k] {
        try {
          nlopt::srand(m.seed + k);  // CRS2's random population; thread-local in NLopt
          nlopt::opt opt(nlopt_algorithm(m.algorithm), static_cast<unsigned>(d_));
          opt.set_lower_bounds(std::vector<double>(d_, 0.0));
          opt.set_upper_bounds(std::vector<double>(d_, 1.0));
          struct Ctx {
            BatchGate* gate;
            std::size_t client;
          } ctx{&gate, k};
          opt.set_min_objective(
              [](const std::vector<double>& u, std::vector<double>&, void* data) {
                auto* c = static_cast<Ctx*>(data);
                return c->gate->request(c->client, u);
              },
              &ctx);
          opt.set_maxeval(static_cast<int>(budget));
          opt.set_xtol_abs(m.xtol);
          if (!is_global_algorithm(m.algorithm)) opt.set_initial_step(0.2);
          std::vector<double> u = starts[k];
          double f = 0;
          reasons[k] = nlopt_reason(opt.optimize(u, f));
        } catch (const nlopt::roundoff_limited&) {
          reasons[k] = "roundoff limited";
        } catch (const std::exception& e) {
          reasons[k] = std::string("stopped: ") + e.what();
        }
        gate.leave();
      });
    }
    try {
      gate.serve([&](const std::vector<std::vector<double>>& points) {
        std::vector<double> values;
        for (const auto& e : evaluate(points, "fit")) values.push_back(for_optimiser(e.misfit));
        return values;
      });
    } catch (...) {
      for (auto& t : threads) t.join();
      throw;
    }
    for (auto& t : threads) t.join();
    result_.stop_reason = m.algorithm + ": " + reasons[0];
    for (std::size_t k = 1; k < reasons.size(); ++k)
      result_.stop_reason += "; start " + std::to_string(k) + ": " + reasons[k];
  }

  // Minimises f over [0, 1]^d: DIRECT-L over the box, then the local algorithm from its
  // optimum and from each of `local_starts`.
  std::vector<double> minimise(const std::function<double(const std::vector<double>&)>& f,
                               const std::vector<std::vector<double>>& local_starts) const {
    using Fn = std::function<double(const std::vector<double>&)>;
    auto call = [](const std::vector<double>& u, std::vector<double>&, void* data) {
      return (*static_cast<const Fn*>(data))(u);
    };
    auto run = [&](nlopt::algorithm a, std::vector<double> u, int maxeval) {
      nlopt::opt opt(a, static_cast<unsigned>(d_));
      opt.set_lower_bounds(std::vector<double>(d_, 0.0));
      opt.set_upper_bounds(std::vector<double>(d_, 1.0));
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
    const std::string& local = spec_.method.algorithm;
    const auto local_alg = is_global_algorithm(local) ? nlopt::LN_BOBYQA : nlopt_algorithm(local);
    auto best = run(nlopt::GN_DIRECT_L, std::vector<double>(d_, 0.5), static_cast<int>(300 * d_));
    std::vector<std::vector<double>> from = {best.second};
    from.insert(from.end(), local_starts.begin(), local_starts.end());
    for (const auto& u : from) {
      auto r = run(local_alg, u, static_cast<int>(200 * d_));
      if (r.first < best.first) best = r;
    }
    return best.second;
  }

  void fit_surrogate() {
    const auto& m = spec_.method;
    const auto& s = m.surrogate;
    auto design = options_.initial_design;
    if (design.empty()) design = unit_lhs(d_, s.initial_points, m.seed);
    if (design.size() > m.max_evaluations) design.resize(m.max_evaluations);
    evaluate(design, "design");

    const std::size_t nt = spec_.targets.size();
    std::vector<GaussianProcess::Hyper> warm(nt);
    std::vector<bool> has_warm(nt, false);
    std::size_t stale = 0, rounds = 0;
    double best = best_index() == std::string::npos ? kNaN : result_.history[best_index()].misfit;
    result_.stop_reason = "max_evaluations reached";
    Rng rng = Rng::for_design(mix64(m.seed) + 5);
    while (result_.history.size() < m.max_evaluations) {
      // One model per target output, on the points where every run succeeded.
      std::vector<std::size_t> rows;
      for (std::size_t i = 0; i < result_.history.size(); ++i)
        if (std::isfinite(result_.history[i].misfit) && result_.history[i].replicate == 0)
          rows.push_back(i);
      const auto n = static_cast<Eigen::Index>(rows.size());
      const std::size_t needed = s.model == "quadratic" ? QuadraticSurface::terms(d_) : 2;
      if (rows.size() < needed)
        throw std::runtime_error("the surrogate needs " + std::to_string(needed) +
                                 " successful points, only " + std::to_string(rows.size()) +
                                 " of the design succeeded");
      Eigen::MatrixXd x(n, static_cast<Eigen::Index>(d_));
      for (Eigen::Index i = 0; i < n; ++i)
        for (std::size_t j = 0; j < d_; ++j)
          x(i, static_cast<Eigen::Index>(j)) = units_[rows[static_cast<std::size_t>(i)]][j];
      std::vector<std::unique_ptr<Surrogate>> models;
      for (std::size_t k = 0; k < nt; ++k) {
        Eigen::VectorXd y(n);
        for (Eigen::Index i = 0; i < n; ++i)
          y[i] = result_.history[rows[static_cast<std::size_t>(i)]].outputs[k];
        if (s.model == "quadratic") {
          models.push_back(std::make_unique<QuadraticSurface>(x, y));
        } else {
          auto gp = std::make_unique<GaussianProcess>(
              x, y, s.kernel == "matern52" ? Kernel::matern52 : Kernel::squared_exponential,
              m.seed + rounds, has_warm[k] ? &warm[k] : nullptr);
          warm[k] = gp->hyper();
          has_warm[k] = true;
          models.push_back(std::move(gp));
        }
      }
      // Predicted misfit (mean), and a lower confidence bound that favours uncertain regions.
      auto predicted = [&](const std::vector<double>& u, double kappa) {
        const Eigen::Map<const Eigen::VectorXd> xu(u.data(), static_cast<Eigen::Index>(d_));
        double mean = 0, var = 0;
        for (std::size_t k = 0; k < nt; ++k) {
          const auto p = models[k]->predict(xu);
          const double sc = spec_.targets[k].scale;
          const double r = (p.mean - spec_.targets[k].value) / sc, v = p.var / (sc * sc);
          mean += r * r + (kappa > 0 ? v : 0);
          var += 4 * r * r * v + 2 * v * v;
        }
        return mean - kappa * std::sqrt(var);
      };
      const auto bi = best_index();
      const std::vector<std::vector<double>> local_starts = {units_[bi]};
      const auto u_mean =
          minimise([&](const std::vector<double>& u) { return predicted(u, 0); }, local_starts);
      const auto u_lcb =
          minimise([&](const std::vector<double>& u) { return predicted(u, 2); }, local_starts);
      auto is_new = [&](const std::vector<double>& u, double tol) {
        for (const auto& seen : units_)
          if (max_distance(seen, u) < tol) return false;
        return true;
      };
      std::vector<std::vector<double>> batch;
      std::vector<std::string> phases;
      if (is_new(u_mean, 1e-6)) batch.push_back(u_mean), phases.push_back("confirm");
      if (is_new(u_lcb, 1e-3) && (batch.empty() || max_distance(u_lcb, u_mean) > 1e-3))
        batch.push_back(u_lcb), phases.push_back("explore");
      if (batch.empty()) {
        std::vector<double> u(d_);
        for (auto& v : u) v = rng.uniform();
        batch.push_back(u), phases.push_back("explore");
      }
      const std::size_t room = m.max_evaluations - result_.history.size();
      if (batch.size() > room) batch.resize(room), phases.resize(room);
      std::vector<EvalRequest> requests;
      for (const auto& u : batch) requests.push_back({u, 0});
      evaluate(requests, phases);
      ++rounds;
      const auto now = best_index();
      const double now_best = now == std::string::npos ? kNaN : result_.history[now].misfit;
      if (std::isfinite(now_best) &&
          (!std::isfinite(best) || now_best < best - std::max(1e-3 * best, 1e-6))) {
        best = now_best;
        stale = 0;
      } else if (++stale >= s.patience) {
        result_.stop_reason = "confirmed misfit stopped improving (" + std::to_string(stale) +
                              " rounds without improvement)";
        break;
      }
    }
    result_.stop_reason = "surrogate (" + s.model + "), " + std::to_string(rounds) +
                          " rounds: " + result_.stop_reason;
  }

  CalibrationResult analyse() {
    const auto bi = best_index();
    if (bi == std::string::npos)
      throw std::runtime_error("every evaluation of the fit failed; see the runs' reasons");
    const std::vector<double> best_u = units_[bi];
    const Evaluation best = result_.history[bi];
    const auto& a = spec_.analysis;
    const std::size_t nt = spec_.targets.size();

    // Central differences (one-sided at a bound) and the replicates, as one batch.
    std::vector<EvalRequest> batch;
    std::vector<std::string> phases;
    std::vector<double> width(d_);
    for (std::size_t i = 0; i < d_; ++i) {
      auto up = best_u, down = best_u;
      up[i] = std::min(1.0, best_u[i] + a.fd_step);
      down[i] = std::max(0.0, best_u[i] - a.fd_step);
      width[i] = up[i] - down[i];
      batch.push_back({up, 0});
      batch.push_back({down, 0});
      phases.insert(phases.end(), 2, "sensitivity");
    }
    for (int k = 1; k <= a.replicates; ++k) {
      batch.push_back({best_u, k});
      phases.push_back("replicate");
    }
    const auto evals = evaluate(batch, phases);

    result_.best = best.params;
    result_.outputs = best.outputs;
    result_.misfit = best.misfit;
    result_.residuals.resize(nt);
    result_.replicate_std.assign(nt, kNaN);
    result_.effective_scale.resize(nt);
    Eigen::VectorXd r(static_cast<Eigen::Index>(nt));
    double noise_norm2 = 0;
    for (std::size_t k = 0; k < nt; ++k) {
      result_.residuals[k] = best.outputs[k] - spec_.targets[k].value;
      double var = 0;
      if (a.replicates > 0) {
        std::vector<double> values = {best.outputs[k]};
        for (std::size_t e = 2 * d_; e < evals.size(); ++e) values.push_back(evals[e].outputs[k]);
        double mean = 0;
        for (double v : values) mean += v;
        mean /= static_cast<double>(values.size());
        for (double v : values) var += (v - mean) * (v - mean);
        var /= static_cast<double>(values.size() - 1);
        if (std::isfinite(var)) {
          result_.replicate_std[k] = std::sqrt(var);
        } else {
          var = 0;
          result_.notes.push_back(spec_.targets[k].name +
                                  ": a replicate run failed; its noise is "
                                  "not in the uncertainty");
        }
      }
      const double sc = spec_.targets[k].scale;
      result_.effective_scale[k] = std::sqrt(sc * sc + var);
      r[static_cast<Eigen::Index>(k)] = result_.residuals[k] / result_.effective_scale[k];
      // A central difference of width w carries sqrt(2 var) / w of noise.
      const double e =
          std::sqrt(2 * var) / std::max(a.fd_step, 1e-12) / 2 / result_.effective_scale[k];
      noise_norm2 += e * e;
    }
    Eigen::MatrixXd jac(static_cast<Eigen::Index>(nt), static_cast<Eigen::Index>(d_));
    Eigen::VectorXd span(static_cast<Eigen::Index>(d_));
    for (std::size_t i = 0; i < d_; ++i) {
      span[static_cast<Eigen::Index>(i)] = spec_.free[i].hi - spec_.free[i].lo;
      bool failed = false;
      for (std::size_t k = 0; k < nt; ++k) {
        const double dy = evals[2 * i].outputs[k] - evals[2 * i + 1].outputs[k];
        double v = dy / width[i] / result_.effective_scale[k];
        if (!std::isfinite(v)) v = 0, failed = true;
        jac(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = v;
      }
      if (failed)
        result_.notes.push_back(spec_.free[i].name() +
                                ": a sensitivity run failed; its column of the Jacobian is taken "
                                "as 0 (reported not identifiable)");
    }
    // Finite-difference noise alone gives singular values near the noise's column norm.
    result_.local =
        analyse_local(jac, r, span, a.identifiability_threshold, 2 * std::sqrt(noise_norm2));
    return std::move(result_);
  }

  const CalibrationSpec& spec_;
  TargetModel& model_;
  const CalibrateOptions& options_;
  std::size_t d_;
  CalibrationResult result_;
  std::vector<std::vector<double>> units_;  // normalised point of each history entry
  double worst_ = 0;
};

}  // namespace

CalibrationResult calibrate(const CalibrationSpec& spec, TargetModel& model,
                            const CalibrateOptions& options) {
  return Fit(spec, model, options).run();
}

json CalibrationResult::to_json(const CalibrationSpec& spec) const {
  const std::size_t d = spec.free.size();
  json j;
  j["status"] = "done";
  j["method"] = {{"type", spec.method.type}, {"algorithm", spec.method.algorithm}};
  json bestj = json::object(), unc = json::object(), ident = json::object(), share = json::object();
  std::vector<std::string> names;
  for (std::size_t i = 0; i < d; ++i) {
    const auto& n = spec.free[i].name();
    names.push_back(n);
    const auto ii = static_cast<Eigen::Index>(i);
    bestj[n] = best[i];
    unc[n] = number_or_null(local.std[ii]);
    ident[n] = static_cast<bool>(local.identifiable[i]);
    share[n] = local.null_share[ii];
  }
  j["best"] = bestj;
  json res = json::object(), outs = json::object(), targets = json::object();
  for (std::size_t k = 0; k < spec.targets.size(); ++k) {
    const auto& t = spec.targets[k];
    res[t.name] = number_or_null(residuals[k]);
    outs[t.name] = number_or_null(outputs[k]);
    json tj = {{"metric", t.metric}, {"value", t.value}};
    if (t.has_sigma) {
      tj["sigma"] = t.scale;
    } else {
      tj["weight"] = 1 / (t.scale * t.scale);
    }
    tj["scene"] = t.scene;
    tj["replicate_std"] = number_or_null(replicate_std[k]);
    tj["effective_sigma"] = effective_scale[k];
    tj["normalised_residual"] = number_or_null(residuals[k] / effective_scale[k]);
    targets[t.name] = tj;
  }
  j["residuals"] = res;
  j["uncertainty"] = unc;
  j["identifiable"] = ident;
  j["evaluations"] = history.size();
  j["misfit"] = number_or_null(misfit);
  j["outputs"] = outs;
  j["targets"] = targets;
  json corr = json::array(), cov = json::array(), dirs = json::array(), sv = json::array();
  for (std::size_t i = 0; i < d; ++i) {
    json crow = json::array(), vrow = json::array(), drow = json::array();
    for (std::size_t k = 0; k < d; ++k) {
      const auto ii = static_cast<Eigen::Index>(i), kk = static_cast<Eigen::Index>(k);
      crow.push_back(number_or_null(local.correlation(ii, kk)));
      vrow.push_back(local.covariance(ii, kk));
      drow.push_back(local.directions(kk, ii));  // direction i, over the parameters
    }
    corr.push_back(crow);
    cov.push_back(vrow);
    dirs.push_back(drow);
    sv.push_back(local.singular_values[static_cast<Eigen::Index>(i)]);
  }
  j["correlation"] = {{"factors", names}, {"matrix", corr}};
  j["covariance"] = {{"factors", names}, {"matrix", cov}};
  j["identifiability"] = {{"singular_values", sv},
                          {"directions", dirs},
                          {"threshold", spec.analysis.identifiability_threshold},
                          {"cutoff", local.cutoff},
                          {"null_share", share},
                          {"null_share_limit", kNullShareLimit}};
  j["chi2"] = local.chi2;
  j["dof"] = local.dof;
  j["variance_factor"] = local.variance_factor;
  j["stop_reason"] = stop_reason;
  j["notes"] = notes;
  json hist = json::array();
  for (const auto& e : history) {
    json p = json::object(), o = json::object();
    for (std::size_t i = 0; i < d; ++i) p[spec.free[i].name()] = e.params[i];
    for (std::size_t k = 0; k < spec.targets.size(); ++k)
      o[spec.targets[k].name] = number_or_null(e.outputs[k]);
    hist.push_back({{"seq", e.seq},
                    {"phase", e.phase},
                    {"params", p},
                    {"outputs", o},
                    {"misfit", number_or_null(e.misfit)},
                    {"replicate", e.replicate}});
  }
  j["history"] = hist;
  return j;
}

// ---------------------------------------------------------------- runs

struct RunModel::Impl {
  db::Store& store;
  const CalibrationSpec& spec;
  std::int64_t campaign_id;
  ExecutionOptions options;
  campaign::LocalExecutor executor;
  std::int64_t next_point = 0;
  struct Outcome {
    db::RunState status = db::RunState::failed;
    std::map<std::string, double> metrics;
  };
  std::map<std::string, Outcome> cache;  // by run hash

  Impl(db::Store& s, const CalibrationSpec& sp, std::int64_t id, ExecutionOptions o)
      : store(s),
        spec(sp),
        campaign_id(id),
        options(std::move(o)),
        executor({options.worker_binary, options.work_dir, options.workers, 1, 5.0}) {
    for (const auto& link : store.campaign_runs(campaign_id))
      next_point = std::max(next_point, link.point_index + 1);
  }

  // A run that ended (in this or any earlier campaign) is taken from the store.
  bool load(const std::string& hash) {
    const auto rec = store.get_run(hash);
    if (!rec) return false;
    const auto st = rec->run.status;
    if (st != db::RunState::done && st != db::RunState::failed && st != db::RunState::unstable)
      return false;
    cache[hash] = {st, rec->metrics};
    return true;
  }

  void check_active() {
    const auto c = store.get_campaign(campaign_id);
    if (!c || c->status == db::CampaignStatus::cancelled)
      throw Interrupted(db::CalibrationStatus::cancelled, "the calibration was cancelled");
    if (options.stop && options.stop->load())
      throw Interrupted(db::CalibrationStatus::queued, "stopped; run it again to resume");
  }
};

RunModel::RunModel(db::Store& store, const CalibrationSpec& spec, std::int64_t campaign_id,
                   ExecutionOptions options)
    : impl_(std::make_unique<Impl>(store, spec, campaign_id, std::move(options))) {}

RunModel::~RunModel() = default;

json RunModel::scene_at(std::size_t s, const std::vector<double>& p, int replicate) const {
  const auto& spec = impl_->spec;
  json scene = spec.scenes[s];
  for (std::size_t i : spec.scene_params[s])
    scene = campaign::apply_factor(std::move(scene), spec.free[i].factor, p[i]);
  if (replicate > 0) scene["replicate"] = scene.value("replicate", std::int64_t{0}) + replicate;
  return scene;
}

std::vector<std::vector<double>> RunModel::evaluate(const std::vector<EvalRequest>& batch) {
  auto& m = *impl_;
  const auto& spec = m.spec;
  m.check_active();
  std::vector<std::vector<std::string>> hashes(batch.size());
  std::vector<db::PointRun> to_run;
  std::set<std::string> queued;
  for (std::size_t r = 0; r < batch.size(); ++r) {
    const auto p = physical(spec, batch[r].u);
    for (std::size_t s = 0; s < spec.scenes.size(); ++s) {
      const json scene = scene_at(s, p, batch[r].replicate);
      const std::string hash = campaign::scene_hash(scene);
      hashes[r].push_back(hash);
      if (m.cache.count(hash) || queued.count(hash) || m.load(hash)) continue;
      try {
        parse_scene(scene);
      } catch (const InputError& e) {
        throw InputError("free", "the parameters " + json(p).dump() +
                                     " make an invalid scene: " + std::string(e.what()));
      }
      db::PointRun pr;
      pr.point_index = m.next_point++;
      pr.replicate_kind = batch[r].replicate > 0 ? campaign::kSameState : campaign::kPointRun;
      pr.replicate_index = batch[r].replicate;
      json factors = json::object();
      for (std::size_t i : spec.scene_params[s]) factors[spec.free[i].name()] = p[i];
      pr.factors_json = factors.dump();
      pr.run_hash = hash;
      pr.scene_json = scene.dump();
      const auto seed = scene.find("seed");
      pr.seed = seed != scene.end() && seed->is_number_unsigned() ? seed->get<std::uint64_t>() : 0;
      to_run.push_back(std::move(pr));
      queued.insert(hash);
    }
  }
  if (!to_run.empty()) {
    try {
      m.store.add_campaign_points(m.campaign_id, to_run);
    } catch (const db::DbError&) {
      m.check_active();  // cancelled meanwhile: say so rather than a database error
      throw;
    }
    campaign::SchedulerOptions so;
    so.max_attempts = spec.limits.max_attempts;
    so.run_timeout_s = spec.limits.run_timeout_s;
    so.poll_s = m.options.poll_s;
    so.store_check_s = m.options.store_check_s;
    so.stop = m.options.stop;
    so.on_progress = m.options.on_progress;
    campaign::Scheduler scheduler(m.store, m.executor, so);
    const auto status = scheduler.run(m.campaign_id);
    if (status == db::CampaignStatus::cancelled)
      throw Interrupted(db::CalibrationStatus::cancelled, "the calibration was cancelled");
    if (status == db::CampaignStatus::running)
      throw Interrupted(db::CalibrationStatus::queued, "stopped; run it again to resume");
    // The calibration goes on: its campaign stays running until the fit ends.
    m.store.set_campaign_status(m.campaign_id, db::CampaignStatus::running);
    for (const auto& pr : to_run)
      if (!m.load(pr.run_hash)) m.cache[pr.run_hash] = {db::RunState::failed, {}};
  }

  std::vector<std::vector<double>> out(batch.size(),
                                       std::vector<double>(spec.targets.size(), kNaN));
  for (std::size_t r = 0; r < batch.size(); ++r) {
    for (std::size_t k = 0; k < spec.targets.size(); ++k) {
      const auto& t = spec.targets[k];
      const auto& o = m.cache.at(hashes[r][t.scene]);
      if (o.status != db::RunState::done) continue;
      const auto it = o.metrics.find(t.metric);
      if (it == o.metrics.end()) {
        std::string known;
        for (const auto& [key, v] : o.metrics) known += (known.empty() ? "" : ", ") + key;
        throw InputError(
            "targets[" + std::to_string(k) + "].metric",
            "the scene's runs report no metric '" + t.metric + "' (they report " + known + ")");
      }
      out[r][k] = it->second;
    }
  }
  return out;
}

std::vector<std::vector<double>> campaign_design(db::Store& store, const CalibrationSpec& spec,
                                                 std::int64_t campaign_id) {
  const std::string field = "method.surrogate.campaign_id";
  if (!store.get_campaign(campaign_id))
    throw InputError(field, "no campaign with id " + std::to_string(campaign_id));
  std::vector<std::vector<double>> out;
  for (const auto& link : store.campaign_runs(campaign_id)) {
    if (link.replicate_kind != campaign::kPointRun) continue;
    const auto f = json::parse(link.factors_json, nullptr, false);
    std::vector<double> u;
    for (const auto& fp : spec.free) {
      const auto it = f.is_object() ? f.find(fp.name()) : f.end();
      if (it == f.end() || !it->is_number()) break;
      const double v = it->get<double>();
      if (v < fp.lo || v > fp.hi) break;
      u.push_back((v - fp.lo) / (fp.hi - fp.lo));
    }
    if (u.size() == spec.free.size() && std::find(out.begin(), out.end(), u) == out.end())
      out.push_back(std::move(u));
  }
  if (out.empty()) {
    std::string names;
    for (const auto& fp : spec.free) names += (names.empty() ? "" : ", ") + fp.name();
    throw InputError(field, "campaign " + std::to_string(campaign_id) +
                                " has no point that sets every free parameter (" + names +
                                ") within its bounds");
  }
  return out;
}

// ---------------------------------------------------------------- store-level API

Submitted submit_calibration(db::Store& store, const CalibrationSpec& spec) {
  if (spec.method.surrogate.campaign_id && spec.method.type == "surrogate")
    campaign_design(store, spec, *spec.method.surrogate.campaign_id);
  for (const auto& c : store.list_calibrations()) {
    if (c.name != spec.name || c.status == db::CalibrationStatus::cancelled) continue;
    const auto stored = json::parse(c.spec_json, nullptr, false);
    if (!stored.is_discarded() && campaign::sha256_hex(stored.dump()) == spec.spec_hash)
      return {c.id, true};
  }
  return {store.create_calibration(spec.name, spec.source.dump()), false};
}

db::CalibrationStatus run_calibration(db::Store& store, std::int64_t id,
                                      const CalibrationSpec& spec, ExecutionOptions options,
                                      CalibrationResult* out) {
  auto cal = store.get_calibration(id);
  if (!cal) throw InputError("id", "no calibration with id " + std::to_string(id));
  if (cal->status == db::CalibrationStatus::done || cal->status == db::CalibrationStatus::cancelled)
    return cal->status;
  std::int64_t campaign_id = 0;
  if (cal->campaign_id) {
    campaign_id = *cal->campaign_id;
  } else {
    const json cspec = {{"calibration_id", id}, {"name", spec.name}};
    campaign_id = store.create_campaign("calibration " + std::to_string(id) + ": " + spec.name,
                                        cspec.dump(), {});
    store.set_calibration_campaign(id, campaign_id);
  }
  const auto campaign = store.get_campaign(campaign_id);
  if (campaign->status == db::CampaignStatus::cancelled) {
    store.set_calibration_status(id, db::CalibrationStatus::cancelled,
                                 "its campaign was cancelled");
    return db::CalibrationStatus::cancelled;
  }
  store.set_campaign_status(campaign_id, db::CampaignStatus::running);
  store.set_calibration_status(id, db::CalibrationStatus::running);
  auto finish_campaign = [&] {
    const auto c = store.get_campaign(campaign_id);
    if (!c || c->status == db::CampaignStatus::cancelled) return;
    const auto p = store.campaign_progress(campaign_id);
    if (p.finished())
      store.set_campaign_status(
          campaign_id, p.failed > 0 ? db::CampaignStatus::failed : db::CampaignStatus::done);
  };
  try {
    RunModel model(store, spec, campaign_id, std::move(options));
    CalibrateOptions co;
    if (spec.method.type == "surrogate" && spec.method.surrogate.campaign_id)
      co.initial_design = campaign_design(store, spec, *spec.method.surrogate.campaign_id);
    co.on_evaluation = [&](const Evaluation& e) {
      db::CalibrationEvaluation row;
      row.seq = e.seq;
      row.phase = e.phase;
      json p = json::object(), o = json::object();
      for (std::size_t i = 0; i < spec.free.size(); ++i) p[spec.free[i].name()] = e.params[i];
      for (std::size_t k = 0; k < spec.targets.size(); ++k)
        o[spec.targets[k].name] = number_or_null(e.outputs[k]);
      row.params_json = p.dump();
      row.outputs_json = o.dump();
      if (std::isfinite(e.misfit)) row.misfit = e.misfit;
      store.record_calibration_evaluation(id, row);
    };
    CalibrationResult result = calibrate(spec, model, co);
    json j = result.to_json(spec);
    j["id"] = id;
    finish_campaign();
    const auto now = store.get_calibration(id);
    if (now && now->status == db::CalibrationStatus::cancelled) return now->status;
    store.set_calibration_status(id, db::CalibrationStatus::done, result.stop_reason, j.dump());
    if (out) *out = std::move(result);
    return db::CalibrationStatus::done;
  } catch (const Interrupted& e) {
    if (e.status() == db::CalibrationStatus::queued) {
      store.set_calibration_status(id, e.status(), e.what());
    } else {
      store.set_calibration_status(id, db::CalibrationStatus::cancelled, e.what());
    }
    return e.status();
  } catch (const std::exception& e) {
    finish_campaign();
    store.set_calibration_status(id, db::CalibrationStatus::failed, e.what());
    throw;
  }
}

json calibration_json(db::Store& store, std::int64_t id, bool with_history) {
  const auto c = store.get_calibration(id);
  if (!c) throw InputError("id", "no calibration with id " + std::to_string(id));
  const auto evals = store.calibration_evaluations(id);
  double best = kNaN;
  for (const auto& e : evals)
    if (e.misfit && (!std::isfinite(best) || *e.misfit < best)) best = *e.misfit;
  json j = {{"id", c->id},
            {"name", c->name},
            {"status", std::string(db::to_string(c->status))},
            {"reason", c->reason},
            {"created_at", c->created_at},
            {"updated_at", c->updated_at},
            {"evaluations", evals.size()},
            {"best_misfit", number_or_null(best)}};
  j["campaign_id"] = c->campaign_id ? json(*c->campaign_id) : json(nullptr);
  j["result"] = c->result_json ? json::parse(*c->result_json) : json(nullptr);
  if (with_history) {
    j["spec"] = json::parse(c->spec_json);
    json h = json::array();
    for (const auto& e : evals) {
      h.push_back({{"seq", e.seq},
                   {"phase", e.phase},
                   {"params", json::parse(e.params_json)},
                   {"outputs", json::parse(e.outputs_json)},
                   {"misfit", e.misfit ? json(*e.misfit) : json(nullptr)}});
    }
    j["history"] = h;
  }
  return j;
}

json list_calibrations_json(db::Store& store) {
  json all = json::array();
  for (const auto& c : store.list_calibrations()) {
    json j = calibration_json(store, c.id, false);
    j.erase("result");  // a listing stays small; GET one calibration for its result
    all.push_back(j);
  }
  return all;
}

bool cancel_calibration(db::Store& store, std::int64_t id) {
  const auto c = store.get_calibration(id);
  if (!c) throw InputError("id", "no calibration with id " + std::to_string(id));
  if (c->status == db::CalibrationStatus::done || c->status == db::CalibrationStatus::failed ||
      c->status == db::CalibrationStatus::cancelled)
    return false;
  store.set_calibration_status(id, db::CalibrationStatus::cancelled, "cancelled");
  if (c->campaign_id) {
    const auto camp = store.get_campaign(*c->campaign_id);
    if (camp && camp->status != db::CampaignStatus::cancelled) {
      if (camp->status == db::CampaignStatus::done || camp->status == db::CampaignStatus::failed)
        store.set_campaign_status(*c->campaign_id, db::CampaignStatus::running);
      store.cancel_campaign(*c->campaign_id);
    }
  }
  return true;
}

std::optional<std::int64_t> calibration_of_campaign(const db::Campaign& c) {
  const auto spec = json::parse(c.spec_json, nullptr, false);
  if (!spec.is_object()) return std::nullopt;
  const auto it = spec.find("calibration_id");
  if (it == spec.end() || !it->is_number_integer()) return std::nullopt;
  return it->get<std::int64_t>();
}

}  // namespace ss::calibration
