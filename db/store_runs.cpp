// The store's runs: claiming, results, retries, cancellation and what the analysers read.
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "db/store.hpp"
#include "db/store_rows.hpp"
#include "engine/util/clock.hpp"

namespace ss::db {

// ---------------------------------------------------------------- runs

std::optional<Run> Store::claim_next_run(std::int64_t campaign_id, std::int64_t worker_pid) {
  return guarded(mutex_, "claim_next_run", [&]() -> std::optional<Run> {
    // IMMEDIATE holds the write lock from the SELECT to the UPDATE: no other claimer can pick
    // the same run in between.
    Transaction tx(conn_);
    if (require_campaign(conn_, campaign_id) == CampaignStatus::cancelled) return std::nullopt;
    auto next = conn_.prepare(
        "SELECT r.hash FROM campaign_runs cr JOIN runs r ON r.hash = cr.run_hash "
        "WHERE cr.campaign_id = ? AND r.status = 'queued' "
        "ORDER BY cr.point_index, cr.replicate_kind, cr.replicate_index LIMIT 1");
    next.bind_all(campaign_id);
    if (!next.step()) return std::nullopt;
    const std::string hash = next.text_at(0);
    auto take = conn_.prepare(
        "UPDATE runs SET status = 'running', attempts = attempts + 1, worker_pid = ?, "
        "started_at = ?, ended_at = NULL, wall_time_s = NULL WHERE hash = ? AND status = 'queued'");
    take.bind_all(worker_pid, unix_seconds(), hash).run();
    if (conn_.changes() != 1) throw DbError("run " + hash + " changed while being claimed");
    auto run = load_run(conn_, hash);
    tx.commit();
    return run;
  });
}

void Store::record_result(std::string_view run_hash, const RunResult& result) {
  guarded(mutex_, "record_result", [&] {
    if (result.status != RunState::done && result.status != RunState::failed &&
        result.status != RunState::unstable) {
      throw DbError("status of a result must be done, failed or unstable, not " +
                    std::string(to_string(result.status)));
    }
    Transaction tx(conn_);
    const RunState current = require_run_state(conn_, run_hash);
    if (current != RunState::running) {
      throw DbError("run " + std::string(run_hash) + " is " + std::string(to_string(current)) +
                    ", not running; only a claimed run can take a result");
    }
    auto update = conn_.prepare(
        "UPDATE runs SET status = ?, ended_at = ?, wall_time_s = ?, reason = ? WHERE hash = ?");
    update
        .bind_all(to_string(result.status), unix_seconds(), result.wall_time_s, result.reason,
                  run_hash)
        .run();
    conn_.prepare("DELETE FROM metrics WHERE run_hash = ?").bind_all(run_hash).run();
    conn_.prepare("DELETE FROM series WHERE run_hash = ?").bind_all(run_hash).run();
    auto metric = conn_.prepare("INSERT INTO metrics (run_hash, key, value) VALUES (?, ?, ?)");
    for (const auto& [key, value] : result.metrics) {
      metric.bind_all(run_hash, key, value).run();
      metric.reset();
    }
    auto series = conn_.prepare("INSERT INTO series (run_hash, key, json_text) VALUES (?, ?, ?)");
    for (const auto& [key, text] : result.series) {
      try {
        series.bind_all(run_hash, key, text).run();
      } catch (const DbError& e) {
        throw DbError("series '" + key + "': " + e.what(), e.code());
      }
      series.reset();
    }
    tx.commit();
  });
}

RunState Store::fail_or_requeue(std::string_view run_hash, std::string_view reason,
                                int max_attempts) {
  return guarded(mutex_, "fail_or_requeue", [&] {
    if (max_attempts < 1) {
      throw DbError("max_attempts must be at least 1, got " + std::to_string(max_attempts));
    }
    Transaction tx(conn_);
    int attempts = 0;
    const RunState current = require_run_state(conn_, run_hash, &attempts);
    if (current != RunState::running) {
      throw DbError("run " + std::string(run_hash) + " is " + std::string(to_string(current)) +
                    ", not running");
    }
    RunState next = RunState::failed;
    if (attempts < max_attempts) {
      next = wanted_by_active_campaign(conn_, run_hash) ? RunState::queued : RunState::cancelled;
    }
    if (next == RunState::queued) {
      auto s = conn_.prepare(
          "UPDATE runs SET status = 'queued', reason = ?, worker_pid = NULL, started_at = NULL, "
          "ended_at = NULL, wall_time_s = NULL WHERE hash = ?");
      s.bind_all(reason, run_hash).run();
    } else {
      auto s = conn_.prepare("UPDATE runs SET status = ?, reason = ?, ended_at = ? WHERE hash = ?");
      s.bind_all(to_string(next), reason, unix_seconds(), run_hash).run();
    }
    tx.commit();
    return next;
  });
}

std::int64_t Store::requeue_running() {
  return guarded(mutex_, "requeue_running", [&] {
    Transaction tx(conn_);
    auto requeue = conn_.prepare(
        "UPDATE runs SET status = 'queued', worker_pid = NULL, started_at = NULL, ended_at = NULL, "
        "wall_time_s = NULL, reason = 'requeued: its orchestrator stopped while it ran' "
        "WHERE status = 'running' AND EXISTS (SELECT 1 FROM campaign_runs cr JOIN campaigns c "
        "ON c.id = cr.campaign_id WHERE cr.run_hash = runs.hash AND c.status <> 'cancelled')");
    requeue.run();
    const std::int64_t requeued = conn_.changes();
    // What is left running belongs only to cancelled campaigns.
    auto cancel = conn_.prepare(
        "UPDATE runs SET status = 'cancelled', ended_at = ?, "
        "reason = 'cancelled: its orchestrator stopped and no active campaign needs it' "
        "WHERE status = 'running'");
    cancel.bind_all(unix_seconds()).run();
    tx.commit();
    return requeued;
  });
}

bool Store::set_run_worker(std::string_view run_hash, std::int64_t worker_pid,
                           std::optional<std::int64_t> log_campaign_id) {
  return guarded(mutex_, "set_run_worker", [&] {
    Transaction tx(conn_);
    int attempts = 0;
    require_run_state(conn_, run_hash, &attempts);
    auto s = conn_.prepare("UPDATE runs SET worker_pid = ? WHERE hash = ? AND status = 'running'");
    s.bind_all(worker_pid, run_hash).run();
    const bool updated = conn_.changes() == 1;
    if (updated && log_campaign_id) {
      auto e = conn_.prepare(
          "INSERT INTO events (ts, campaign_id, run_hash, kind, message) VALUES (?, ?, ?, ?, ?)");
      e.bind_all(unix_seconds(), *log_campaign_id, run_hash, "run_started",
                 "attempt " + std::to_string(attempts) + ", worker " + std::to_string(worker_pid))
          .run();
    }
    tx.commit();
    return updated;
  });
}

bool Store::cancel_run(std::string_view run_hash, std::string_view reason) {
  return guarded(mutex_, "cancel_run", [&] {
    Transaction tx(conn_);
    require_run_state(conn_, run_hash);
    auto s = conn_.prepare(
        "UPDATE runs SET status = 'cancelled', reason = ?, ended_at = ? "
        "WHERE hash = ? AND status IN ('queued', 'running')");
    s.bind_all(reason, unix_seconds(), run_hash).run();
    const bool cancelled = conn_.changes() == 1;
    tx.commit();
    return cancelled;
  });
}

RunTimes Store::campaign_run_times(std::int64_t campaign_id) {
  return guarded(mutex_, "campaign_run_times", [&] {
    Transaction tx(conn_, Transaction::Kind::deferred);
    require_campaign(conn_, campaign_id);
    auto s = conn_.prepare(
        "SELECT count(*), coalesce(avg(wall_time_s), 0) FROM runs WHERE wall_time_s IS NOT NULL "
        "AND hash IN (SELECT run_hash FROM campaign_runs WHERE campaign_id = ?)");
    s.bind_all(campaign_id);
    s.step();
    RunTimes t;
    t.runs = s.int64_at(0);
    t.mean_wall_time_s = s.double_at(1);
    return t;
  });
}

std::optional<RunRecord> Store::get_run(std::string_view run_hash) {
  return guarded(mutex_, "get_run", [&]() -> std::optional<RunRecord> {
    Transaction tx(conn_, Transaction::Kind::deferred);  // run and results from one snapshot
    auto run = load_run(conn_, run_hash);
    if (!run) return std::nullopt;
    RunRecord record{std::move(*run), {}, {}};
    auto m = conn_.prepare("SELECT key, value FROM metrics WHERE run_hash = ?");
    m.bind_all(run_hash);
    while (m.step()) record.metrics.emplace(m.text_at(0), m.double_at(1));
    auto s = conn_.prepare("SELECT key, json_text FROM series WHERE run_hash = ?");
    s.bind_all(run_hash);
    while (s.step()) record.series.emplace(s.text_at(0), s.text_at(1));
    return record;
  });
}

std::vector<MetricRow> Store::campaign_metrics(std::int64_t campaign_id) {
  return guarded(mutex_, "campaign_metrics", [&] {
    Transaction tx(conn_, Transaction::Kind::deferred);
    require_campaign(conn_, campaign_id);
    auto s = conn_.prepare(
        "SELECT cr.point_index, cr.replicate_kind, cr.replicate_index, cr.factors_json, "
        "r.hash, r.status, m.key, m.value "
        "FROM campaign_runs cr JOIN runs r ON r.hash = cr.run_hash "
        "JOIN metrics m ON m.run_hash = r.hash WHERE cr.campaign_id = ? "
        "ORDER BY cr.point_index, cr.replicate_kind, cr.replicate_index, m.key");
    s.bind_all(campaign_id);
    std::vector<MetricRow> out;
    while (s.step()) {
      MetricRow row;
      row.point_index = s.int64_at(0);
      row.replicate_kind = s.text_at(1);
      row.replicate_index = s.int64_at(2);
      row.factors_json = s.text_at(3);
      row.run_hash = s.text_at(4);
      row.run_status = parse_run_state(s.text_at(5));
      row.key = s.text_at(6);
      row.value = s.double_at(7);
      out.push_back(std::move(row));
    }
    return out;
  });
}

}  // namespace ss::db
