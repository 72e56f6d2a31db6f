#pragma once
// Persistent state of campaigns, runs, results and events in one SQLite file, shared by the
// orchestrator, its API threads and other processes. Every method that changes state is one
// transaction, so a process killed at any moment leaves the database consistent.
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "db/sqlite.hpp"

namespace ss::db {

enum class RunState { queued, running, done, failed, cancelled, unstable };
enum class CampaignStatus { queued, running, done, failed, cancelled };

std::string_view to_string(RunState status);
std::string_view to_string(CampaignStatus status);
RunState parse_run_state(std::string_view text);  // DbError on an unknown name
CampaignStatus parse_campaign_status(std::string_view text);

// One design point (or one replicate of it) of a new campaign, with the run that computes it.
// (point_index, replicate_kind, replicate_index) must be unique within the campaign.
struct PointRun {
  std::int64_t point_index = 0;
  std::string replicate_kind = "none";  // e.g. "none", "same_state", "new_generation"
  std::int64_t replicate_index = 0;
  std::string factors_json = "{}";  // the factor values of this point
  std::string run_hash;             // lowercase hex content hash of scene_json and seed
  std::string scene_json;           // the fully resolved scene
  std::uint64_t seed = 0;
};

struct Campaign {
  std::int64_t id = 0;
  std::string name;
  std::string spec_json;
  CampaignStatus status = CampaignStatus::queued;
  double created_at = 0;  // unix seconds
  double updated_at = 0;
};

struct Run {
  std::string hash;
  std::string scene_json;
  std::uint64_t seed = 0;
  RunState status = RunState::queued;
  int attempts = 0;  // how many times the run was claimed (launched)
  std::optional<std::int64_t> worker_pid;
  std::optional<double> started_at;  // unix seconds
  std::optional<double> ended_at;
  std::string reason;  // error or reason text of the last failure, requeue or cancel
  std::optional<double> wall_time_s;
};

struct RunRecord {
  Run run;
  std::map<std::string, double> metrics;
  std::map<std::string, std::string> series;  // key -> JSON text
};

// What a worker reported for a run. `status` is done, failed or unstable.
struct RunResult {
  RunState status = RunState::done;
  std::map<std::string, double> metrics;      // NaN is stored (as NULL) and read back as NaN
  std::map<std::string, std::string> series;  // key -> JSON text; must be valid JSON
  double wall_time_s = 0;
  std::string reason;
};

// Counted over the campaign's links: a run shared by two points counts twice.
struct CampaignProgress {
  std::int64_t total = 0;
  std::int64_t queued = 0;
  std::int64_t running = 0;
  std::int64_t done = 0;
  std::int64_t failed = 0;
  std::int64_t cancelled = 0;
  std::int64_t unstable = 0;
  bool finished() const { return queued == 0 && running == 0; }
};

struct RunTimes {
  std::int64_t runs = 0;  // distinct runs with a wall time
  double mean_wall_time_s = 0;
};

// One link of a campaign with the current state of its run.
struct CampaignRun {
  std::int64_t point_index = 0;
  std::string replicate_kind;
  std::int64_t replicate_index = 0;
  std::string factors_json;
  std::string run_hash;
  RunState status = RunState::queued;
  int attempts = 0;
};

// One metric of one design point, the shape the analysers read.
struct MetricRow {
  std::int64_t point_index = 0;
  std::string replicate_kind;
  std::int64_t replicate_index = 0;
  std::string factors_json;
  std::string run_hash;
  RunState run_status = RunState::done;
  std::string key;
  double value = 0;  // NaN where the worker reported NaN
};

struct Event {
  std::int64_t id = 0;
  double ts = 0;  // unix seconds
  std::optional<std::int64_t> campaign_id;
  std::optional<std::string> run_hash;
  std::string kind;
  std::string message;
};

// A calibration has a campaign's life cycle: queued, running, then done, failed or cancelled.
using CalibrationStatus = CampaignStatus;

struct Calibration {
  std::int64_t id = 0;
  std::string name;
  std::string spec_json;
  CalibrationStatus status = CalibrationStatus::queued;
  std::optional<std::int64_t> campaign_id;  // the campaign that holds its runs
  std::optional<std::string> result_json;   // set when the fit ended
  std::string reason;                       // why it failed or stopped, if it did
  double created_at = 0;                    // unix seconds
  double updated_at = 0;
};

// One evaluated point of a calibration, in evaluation order.
struct CalibrationEvaluation {
  std::int64_t seq = 0;
  std::string phase;                // e.g. "design", "fit", "confirm", "sensitivity", "replicate"
  std::string params_json = "{}";   // {factor name: value}
  std::string outputs_json = "{}";  // {target name: value}
  std::optional<double> misfit;     // nullopt where a run failed
};

struct StoreOptions {
  // How long a writer waits for another connection's write transaction before DbError(BUSY).
  int busy_timeout_ms = 10000;
};

// One connection to the database. The methods lock an internal mutex, so a Store may be shared
// by threads; several Stores (threads or processes) on the same file are also safe. Do not use a
// Store across fork(): open a new one in the child.
class Store {
 public:
  // Opens (creating if needed) and migrates the database. Refuses a newer schema version.
  explicit Store(const std::string& path, StoreOptions options = {});
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  static int schema_version();  // the version this build writes

