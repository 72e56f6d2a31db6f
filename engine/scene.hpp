#pragma once
// Scenes are JSON. Parsing validates everything before anything runs (bad input changes
// nothing); running a parsed scene returns a Result with {status, reason, metrics, series,
// timings}.
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "engine/input_error.hpp"
#include "engine/dem/system.hpp"
#include "engine/util/clock.hpp"

namespace ss {

struct Result {
  RunOutcome status = RunOutcome::Ok;
  std::string reason;
  json metrics = json::object();
  json series = json::object();
  json timings = json::object();
  json to_json() const;
};

struct RunProgress {
  std::string phase;
  double sim_time_s = 0;
  double fraction = 0;  // of the whole run, in [0, 1]
  double particle_steps_per_s = 0;
  double eta_s = -1;
};

// Where and how often a run writes checkpoints (engine/scenes/run_checkpoints.hpp). How a run
// is executed, not what it computes: none of it is part of the scene or its hash.
struct CheckpointOptions {
  std::string dir;          // empty: no checkpoints, and nothing resumed
  int64_t every_steps = 0;  // 0: not by steps
  double every_s = 0;       // wall-clock seconds; 0: not by time
  std::string scene_hash;   // of the resolved scene: a checkpoint of another scene is skipped
};

struct RunOptions {
  int threads = 1;
  std::string out_dir;  // where a scene may write extra files (final state, snapshots)
  std::function<void(const RunProgress&)> progress;  // called every few hundred ms at most
  const std::atomic<bool>* cancel = nullptr;       // set asynchronously to stop at a step boundary
  CheckpointOptions checkpoint;
  std::function<void(int64_t step)> resumed;  // called once a run resumed from a checkpoint
};

// Parameters every scene shares (physics.md / spreading-scene.md names).
struct CommonScene {
  std::string kind;
  Material material;
  ContactTable contact;         // as resolved for the simulation (surface energy scaled)
  ContactTable contact_input;   // as given, at the reference modulus
  double dt_fraction = 0.1;
  std::optional<double> dt_s;
  uint64_t seed = 1;
  // Replicate index: 0 is the run itself; k > 0 replays the same initial state with a tiny
  // seeded perturbation (a replicate "from the same initial state").
  int64_t replicate = 0;
  double gamma_reference_E = 2e8;
  double overlap_abort = 0.05;
  double max_speed = 100.0;
  double gravity = 9.81;
  bool general_kernel = false;  // "kernel": "general" compiles every effect in (for comparisons)
};

// Reads the shared keys; `r` keeps track of what was read so the kind can finish().
CommonScene parse_common(ObjectReader& r, double default_gravity);
json common_to_json(const CommonScene& c);
SystemConfig make_config(const CommonScene& c, int threads);
// dt from dt_s, or dt_fraction times the system's Rayleigh time.
double resolve_dt(const CommonScene& c, const System& sys);

class Scene {
 public:
  virtual ~Scene() = default;
  virtual Result run(const RunOptions& opts) = 0;
  // Particle and step counts, for estimates (steps may be approximate).
  virtual double estimated_particle_steps() const { return 0; }
  // What the scene will cost before it runs: particles, steps, dt_s, particle_steps and an
  // estimated wall time; null where a kind cannot tell.
  virtual json estimate() const { return nullptr; }
};

std::unique_ptr<Scene> parse_scene(const json& j);  // throws InputError
std::vector<std::string> preset_names();
json preset_scene(const std::string& name);          // throws InputError for unknown names

// Fills timings and the final status of a result from a finished system.
void finish_result(Result& res, const System& sys, double wall_s, int64_t steps);

// Calls opts.progress at most every `interval` seconds of wall time.
class ProgressReporter {
 public:
  ProgressReporter(const RunOptions& opts, size_t particles);
  void update(const std::string& phase, double sim_time, double fraction, int64_t steps_done);
  bool cancelled() const { return opts_.cancel && opts_.cancel->load(); }

 private:
  const RunOptions& opts_;
  size_t particles_;
  double start_, last_ = -1;
  std::string last_phase_;
};

// Kinds, one file each under engine/scenes/.
std::unique_ptr<Scene> parse_collision(ObjectReader& r);
std::unique_ptr<Scene> parse_pull_off(ObjectReader& r);
std::unique_ptr<Scene> parse_rolling(ObjectReader& r);
std::unique_ptr<Scene> parse_packing(ObjectReader& r);
std::unique_ptr<Scene> parse_function(ObjectReader& r);
std::unique_ptr<Scene> parse_spreading(ObjectReader& r);
json preset_collision();
json preset_pull_off();
json preset_rolling();
json preset_packing();
json preset_function();
json preset_spreading(const std::string& name);  // spreading-smoke, -quick, -standard, -paper

}  // namespace ss
