#pragma once
// Answers of the campaign read endpoints (GET /api/campaigns..., no query), kept with the
// store's change stamp and the active campaign they were computed from: a repeated read of
// unchanged data costs a stamp check instead of queries and serialisation. Only 200s are kept.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <unordered_map>

#include "api/http_message.hpp"

namespace ss::api {

class AnswerCache {
 public:
  // What an answer was computed from.
  struct DataKey {
    std::int64_t stamp = 0;   // db::Store::change_stamp()
    std::int64_t active = 0;  // the active campaign
    bool operator==(const DataKey&) const = default;
  };

  // The kept answer for `path` if it was computed from `key`; else compute() (which may
  // throw: nothing is kept then). One computation per path and data at a time: when the data
  // change, the requests in flight wait for the first one's answer instead of all querying
  // the store at once.
  Response answer(const std::string& path, const DataKey& key,
                  const std::function<Response()>& compute);

 private:
  struct Kept {
    DataKey key;
    Response response;
  };
  std::mutex mutex_;
  std::condition_variable cv_;
  std::unordered_map<std::string, Kept> kept_;
  std::unordered_map<std::string, DataKey> in_flight_;
};

}  // namespace ss::api
