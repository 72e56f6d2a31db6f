// Api::handle: the token, then the answer cache for campaign reads, then the router; every
// refusal or failure on the way becomes the JSON error with its status.
#include "api/api.hpp"

#include "api/auth.hpp"
#include "api/request_checks.hpp"
#include "api/router.hpp"
#include "engine/util/clock.hpp"

namespace ss::api {

Api::Api(ApiOptions options, db::Store& store, RunnerControl runner)
    : options_(std::move(options)),
      store_(store),
      runner_(std::move(runner)),
      started_at_(unix_seconds()) {}

Response Api::handle(const Request& req) {
  try {
    if (auto refusal = token_refusal(options_.token, req)) return std::move(*refusal);
    Services services{options_, store_, runner_, started_at_};
    const bool cacheable =
        req.method == "GET" && req.query.empty() && req.path.rfind("/api/campaigns", 0) == 0;
    if (!cacheable) return dispatch(services, req);
    // The stamp is read before the answer is computed: data written meanwhile changes the
    // stamp, so the next read recomputes (never the other way round).
    const AnswerCache::DataKey key{store_.change_stamp(),
                                   runner_.active_campaign ? runner_.active_campaign() : 0};
    return cache_.answer(req.path, key, [&] { return dispatch(services, req); });
  } catch (const HttpError& e) {
    return error_response(e.status, e.code, e.message, e.field);
  } catch (const InputError& e) {
    return error_response(422, "invalid_input", e.what(), e.field());
  } catch (const db::DbError& e) {
    if (e.is_busy())
      return error_response(503, "store_busy", std::string("the store is busy: ") + e.what());
    if (e.is_full())
      return error_response(507, "store_full",
                            std::string("the disk under the store is full, nothing was changed; "
                                        "retry once space is freed: ") +
                                e.what());
    return error_response(500, "store_error", e.what());
  } catch (const std::exception& e) {
    return error_response(500, "internal_error", e.what());
  }
}

}  // namespace ss::api
