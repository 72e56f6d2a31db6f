// The direct fit: NLopt drives the runs. Several starts (the spec's start point, then a Latin
// hypercube) run side by side, each optimiser in its own thread; a BatchGate gathers their
// objective calls so the points of one round are evaluated as one batch.
#include <algorithm>
#include <nlopt.hpp>
#include <thread>

#include "orchestrator/calibration/batch_gate.hpp"
#include "orchestrator/calibration/fit_history.hpp"
#include "orchestrator/calibration/nlopt_algorithms.hpp"
#include "orchestrator/calibration/normalised_box.hpp"

namespace ss::calibration {

namespace {

// One optimiser from `start`, its objective served by `gate` as `client`; its stop reason.
std::string optimise_from(const MethodSpec& m, std::size_t dim, std::vector<double> start,
                          std::size_t budget, BatchGate& gate, std::size_t client) {
  try {
    nlopt::srand(m.seed + client);  // CRS2's random population; thread-local in NLopt
    nlopt::opt opt(nlopt_algorithm(m.algorithm), static_cast<unsigned>(dim));
    opt.set_lower_bounds(std::vector<double>(dim, 0.0));
    opt.set_upper_bounds(std::vector<double>(dim, 1.0));
    struct Ctx {
      BatchGate* gate;
      std::size_t client;
    } ctx{&gate, client};
    opt.set_min_objective(
        [](const std::vector<double>& u, std::vector<double>&, void* data) {
          auto* c = static_cast<Ctx*>(data);
          return c->gate->request(c->client, u);
        },
        &ctx);
    opt.set_maxeval(static_cast<int>(budget));
    opt.set_xtol_abs(m.xtol);
    if (!is_global_algorithm(m.algorithm)) opt.set_initial_step(0.2);
    double f = 0;
    return nlopt_reason(opt.optimize(start, f));
  } catch (const nlopt::roundoff_limited&) {
    return "roundoff limited";
  } catch (const std::exception& e) {
    return std::string("stopped: ") + e.what();
  }
}

}  // namespace

std::string fit_direct(FitHistory& history) {
  const auto& m = history.spec().method;
  const std::size_t dim = history.dim();
  std::vector<std::vector<double>> starts = {start_point(history.spec())};
  if (m.starts > 1) {
    for (auto& u : unit_lhs(dim, m.starts - 1, m.seed)) starts.push_back(u);
  }
  const std::size_t budget = std::max<std::size_t>(1, m.max_evaluations / starts.size());
  BatchGate gate(starts.size());
  std::vector<std::string> reasons(starts.size());
  std::vector<std::thread> threads;
  for (std::size_t k = 0; k < starts.size(); ++k) {
    threads.emplace_back([&, k] {
      reasons[k] = optimise_from(m, dim, starts[k], budget, gate, k);
      gate.leave();
    });
  }
  try {
    gate.serve([&](const std::vector<std::vector<double>>& points) {
      std::vector<double> values;
      for (const auto& e : history.evaluate(points, "fit"))
        values.push_back(history.for_optimiser(e.misfit));
      return values;
    });
  } catch (...) {
    for (auto& t : threads) t.join();
    throw;
  }
  for (auto& t : threads) t.join();
  std::string reason = m.algorithm + ": " + reasons[0];
  for (std::size_t k = 1; k < reasons.size(); ++k)
    reason += "; start " + std::to_string(k) + ": " + reasons[k];
  return reason;
}

}  // namespace ss::calibration
