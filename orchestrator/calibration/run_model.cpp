// RunModel: a batch of points becomes the runs still missing (added to the calibration's
// campaign and run by a Scheduler), then one row of target values per point, read from the
// runs' metrics.
#include "orchestrator/calibration/run_model.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <set>

#include "engine/scene.hpp"
#include "orchestrator/calibration/normalised_box.hpp"
#include "orchestrator/campaign/campaign_plan.hpp"
#include "orchestrator/execution/local_executor.hpp"

namespace ss::calibration {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

json resolved_scene(const CalibrationSpec& spec, std::size_t s, const std::vector<double>& p,
                    int replicate) {
  json scene = spec.scenes[s];
  for (std::size_t i : spec.scene_params[s])
    scene = campaign::apply_factor(std::move(scene), spec.free[i].factor, p[i]);
  if (replicate > 0) scene["replicate"] = scene.value("replicate", std::int64_t{0}) + replicate;
  return scene;
}

}  // namespace

struct RunModel::Impl {
  db::Store& store;
  const CalibrationSpec& spec;
  std::int64_t campaign_id;
  ExecutionOptions options;
  campaign::LocalExecutor executor;
  std::int64_t next_point = 0;
  struct Outcome {
    db::RunState status = db::RunState::failed;
    std::map<std::string, double> metrics;
  };
  std::map<std::string, Outcome> cache;  // by run hash

  Impl(db::Store& s, const CalibrationSpec& sp, std::int64_t id, ExecutionOptions o)
      : store(s),
        spec(sp),
        campaign_id(id),
        options(std::move(o)),
        executor({options.worker_binary, options.work_dir, options.workers, 1, 5.0}) {
    for (const auto& link : store.campaign_runs(campaign_id))
      next_point = std::max(next_point, link.point_index + 1);
  }

  // A run that ended (in this or any earlier campaign) is taken from the store.
  bool load(const std::string& hash) {
    const auto rec = store.get_run(hash);
    if (!rec) return false;
    const auto st = rec->run.status;
    if (st != db::RunState::done && st != db::RunState::failed && st != db::RunState::unstable)
      return false;
    cache[hash] = {st, rec->metrics};
    return true;
  }

  void check_active() {
    const auto c = store.get_campaign(campaign_id);
    if (!c || c->status == db::CampaignStatus::cancelled)
      throw Interrupted(db::CalibrationStatus::cancelled, "the calibration was cancelled");
    if (options.stop && options.stop->load())
      throw Interrupted(db::CalibrationStatus::queued, "stopped; run it again to resume");
  }

  db::PointRun point_run(const json& scene, const std::string& hash, std::size_t s,
                         const std::vector<double>& p, int replicate);
  std::vector<db::PointRun> missing_runs(const std::vector<EvalRequest>& batch,
                                         std::vector<std::vector<std::string>>& hashes);
  void run(const std::vector<db::PointRun>& to_run);
  std::vector<std::vector<double>> target_values(
      const std::vector<std::vector<std::string>>& hashes) const;
};

// The campaign link of a run of scene `s` at physical parameters `p`.
db::PointRun RunModel::Impl::point_run(const json& scene, const std::string& hash, std::size_t s,
                                       const std::vector<double>& p, int replicate) {
  db::PointRun pr;
  pr.point_index = next_point++;
  pr.replicate_kind = replicate > 0 ? campaign::kSameState : campaign::kPointRun;
  pr.replicate_index = replicate;
  json factors = json::object();
  for (std::size_t i : spec.scene_params[s]) factors[spec.free[i].name()] = p[i];
  pr.factors_json = factors.dump();
  pr.run_hash = hash;
  pr.scene_json = scene.dump();
  const auto seed = scene.find("seed");
  pr.seed = seed != scene.end() && seed->is_number_unsigned() ? seed->get<std::uint64_t>() : 0;
  return pr;
}

