// The store's calibrations and their evaluations.
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "db/store.hpp"
#include "db/store_rows.hpp"
#include "engine/util/clock.hpp"

namespace ss::db {

// ---------------------------------------------------------------- calibrations

namespace {

constexpr const char* kSelectCalibration =
    "SELECT id, name, spec_json, status, campaign_id, result_json, reason, created_at, updated_at "
    "FROM calibrations";

Calibration read_calibration(const Statement& s) {
  Calibration c;
  c.id = s.int64_at(0);
  c.name = s.text_at(1);
  c.spec_json = s.text_at(2);
  c.status = parse_campaign_status(s.text_at(3));
  c.campaign_id = s.optional_int64_at(4);
  c.result_json = s.optional_text_at(5);
  c.reason = s.text_at(6);
  c.created_at = s.double_at(7);
  c.updated_at = s.double_at(8);
  return c;
}

void require_calibration(Connection& conn, std::int64_t id) {
  auto s = conn.prepare("SELECT 1 FROM calibrations WHERE id = ?");
  s.bind_all(id);
  if (!s.step()) throw DbError("no calibration with id " + id_text(id));
}

}  // namespace

std::int64_t Store::create_calibration(std::string_view name, std::string_view spec_json) {
  return guarded(mutex_, "create_calibration", [&] {
    const double now = unix_seconds();
    auto s = conn_.prepare(
        "INSERT INTO calibrations (name, spec_json, status, created_at, updated_at) "
        "VALUES (?, ?, 'queued', ?, ?)");
    s.bind_all(name, spec_json, now, now).run();
    return conn_.last_insert_rowid();
  });
}

std::optional<Calibration> Store::get_calibration(std::int64_t id) {
  return guarded(mutex_, "get_calibration", [&]() -> std::optional<Calibration> {
    auto s = conn_.prepare(std::string(kSelectCalibration) + " WHERE id = ?");
    s.bind_all(id);
    if (!s.step()) return std::nullopt;
    return read_calibration(s);
  });
}

std::vector<Calibration> Store::list_calibrations() {
  return guarded(mutex_, "list_calibrations", [&] {
    auto s = conn_.prepare(std::string(kSelectCalibration) + " ORDER BY id DESC");
    std::vector<Calibration> out;
    while (s.step()) out.push_back(read_calibration(s));
    return out;
  });
}

void Store::set_calibration_campaign(std::int64_t id, std::int64_t campaign_id) {
  guarded(mutex_, "set_calibration_campaign", [&] {
    Transaction tx(conn_);
    require_calibration(conn_, id);
    auto s = conn_.prepare("UPDATE calibrations SET campaign_id = ?, updated_at = ? WHERE id = ?");
    s.bind_all(campaign_id, unix_seconds(), id).run();
    tx.commit();
  });
}

void Store::set_calibration_status(std::int64_t id, CalibrationStatus status,
                                   std::string_view reason,
                                   std::optional<std::string> result_json) {
  guarded(mutex_, "set_calibration_status", [&] {
    Transaction tx(conn_);
    require_calibration(conn_, id);
    auto s = conn_.prepare(
        "UPDATE calibrations SET status = ?, reason = ?, result_json = coalesce(?, result_json), "
        "updated_at = ? WHERE id = ?");
    s.bind_all(to_string(status), std::string(reason), result_json, unix_seconds(), id).run();
    tx.commit();
  });
}

void Store::record_calibration_evaluation(std::int64_t calibration_id,
                                          const CalibrationEvaluation& e) {
  guarded(mutex_, "record_calibration_evaluation", [&] {
    auto s = conn_.prepare(
        "INSERT OR REPLACE INTO calibration_evaluations (calibration_id, seq, phase, params_json, "
        "outputs_json, misfit) VALUES (?, ?, ?, ?, ?, ?)");
    s.bind_all(calibration_id, e.seq, e.phase, e.params_json, e.outputs_json, e.misfit).run();
  });
}

std::vector<CalibrationEvaluation> Store::calibration_evaluations(std::int64_t calibration_id,
                                                                  std::int64_t after_seq) {
  return guarded(mutex_, "calibration_evaluations", [&] {
    Transaction tx(conn_, Transaction::Kind::deferred);
    require_calibration(conn_, calibration_id);
    auto s = conn_.prepare(
        "SELECT seq, phase, params_json, outputs_json, misfit FROM calibration_evaluations "
        "WHERE calibration_id = ? AND seq > ? ORDER BY seq");
    s.bind_all(calibration_id, after_seq);
    std::vector<CalibrationEvaluation> out;
    while (s.step()) {
      CalibrationEvaluation e;
      e.seq = s.int64_at(0);
      e.phase = s.text_at(1);
      e.params_json = s.text_at(2);
      e.outputs_json = s.text_at(3);
      e.misfit = s.optional_double_at(4);
      out.push_back(std::move(e));
    }
    return out;
  });
}

}  // namespace ss::db
