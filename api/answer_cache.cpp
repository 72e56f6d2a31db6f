// The answer cache of api/answer_cache.hpp.
#include "api/answer_cache.hpp"

namespace ss::api {

namespace {
constexpr std::size_t kMaxKept = 1024;  // paths; past it the cache starts again empty
}

Response AnswerCache::answer(const std::string& path, const DataKey& key,
                             const std::function<Response()>& compute) {
  {
    std::unique_lock lock(mutex_);
    for (;;) {
      const auto it = kept_.find(path);
      if (it != kept_.end() && it->second.key == key) return it->second.response;
      const auto f = in_flight_.find(path);
      if (f == in_flight_.end() || !(f->second == key)) break;  // none, or other data: compute
      cv_.wait(lock);  // the same data are being answered: wait for that answer
    }
    in_flight_[path] = key;
  }
  Response r;
  try {
    r = compute();
  } catch (...) {
    std::lock_guard lock(mutex_);
    in_flight_.erase(path);
    cv_.notify_all();
    throw;
  }
  {
    std::lock_guard lock(mutex_);
    const auto f = in_flight_.find(path);
    if (f != in_flight_.end() && f->second == key) in_flight_.erase(f);
    if (r.status == 200) {
      if (kept_.size() >= kMaxKept) kept_.clear();
      kept_[path] = Kept{key, r};
    } else {
      kept_.erase(path);
    }
  }
  cv_.notify_all();
  return r;
}

}  // namespace ss::api