// The runs of the batch neither cached nor finished in the store, each checked by parse_scene;
// hashes[r][s]: the run hash of request r's scene s.
std::vector<db::PointRun> RunModel::Impl::missing_runs(
    const std::vector<EvalRequest>& batch, std::vector<std::vector<std::string>>& hashes) {
  std::vector<db::PointRun> to_run;
  std::set<std::string> queued;
  for (std::size_t r = 0; r < batch.size(); ++r) {
    const auto p = physical(spec, batch[r].u);
    for (std::size_t s = 0; s < spec.scenes.size(); ++s) {
      const json scene = resolved_scene(spec, s, p, batch[r].replicate);
      const std::string hash = campaign::scene_hash(scene);
      hashes[r].push_back(hash);
      if (cache.count(hash) || queued.count(hash) || load(hash)) continue;
      try {
        parse_scene(scene);
      } catch (const InputError& e) {
        throw InputError("free", "the parameters " + json(p).dump() +
                                     " make an invalid scene: " + std::string(e.what()));
      }
      to_run.push_back(point_run(scene, hash, s, p, batch[r].replicate));
      queued.insert(hash);
    }
  }
  return to_run;
}

// Adds the runs to the campaign, runs them to their end and caches their outcomes.
void RunModel::Impl::run(const std::vector<db::PointRun>& to_run) {
  try {
    store.add_campaign_points(campaign_id, to_run);
  } catch (const db::DbError&) {
    check_active();  // cancelled meanwhile: say so rather than a database error
    throw;
  }
  campaign::SchedulerOptions so;
  so.max_attempts = spec.limits.max_attempts;
  so.run_timeout_s = spec.limits.run_timeout_s;
  so.checkpoints = spec.limits.checkpoints;
  so.poll_s = options.poll_s;
  so.store_check_s = options.store_check_s;
  so.stop = options.stop;
  so.on_progress = options.on_progress;
  campaign::Scheduler scheduler(store, executor, so);
  const auto status = scheduler.run(campaign_id);
  if (status == db::CampaignStatus::cancelled)
    throw Interrupted(db::CalibrationStatus::cancelled, "the calibration was cancelled");
  if (status == db::CampaignStatus::running)
    throw Interrupted(db::CalibrationStatus::queued, "stopped; run it again to resume");
  // The calibration goes on: its campaign stays running until the fit ends.
  store.set_campaign_status(campaign_id, db::CampaignStatus::running);
  for (const auto& pr : to_run)
    if (!load(pr.run_hash)) cache[pr.run_hash] = {db::RunState::failed, {}};
}

// One row per request: each target's metric from its scene's run, NaN where the run failed.
std::vector<std::vector<double>> RunModel::Impl::target_values(
    const std::vector<std::vector<std::string>>& hashes) const {
  std::vector<std::vector<double>> out(hashes.size(),
                                       std::vector<double>(spec.targets.size(), kNaN));
  for (std::size_t r = 0; r < hashes.size(); ++r) {
    for (std::size_t k = 0; k < spec.targets.size(); ++k) {
      const auto& t = spec.targets[k];
      const auto& o = cache.at(hashes[r][t.scene]);
      if (o.status != db::RunState::done) continue;
      const auto it = o.metrics.find(t.metric);
      if (it == o.metrics.end()) {
        std::string known;
        for (const auto& [key, v] : o.metrics) known += (known.empty() ? "" : ", ") + key;
        throw InputError(
            "targets[" + std::to_string(k) + "].metric",
            "the scene's runs report no metric '" + t.metric + "' (they report " + known + ")");
      }
      out[r][k] = it->second;
    }
  }
  return out;
}

RunModel::RunModel(db::Store& store, const CalibrationSpec& spec, std::int64_t campaign_id,
                   ExecutionOptions options)
    : impl_(std::make_unique<Impl>(store, spec, campaign_id, std::move(options))) {}

RunModel::~RunModel() = default;

json RunModel::scene_at(std::size_t s, const std::vector<double>& p, int replicate) const {
  return resolved_scene(impl_->spec, s, p, replicate);
}

std::vector<std::vector<double>> RunModel::evaluate(const std::vector<EvalRequest>& batch) {
  auto& m = *impl_;
  m.check_active();
  std::vector<std::vector<std::string>> hashes(batch.size());
  const auto to_run = m.missing_runs(batch, hashes);
  if (!to_run.empty()) m.run(to_run);
  return m.target_values(hashes);
}

}  // namespace ss::calibration
