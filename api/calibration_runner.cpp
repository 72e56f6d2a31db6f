// The service's calibration thread: fits queued calibrations batch by batch.
#include "api/calibration_runner.hpp"

#include <chrono>
#include <iostream>
#include <map>
#include <optional>

#include "db/store.hpp"
#include "orchestrator/calibration/calibration_spec.hpp"
#include "orchestrator/calibration/service.hpp"

namespace ss::api {

namespace {

bool unfinished(db::CalibrationStatus s) {
  return s == db::CalibrationStatus::queued || s == db::CalibrationStatus::running;
}

// The oldest calibration still to run (list_calibrations is newest first).
std::optional<db::Calibration> next_calibration(db::Store& store) {
  std::optional<db::Calibration> pick;
  for (auto& c : store.list_calibrations())
    if (unfinished(c.status)) pick = std::move(c);
  return pick;
}

constexpr const char* kStoppedReason =
    "the service stopped; it resumes when the service starts again";

}  // namespace

CalibrationRunner::CalibrationRunner(CalibrationRunnerOptions options)
    : options_(std::move(options)) {}

CalibrationRunner::~CalibrationRunner() { stop(); }

void CalibrationRunner::start() {
  thread_ = std::thread([this] { loop(); });
}

void CalibrationRunner::wake() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    woken_ = true;
  }
  cv_.notify_all();
}

void CalibrationRunner::request_stop() {
  stop_.store(true);
  wake();
}

void CalibrationRunner::stop() {
  request_stop();
  if (thread_.joinable()) thread_.join();
}

void CalibrationRunner::wait(double seconds) {
  std::unique_lock<std::mutex> lock(mutex_);
  cv_.wait_for(lock, std::chrono::duration<double>(seconds),
               [this] { return woken_ || stop_.load(); });
  woken_ = false;
}

void CalibrationRunner::loop() {
  while (options_.may_start && !options_.may_start() && !stop_.load())
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::optional<db::Store> store;
  try {
    store.emplace(options_.db_path);  // its own connection
  } catch (const std::exception& e) {
    std::cerr << "spreadsense serve: calibrations cannot open the store: " << e.what() << "\n";
    return;
  }
  std::map<std::int64_t, int> errors;  // calibration id -> failures in a row
  while (!stop_.load()) {
    std::optional<db::Calibration> next;
    try {
      next = next_calibration(*store);
    } catch (const std::exception& e) {
      std::cerr << "spreadsense serve: calibrations: " << e.what() << "\n";
    }
    if (!next) {
      wait(options_.idle_check_s);
      continue;
    }
    const StoreTurn::Hold turn(options_.turn);  // one scheduler on the store at a time
    if (stop_.load()) break;
    const std::int64_t id = next->id;
    try {
      // Cancelled while it waited for its turn: nothing to do.
      next = store->get_calibration(id);
      if (!next || !unfinished(next->status)) continue;
    } catch (const std::exception& e) {
      std::cerr << "spreadsense serve: calibrations: " << e.what() << "\n";
      continue;
    }
    active_.store(id);
    try {
      calibration::CalibrationSpec spec;
      try {
        spec = calibration::parse_calibration_spec(json::parse(next->spec_json));
      } catch (const std::exception& e) {
        // Validated when it was stored: only a build that reads files differently gets here.
        store->set_calibration_status(id, db::CalibrationStatus::failed,
                                      std::string("the stored file no longer parses: ") + e.what());
        active_.store(0);
        continue;
      }
      const auto done_before = store->calibration_evaluations(id).size();
      if (next->status == db::CalibrationStatus::running || done_before > 0) {
        const std::string what = "calibration " + std::to_string(id) + " resumed after " +
                                 std::to_string(done_before) +
                                 " evaluations (their runs are replayed from the store)";
        store->add_event("calibration_resumed", what, next->campaign_id);
        std::cerr << "spreadsense serve: " << what << "\n";
      }
      calibration::ExecutionOptions o;
      o.worker_binary = options_.worker_binary;
      o.work_dir = options_.db_path + ".work";
      o.workers = options_.workers;
      o.stop = &stop_;
      const auto status = calibration::run_calibration(*store, id, spec, o);
      errors.erase(id);
      if (status == db::CalibrationStatus::queued && stop_.load())
        store->set_calibration_status(id, db::CalibrationStatus::queued, kStoppedReason);
      const auto now = store->get_calibration(id);
      const std::string kind =
          status == db::CalibrationStatus::queued ? "stopped" : std::string(db::to_string(status));
      store->add_event("calibration_" + kind,
                       "calibration " + std::to_string(id) + ": " + (now ? now->reason : ""),
                       now ? now->campaign_id : std::nullopt);
      if (status == db::CalibrationStatus::queued) {
        if (!stop_.load()) {
          // Stopped without being asked to: leave it a moment rather than spin on it.
          std::this_thread::sleep_for(std::chrono::milliseconds(200));
        }
      }
    } catch (const std::exception& e) {
      std::cerr << "spreadsense serve: calibration " << id << ": " << e.what() << "\n";
      // run_calibration marks a fit that threw failed (a target metric the runs do not report,
      // parameters that make an invalid scene). Store errors before it could: a few tries.
      try {
        const auto now = store->get_calibration(id);
        if (now && now->status == db::CalibrationStatus::failed)
          store->add_event("calibration_failed",
                           "calibration " + std::to_string(id) + ": " + now->reason,
                           now->campaign_id);
        if (now && unfinished(now->status) && ++errors[id] >= 3) {
          store->set_calibration_status(id, db::CalibrationStatus::failed,
                                        std::string("service error: ") + e.what());
          errors.erase(id);
        }
      } catch (const std::exception& e2) {
        std::cerr << "spreadsense serve: " << e2.what() << "\n";
      }
      wait(1.0);
    }
    active_.store(0);
  }
}

}  // namespace ss::api