  // --- campaigns
  // Inserts the campaign, its links and the runs whose hash is new (as queued), all or
  // nothing. A point whose run exists reuses it: done/failed/unstable results are kept and
  // queued/running runs are shared; a cancelled run is queued again with fresh attempts.
  // Refuses a known hash whose stored scene or seed differ from the point's.
  std::int64_t create_campaign(std::string_view name, std::string_view spec_json,
                               const std::vector<PointRun>& points);
  std::optional<Campaign> get_campaign(std::int64_t id);
  std::vector<Campaign> list_campaigns();  // newest first
  // Changes whenever the store's contents may have changed: any commit, through this Store or
  // any other connection (SQLite's data_version, read on a connection of its own so that the
  // check never waits for this Store's other queries). Equal stamps mean equal contents, so a
  // reader may reuse what it computed from them.
  std::int64_t change_stamp();
  // For queued/running/done/failed. Cancelling goes through cancel_campaign(), and a
  // cancelled campaign stays cancelled.
  void set_campaign_status(std::int64_t id, CampaignStatus status);
  CampaignProgress campaign_progress(std::int64_t campaign_id);
  std::vector<CampaignRun> campaign_runs(std::int64_t campaign_id);  // by point, replicate
  // Its queued runs become cancelled, except those another non-cancelled campaign links.
  // Running runs are left to finish or be stopped by the scheduler. Returns runs cancelled.
  std::int64_t cancel_campaign(std::int64_t campaign_id);
  // Links more points (and inserts their new runs) into an existing campaign, with the rules of
  // create_campaign; a campaign that grows as an algorithm asks for points (a calibration).
  // Refused for a cancelled campaign.
  void add_campaign_points(std::int64_t campaign_id, const std::vector<PointRun>& points);

  // --- runs
  // Atomically takes the campaign's first queued run (by point, replicate): status running,
  // attempts + 1, worker_pid, started_at. nullopt when none is queued or the campaign is
  // cancelled. No two claimers, in any thread or process, get the same run.
  std::optional<Run> claim_next_run(std::int64_t campaign_id, std::int64_t worker_pid);
  // Stores a running run's outcome, metrics and series in one transaction (replacing any).
  void record_result(std::string_view run_hash, const RunResult& result);
  // A running run that failed: queued again if attempts < max_attempts, else failed; the
  // reason is kept either way. A run no longer linked by a non-cancelled campaign becomes
  // cancelled instead of queued. Returns the new status.
  RunState fail_or_requeue(std::string_view run_hash, std::string_view reason, int max_attempts);
  // On resume after the orchestrator died: every running run goes back to queued (attempts
  // kept, so runs that crash the orchestrator still run out of retries), or to cancelled if no
  // non-cancelled campaign links it. Returns how many were queued again.
  std::int64_t requeue_running();
  // Records which worker (pid, or an executor's job id) runs a claimed run, so a restarted
  // orchestrator can find it again. Only for running runs; returns whether one was updated.
  // With a campaign id, also logs a "run_started" event ("attempt N, worker P") in the same
  // transaction: one commit per launch instead of two.
  bool set_run_worker(std::string_view run_hash, std::int64_t worker_pid,
                      std::optional<std::int64_t> log_campaign_id = std::nullopt);
  // A queued or running run becomes cancelled (the scheduler stops its worker when it sees
  // this). Returns false if the run had already ended. DbError for an unknown hash.
  bool cancel_run(std::string_view run_hash, std::string_view reason);
  std::optional<RunRecord> get_run(std::string_view run_hash);
  // Mean wall time of the campaign's runs that have one (distinct runs), for ETAs.
  RunTimes campaign_run_times(std::int64_t campaign_id);
  // Rows of every metric of every linked run that has metrics, by point, replicate, key.
  std::vector<MetricRow> campaign_metrics(std::int64_t campaign_id);

  // --- calibrations
  std::int64_t create_calibration(std::string_view name, std::string_view spec_json);
  std::optional<Calibration> get_calibration(std::int64_t id);
  std::vector<Calibration> list_calibrations();  // newest first
  void set_calibration_campaign(std::int64_t id, std::int64_t campaign_id);
  // Any status; `result_json` (valid JSON) is kept when given; `reason` replaces the old one.
  void set_calibration_status(std::int64_t id, CalibrationStatus status,
                              std::string_view reason = {},
                              std::optional<std::string> result_json = std::nullopt);
  // Inserts or replaces the evaluation with this seq (a resumed fit replays the same sequence).
  void record_calibration_evaluation(std::int64_t calibration_id, const CalibrationEvaluation& e);
  // By seq; only those with seq > after_seq (for polling).
  std::vector<CalibrationEvaluation> calibration_evaluations(std::int64_t calibration_id,
                                                             std::int64_t after_seq = -1);

  // --- events
  std::int64_t add_event(std::string_view kind, std::string_view message,
                         std::optional<std::int64_t> campaign_id = std::nullopt,
                         std::optional<std::string> run_hash = std::nullopt);
  // Oldest first; only those with id > after_id (for polling); campaign_id filters if given.
  std::vector<Event> list_events(std::optional<std::int64_t> campaign_id = std::nullopt,
                                 std::int64_t after_id = 0, std::int64_t limit = 1000);

  // PRAGMA integrity_check's text: "ok" for a sound database.
  std::string integrity_check();

 private:
  void insert_points(std::int64_t campaign_id, const std::vector<PointRun>& points);
  int busy_timeout_ms_;
  std::mutex mutex_;
  Connection conn_;
  std::mutex stamp_mutex_;
  std::optional<Connection> stamp_conn_;  // change_stamp()'s own, opened at its first call
};

}  // namespace ss::db
