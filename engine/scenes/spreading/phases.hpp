#pragma once
// The phases of a spreading run (spreading-scene.md "Phases of a run"): release and rest on
// the feeding plate, the blade's sweep, settle. A SpreadingRun holds what the phases share:
// the system with its plates and blade, the step and work counters, progress and
// cancellation, the removal of escaped powder, the VTK snapshots, the sweep's samplers, and
// the checkpoints: each phase's loop has a pause point at its top where a checkpoint may be
// written, and a run resumed from one re-enters the phase it was in there.
#include <cstddef>
#include <cstdint>
#include <optional>

#include "engine/scene.hpp"
#include "engine/scenes/run_checkpoints.hpp"
#include "engine/scenes/spreading/params.hpp"
#include "engine/scenes/spreading/samplers.hpp"
#include "engine/scenes/spreading/setup.hpp"
#include "engine/scenes/spreading/vtk_snapshots.hpp"

namespace ss {

struct RestOutcome {
  double end_time_s = 0;               // simulated time at the end of the rest
  double ke_per_particle_J = 0;        // kinetic energy per particle then
  bool ended_by_ke_threshold = false;  // rest_ke_threshold_J ended it before rest_time_ms
};

// Where a run is: its phase and what the phases before it left for the ones after.
struct SpreadingProgress {
  enum class Phase : uint8_t { rest, sweep, settle, analysis } phase = Phase::rest;
  RestOutcome rest;         // once the rest is over
  BladeTravel travel;       // once the blade started
  int64_t sweep_steps = 0;  // steps of the sweep done
  double blade_end_x = 0;   // front of the blade when it stopped
  int64_t settle_end = 0;   // the step at which the settle ends
};

class SpreadingRun {
 public:
  // Sets up the system around the generated supply; `planned_steps` is the estimate's total,
  // for progress until the sweep's length is known.
  SpreadingRun(const CommonScene& c, const SpreadingParams& P, const RunOptions& opts,
               const SupplyPowder& supply, int64_t planned_steps);

  // With --checkpoint: continues from the newest valid checkpoint there, if any (the phases
  // below then skip what was done).
  void resume_from_checkpoint();
  // Release (free fall of the highest particle onto the feeding plate) and rest, both counted
  // in rest_time_ms; the kinetic-energy threshold can end the rest once the release is over.
  RestOutcome release_and_rest();
  // Places the blade's front just behind the rearmost particle (powder may have slumped
  // backwards during the rest) and sets it moving; it travels until its rear face has passed
  // the end of the building plate. Sets up the sweep's samplers.
  BladeTravel start_blade();
  // Steps the sweep, every step observed by the samplers; stops the blade at the end and
  // returns the final position of its front.
  double sweep();
  void settle();
  // Reports the analysis phase and takes out the powder that escaped since the last removal.
  void begin_analysis();

  System& sys() { return sys_; }
  double blade_front() { return sys_.walls()[blade_].hi.x; }
  int64_t steps_done() const { return done_; }
  double particle_steps() const { return particle_steps_; }
  const RunCheckpoints& checkpoints() const { return checkpoints_; }
  size_t particles_removed() const { return removal_.removed(); }
  const VtkSnapshotSchedule& snapshots() const { return snapshots_; }
  const SweepSamplers& samplers() const { return *samplers_; }

 private:
  // Everything a resumed run needs, for either direction of a checkpoint archive.
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s);
  // At the top of a phase's loop: a checkpoint when due; false once cancelled.
  bool pause_point();
  // Advances up to n steps; false once the run must stop (unstable or cancelled).
  bool advance(int64_t n, const char* phase);
  // Steps until the next removal or snapshot, at most `left`.
  int64_t chunk_to_boundary(int64_t left) const;
  void report_progress(const char* phase);
  void stop_if_cancelled();

  const SpreadingParams& P_;
  const SupplyPowder& supply_;
  System sys_;
  size_t blade_;
  ProgressReporter progress_;
  EscapedPowderRemoval removal_;
  VtkSnapshotSchedule snapshots_;
  std::optional<SweepSamplers> samplers_;
  SpreadingProgress at_;
  RunCheckpoints checkpoints_;
  int64_t rest_steps_, release_steps_, settle_steps_;
  int64_t planned_;
  int64_t done_ = 0;
  double particle_steps_ = 0;
};

}  // namespace ss
