#pragma once
// For the store's implementation files only (db/store*.cpp): the row readers, existence checks
// and the operation guard they share. Every SQL statement still lives in db/.
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "db/sqlite.hpp"
#include "db/store.hpp"

namespace ss::db {

// Locks the Store and prefixes any DbError with the operation's name, so a message from deep
// inside (a constraint, a busy lock) still says which call failed.
template <class F>
auto guarded(std::mutex& mutex, std::string_view operation, F&& body) {
  std::lock_guard lock(mutex);
  try {
    return body();
  } catch (const DbError& e) {
    throw DbError(std::string(operation) + ": " + e.what(), e.code());
  }
}

inline std::string id_text(std::int64_t id) { return std::to_string(id); }

// Columns read by read_run(), in this order.
inline constexpr const char* kSelectRun =
    "SELECT hash, scene_json, seed, status, attempts, worker_pid, started_at, ended_at, reason, "
    "wall_time_s FROM runs WHERE hash = ?";

inline Run read_run(const Statement& s) {
  Run r;
  r.hash = s.text_at(0);
  r.scene_json = s.text_at(1);
  r.seed = static_cast<std::uint64_t>(s.int64_at(2));
  r.status = parse_run_state(s.text_at(3));
  r.attempts = static_cast<int>(s.int64_at(4));
  r.worker_pid = s.optional_int64_at(5);
  r.started_at = s.optional_double_at(6);
  r.ended_at = s.optional_double_at(7);
  r.reason = s.text_at(8);
  r.wall_time_s = s.optional_double_at(9);
  return r;
}

inline std::optional<Run> load_run(Connection& conn, std::string_view hash) {
  auto s = conn.prepare(kSelectRun);
  s.bind_all(hash);
  if (!s.step()) return std::nullopt;
  return read_run(s);
}

inline Campaign read_campaign(const Statement& s) {
  Campaign c;
  c.id = s.int64_at(0);
  c.name = s.text_at(1);
  c.spec_json = s.text_at(2);
  c.status = parse_campaign_status(s.text_at(3));
  c.created_at = s.double_at(4);
  c.updated_at = s.double_at(5);
  return c;
}

inline CampaignStatus require_campaign(Connection& conn, std::int64_t id) {
  auto s = conn.prepare("SELECT status FROM campaigns WHERE id = ?");
  s.bind_all(id);
  if (!s.step()) throw DbError("no campaign with id " + id_text(id));
  return parse_campaign_status(s.text_at(0));
}

// The run's status, or DbError if the hash is unknown.
inline RunState require_run_state(Connection& conn, std::string_view hash,
                                  int* attempts = nullptr) {
  auto s = conn.prepare("SELECT status, attempts FROM runs WHERE hash = ?");
  s.bind_all(hash);
  if (!s.step()) throw DbError("no run with hash '" + std::string(hash) + "'");
  if (attempts) *attempts = static_cast<int>(s.int64_at(1));
  return parse_run_state(s.text_at(0));
}

// Whether a campaign that is not cancelled still links the run: only then may it be queued.
inline bool wanted_by_active_campaign(Connection& conn, std::string_view hash) {
  auto s = conn.prepare(
      "SELECT EXISTS (SELECT 1 FROM campaign_runs cr JOIN campaigns c ON c.id = cr.campaign_id "
      "WHERE cr.run_hash = ? AND c.status <> 'cancelled')");
  s.bind_all(hash);
  s.step();
  return s.int64_at(0) != 0;
}

}  // namespace ss::db
