// The rendezvous between the direct fit's optimiser threads and the batch evaluator.
#include "orchestrator/calibration/batch_gate.hpp"

#include <nlopt.hpp>

namespace ss::calibration {

double BatchGate::request(std::size_t client, const std::vector<double>& u) {
  std::unique_lock lock(mutex_);
  pending_[client] = u;
  cv_.notify_all();
  cv_.wait(lock, [&] { return ready_.count(client) || aborted_; });
  if (aborted_) throw nlopt::forced_stop();
  const double v = ready_[client];
  ready_.erase(client);
  return v;
}

void BatchGate::leave() {
  std::lock_guard lock(mutex_);
  --active_;
  cv_.notify_all();
}

void BatchGate::serve(const BatchEvaluator& evaluate) {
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

}  // namespace ss::calibration
