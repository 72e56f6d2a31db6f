// The store: status names, opening (WAL, migrations), campaigns and events. Runs are in
// store_runs.cpp, calibrations in store_calibrations.cpp.
#include "db/store.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>
#include <utility>

#include "db/schema.hpp"
#include "db/store_rows.hpp"
#include "engine/util/clock.hpp"
#include "engine/util/hex.hpp"

namespace ss::db {

namespace {

constexpr std::array<std::pair<RunState, std::string_view>, 6> kRunStateNames = {{
    {RunState::queued, "queued"},
    {RunState::running, "running"},
    {RunState::done, "done"},
    {RunState::failed, "failed"},
    {RunState::cancelled, "cancelled"},
    {RunState::unstable, "unstable"},
}};

constexpr std::array<std::pair<CampaignStatus, std::string_view>, 5> kCampaignStatusNames = {{
    {CampaignStatus::queued, "queued"},
    {CampaignStatus::running, "running"},
    {CampaignStatus::done, "done"},
    {CampaignStatus::failed, "failed"},
    {CampaignStatus::cancelled, "cancelled"},
}};

bool same_json(const std::string& a, const std::string& b) {
  if (a == b) return true;
  const auto ja = nlohmann::json::parse(a, nullptr, false);
  const auto jb = nlohmann::json::parse(b, nullptr, false);
  return !ja.is_discarded() && !jb.is_discarded() && ja == jb;
}

}  // namespace

std::string_view to_string(RunState status) {
  for (const auto& [value, name] : kRunStateNames) {
    if (value == status) return name;
  }
  throw DbError("invalid RunState value " + std::to_string(static_cast<int>(status)));
}

std::string_view to_string(CampaignStatus status) {
  for (const auto& [value, name] : kCampaignStatusNames) {
    if (value == status) return name;
  }
  throw DbError("invalid CampaignStatus value " + std::to_string(static_cast<int>(status)));
}

RunState parse_run_state(std::string_view text) {
  for (const auto& [value, name] : kRunStateNames) {
    if (name == text) return value;
  }
  throw DbError("unknown run status '" + std::string(text) +
                "' (expected queued, running, done, failed, cancelled or unstable)");
}

CampaignStatus parse_campaign_status(std::string_view text) {
  for (const auto& [value, name] : kCampaignStatusNames) {
    if (name == text) return value;
  }
  throw DbError("unknown campaign status '" + std::string(text) +
                "' (expected queued, running, done, failed or cancelled)");
}

// ---------------------------------------------------------------- opening

namespace {

// PRAGMA journal_mode = WAL on a file still in rollback mode (a new database) reads page 1 and
// then upgrades to an exclusive lock. SQLite does not call the busy handler for an upgrade from
// a read lock (waiting there could deadlock), so while another connection holds a write lock
// on the file, above all a second process switching the same new file at the same moment,
// the pragma fails at once with SQLITE_BUSY whatever the busy timeout. It is retried here,
// with growing pauses, until the timeout; the retry finds the file in WAL mode or the lock
// gone. Returns the mode SQLite reports.
std::string switch_to_wal(Connection& conn, int timeout_ms) {
  using namespace std::chrono;
  const auto deadline = steady_clock::now() + milliseconds(timeout_ms);
  auto pause = microseconds(200);
  for (;;) {
    try {
      auto s = conn.prepare("PRAGMA journal_mode = WAL");
      return s.step() ? s.text_at(0) : std::string();
    } catch (const DbError& e) {
      if (!e.is_busy() || steady_clock::now() + pause > deadline) throw;
    }
    std::this_thread::sleep_for(pause);
    pause = std::min<microseconds>(pause * 2, milliseconds(50));
  }
}

}  // namespace

Store::Store(const std::string& path, StoreOptions options)
    : busy_timeout_ms_(options.busy_timeout_ms), conn_(path) {
  try {
    conn_.set_busy_timeout(options.busy_timeout_ms);
    conn_.exec("PRAGMA foreign_keys = ON");
    {
      auto s = conn_.prepare("PRAGMA foreign_keys");
      if (!s.step() || s.int64_at(0) != 1) throw DbError("this SQLite cannot enforce foreign keys");
    }
    {
      // WAL lets readers (the API) run while one writer commits, and survives a kill at any
      // point. The mode is stored in the file, so this is a no-op after the first open.
      const std::string mode = switch_to_wal(conn_, options.busy_timeout_ms);
      if (mode != "wal") {
        throw DbError("cannot use WAL journal mode (got '" + mode +
                      "'); is the file on a network file system?");
      }
    }
    // FULL: fsync the WAL at every commit. NORMAL is also crash-consistent in WAL mode but may
    // lose the last commits on power loss; a result costs minutes of DEM time and commits are
    // a few per second at most, so the fsync is cheap insurance.
    conn_.exec("PRAGMA synchronous = FULL");
    migrate(conn_, schema_migrations());
  } catch (const DbError& e) {
    throw DbError("opening database '" + path + "': " + e.what(), e.code());
  }
}

int Store::schema_version() { return latest_schema_version(); }

// ---------------------------------------------------------------- campaigns

// Inserts the points' new runs and links them to the campaign; the caller holds a transaction.
void Store::insert_points(std::int64_t id, const std::vector<PointRun>& points) {
  // Checked here as well as by the schema, for a message that names the point.
  for (size_t i = 0; i < points.size(); ++i) {
    if (!is_lowercase_hex(points[i].run_hash)) {
      throw DbError("point " + std::to_string(i) + ": run_hash '" + points[i].run_hash +
                    "' is not a lowercase hex string of 1 to 128 characters");
    }
  }
  auto insert_run = conn_.prepare(
      "INSERT INTO runs (hash, scene_json, seed, status, attempts) VALUES (?, ?, ?, 'queued', 0) "
      "ON CONFLICT (hash) DO NOTHING");
  auto find_run = conn_.prepare("SELECT scene_json, seed, status FROM runs WHERE hash = ?");
  auto revive_run = conn_.prepare(
      "UPDATE runs SET status = 'queued', attempts = 0, worker_pid = NULL, started_at = NULL, "
      "ended_at = NULL, reason = '', wall_time_s = NULL WHERE hash = ? AND status = 'cancelled'");
  auto insert_link = conn_.prepare(
      "INSERT INTO campaign_runs (campaign_id, point_index, replicate_kind, replicate_index, "
      "factors_json, run_hash) VALUES (?, ?, ?, ?, ?, ?)");

  for (size_t i = 0; i < points.size(); ++i) {
    const PointRun& p = points[i];
    try {
      insert_run.bind_all(p.run_hash, p.scene_json, p.seed).run();
      const bool is_new = conn_.changes() == 1;
      insert_run.reset();
      if (!is_new) {
        // Known hash: reuse the run, after checking it is the same run.
        find_run.bind_all(p.run_hash);
        find_run.step();
        const bool same = same_json(find_run.text_at(0), p.scene_json) &&
                          static_cast<std::uint64_t>(find_run.int64_at(1)) == p.seed;
        const auto status = parse_run_state(find_run.text_at(2));
        find_run.reset();
        if (!same) {
          throw DbError("run " + p.run_hash +
                        " is already stored with a different scene or seed (hash collision "
                        "or a hash not computed from the resolved scene)");
        }
        if (status == RunState::cancelled) revive_run.bind_all(p.run_hash).run();
        revive_run.reset();
      }
      insert_link
          .bind_all(id, p.point_index, p.replicate_kind, p.replicate_index, p.factors_json,
                    p.run_hash)
          .run();
      insert_link.reset();
    } catch (const DbError& e) {
      throw DbError("point " + std::to_string(i) + " (point_index " +
                        std::to_string(p.point_index) + ", replicate " + p.replicate_kind + " " +
                        std::to_string(p.replicate_index) + "): " + e.what(),
                    e.code());
    }
  }
}

std::int64_t Store::create_campaign(std::string_view name, std::string_view spec_json,
                                    const std::vector<PointRun>& points) {
  return guarded(mutex_, "create_campaign", [&] {
    Transaction tx(conn_);
    const double now = unix_seconds();
    auto insert_campaign = conn_.prepare(
        "INSERT INTO campaigns (name, spec_json, status, created_at, updated_at) "
        "VALUES (?, ?, 'queued', ?, ?)");
    insert_campaign.bind_all(name, spec_json, now, now).run();
    const std::int64_t id = conn_.last_insert_rowid();
    insert_points(id, points);
    tx.commit();
    return id;
  });
}

void Store::add_campaign_points(std::int64_t campaign_id, const std::vector<PointRun>& points) {
  guarded(mutex_, "add_campaign_points", [&] {
    Transaction tx(conn_);
    if (require_campaign(conn_, campaign_id) == CampaignStatus::cancelled)
      throw DbError("campaign " + id_text(campaign_id) + " is cancelled; it takes no new points");
    insert_points(campaign_id, points);
    auto touch = conn_.prepare("UPDATE campaigns SET updated_at = ? WHERE id = ?");
    touch.bind_all(unix_seconds(), campaign_id).run();
    tx.commit();
  });
}

std::optional<Campaign> Store::get_campaign(std::int64_t id) {
  return guarded(mutex_, "get_campaign", [&]() -> std::optional<Campaign> {
    auto s = conn_.prepare(
        "SELECT id, name, spec_json, status, created_at, updated_at FROM campaigns WHERE id = ?");
    s.bind_all(id);
    if (!s.step()) return std::nullopt;
    return read_campaign(s);
  });
}

std::int64_t Store::change_stamp() {
  // On a connection of its own, opened at the first call: a reader that only checks the stamp
  // (the API's answer cache, on every request) never waits for another thread's queries on the
  // main connection. Its data_version moves with every commit of every other connection, this
  // Store's main one included.
  return guarded(stamp_mutex_, "change_stamp", [&] {
    if (!stamp_conn_) {
      stamp_conn_.emplace(conn_.path());
      stamp_conn_->set_busy_timeout(busy_timeout_ms_);
    }
    auto s = stamp_conn_->prepare("PRAGMA data_version");
    return s.step() ? s.int64_at(0) : std::int64_t{-1};
  });
}

std::vector<Campaign> Store::list_campaigns() {
  return guarded(mutex_, "list_campaigns", [&] {
    auto s = conn_.prepare(
        "SELECT id, name, spec_json, status, created_at, updated_at FROM campaigns "
        "ORDER BY id DESC");
    std::vector<Campaign> out;
    while (s.step()) out.push_back(read_campaign(s));
    return out;
  });
}

void Store::set_campaign_status(std::int64_t id, CampaignStatus status) {
  guarded(mutex_, "set_campaign_status", [&] {
    if (status == CampaignStatus::cancelled) {
      throw DbError("use cancel_campaign() to cancel campaign " + id_text(id) +
                    ": it also cancels the campaign's queued runs");
    }
    Transaction tx(conn_);
    if (require_campaign(conn_, id) == CampaignStatus::cancelled) {
      throw DbError("campaign " + id_text(id) + " is cancelled; its status can no longer change");
    }
    auto s = conn_.prepare("UPDATE campaigns SET status = ?, updated_at = ? WHERE id = ?");
    s.bind_all(to_string(status), unix_seconds(), id).run();
    tx.commit();
  });
}

CampaignProgress Store::campaign_progress(std::int64_t campaign_id) {
  return guarded(mutex_, "campaign_progress", [&] {
    Transaction tx(conn_, Transaction::Kind::deferred);  // one snapshot for both reads
    require_campaign(conn_, campaign_id);
    auto s = conn_.prepare(
        "SELECT count(*), "
        "count(*) FILTER (WHERE r.status = 'queued'), "
        "count(*) FILTER (WHERE r.status = 'running'), "
        "count(*) FILTER (WHERE r.status = 'done'), "
        "count(*) FILTER (WHERE r.status = 'failed'), "
        "count(*) FILTER (WHERE r.status = 'cancelled'), "
        "count(*) FILTER (WHERE r.status = 'unstable') "
        "FROM campaign_runs cr JOIN runs r ON r.hash = cr.run_hash WHERE cr.campaign_id = ?");
    s.bind_all(campaign_id);
    s.step();
    CampaignProgress p;
    p.total = s.int64_at(0);
    p.queued = s.int64_at(1);
    p.running = s.int64_at(2);
    p.done = s.int64_at(3);
    p.failed = s.int64_at(4);
    p.cancelled = s.int64_at(5);
    p.unstable = s.int64_at(6);
    return p;
  });
}

std::vector<CampaignRun> Store::campaign_runs(std::int64_t campaign_id) {
  return guarded(mutex_, "campaign_runs", [&] {
    Transaction tx(conn_, Transaction::Kind::deferred);
    require_campaign(conn_, campaign_id);
    auto s = conn_.prepare(
        "SELECT cr.point_index, cr.replicate_kind, cr.replicate_index, cr.factors_json, "
        "cr.run_hash, r.status, r.attempts FROM campaign_runs cr JOIN runs r ON r.hash = "
        "cr.run_hash WHERE cr.campaign_id = ? "
        "ORDER BY cr.point_index, cr.replicate_kind, cr.replicate_index");
    s.bind_all(campaign_id);
    std::vector<CampaignRun> out;
    while (s.step()) {
      CampaignRun row;
      row.point_index = s.int64_at(0);
      row.replicate_kind = s.text_at(1);
      row.replicate_index = s.int64_at(2);
      row.factors_json = s.text_at(3);
      row.run_hash = s.text_at(4);
      row.status = parse_run_state(s.text_at(5));
      row.attempts = static_cast<int>(s.int64_at(6));
      out.push_back(std::move(row));
    }
    return out;
  });
}

std::int64_t Store::cancel_campaign(std::int64_t campaign_id) {
  return guarded(mutex_, "cancel_campaign", [&]() -> std::int64_t {
    Transaction tx(conn_);
    const CampaignStatus status = require_campaign(conn_, campaign_id);
    if (status == CampaignStatus::cancelled) return 0;  // idempotent
    if (status == CampaignStatus::done || status == CampaignStatus::failed) {
      throw DbError("campaign " + id_text(campaign_id) + " is " + std::string(to_string(status)) +
                    "; only queued or running campaigns can be cancelled");
    }
    const double now = unix_seconds();
    auto mark =
        conn_.prepare("UPDATE campaigns SET status = 'cancelled', updated_at = ? WHERE id = ?");
    mark.bind_all(now, campaign_id).run();
    // The campaign is already marked, so "no non-cancelled campaign links it" covers both
    // this campaign and every other one.
    auto cancel_runs = conn_.prepare(
        "UPDATE runs SET status = 'cancelled', ended_at = ?, reason = ? "
        "WHERE status = 'queued' "
        "AND hash IN (SELECT run_hash FROM campaign_runs WHERE campaign_id = ?) "
        "AND NOT EXISTS (SELECT 1 FROM campaign_runs cr JOIN campaigns c ON c.id = cr.campaign_id "
        "WHERE cr.run_hash = runs.hash AND c.status <> 'cancelled')");
    cancel_runs.bind_all(now, "campaign " + id_text(campaign_id) + " cancelled", campaign_id).run();
    const std::int64_t cancelled = conn_.changes();
    tx.commit();
    return cancelled;
  });
}

// ---------------------------------------------------------------- events

std::int64_t Store::add_event(std::string_view kind, std::string_view message,
                              std::optional<std::int64_t> campaign_id,
                              std::optional<std::string> run_hash) {
  return guarded(mutex_, "add_event", [&] {
    auto s = conn_.prepare(
        "INSERT INTO events (ts, campaign_id, run_hash, kind, message) VALUES (?, ?, ?, ?, ?)");
    s.bind_all(unix_seconds(), campaign_id, run_hash, kind, message).run();
    return conn_.last_insert_rowid();
  });
}

std::vector<Event> Store::list_events(std::optional<std::int64_t> campaign_id,
                                      std::int64_t after_id, std::int64_t limit) {
  return guarded(mutex_, "list_events", [&] {
    auto s = conn_.prepare(
        "SELECT id, ts, campaign_id, run_hash, kind, message FROM events "
        "WHERE id > ?1 AND (?2 IS NULL OR campaign_id = ?2) ORDER BY id LIMIT ?3");
    s.bind(1, after_id).bind(2, campaign_id).bind(3, limit);
    std::vector<Event> out;
    while (s.step()) {
      Event e;
      e.id = s.int64_at(0);
      e.ts = s.double_at(1);
      e.campaign_id = s.optional_int64_at(2);
      e.run_hash = s.optional_text_at(3);
      e.kind = s.text_at(4);
      e.message = s.text_at(5);
      out.push_back(std::move(e));
    }
    return out;
  });
}

std::string Store::integrity_check() {
  return guarded(mutex_, "integrity_check", [&] {
    auto s = conn_.prepare("PRAGMA integrity_check");
    std::string text;
    while (s.step()) {
      if (!text.empty()) text += '\n';
      text += s.text_at(0);
    }
    return text;
  });
}

}  // namespace ss::db
