#pragma once
// Turns on the store for the service's schedulers. A Scheduler owns the runs it finds running in
// its campaign (Scheduler::recover requeues those it cannot adopt, and a local executor adopts
// none), so two schedulers must not run at once on one store: a run that a campaign and a
// calibration share would be requeued under a live worker. The campaign runner and the
// calibration runner take turns, first come first served, one campaign or calibration a turn.
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace ss::api {

class StoreTurn {
 public:
  // Waits for the turn (if `turn` is not null) and gives it back when it goes out of scope.
  class Hold {
   public:
    explicit Hold(StoreTurn* turn) : turn_(turn) {
      if (turn_) turn_->acquire();
    }
    ~Hold() {
      if (turn_) turn_->release();
    }
    Hold(const Hold&) = delete;
    Hold& operator=(const Hold&) = delete;

   private:
    StoreTurn* turn_;
  };

  void acquire() {
    std::unique_lock<std::mutex> lock(mutex_);
    const std::uint64_t ticket = next_ticket_++;
    cv_.wait(lock, [&] { return serving_ == ticket; });
  }
  void release() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++serving_;
    }
    cv_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::uint64_t next_ticket_ = 0;
  std::uint64_t serving_ = 0;
};

}  // namespace ss::api
