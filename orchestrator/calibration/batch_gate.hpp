#pragma once
// The evaluation rendezvous of the direct fit: several NLopt runs, each in its own thread, whose
// objective calls are evaluated together. Each time every optimiser still running waits for a
// value, their points go to the model as one batch, on the thread that calls serve(), so all
// runs start from that one thread and the points of a batch run in parallel.
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <map>
#include <mutex>
#include <vector>

namespace ss::calibration {

class BatchGate {
 public:
  using BatchEvaluator =
      std::function<std::vector<double>(const std::vector<std::vector<double>>&)>;

  explicit BatchGate(std::size_t clients) : active_(clients) {}

  // From optimiser thread `client`: waits for the value at `u`. Throws nlopt::forced_stop (so
  // the optimiser returns) when the batch evaluation failed.
  double request(std::size_t client, const std::vector<double>& u);
  // From an optimiser thread that has finished: the batches no longer wait for it.
  void leave();
  // On the calling thread: evaluates batches until every client has left. Rethrows what
  // `evaluate` throws, once every client has left.
  void serve(const BatchEvaluator& evaluate);

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::size_t active_;
  std::map<std::size_t, std::vector<double>> pending_;
  std::map<std::size_t, double> ready_;
  bool aborted_ = false;
};

}  // namespace ss::calibration
