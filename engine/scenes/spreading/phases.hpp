#pragma once
// The phases of a spreading run (spreading-scene.md "Phases of a run"): release and rest on
// the feeding plate, the blade's sweep, settle. A SpreadingRun holds what the phases share:
// the system with its plates and blade, the step and work counters, progress and
// cancellation, the removal of escaped powder and the VTK snapshots.
#include <cstddef>
#include <cstdint>

#include "engine/scene.hpp"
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

class SpreadingRun {
 public:
  // Sets up the system around the generated supply; `planned_steps` is the estimate's total,
  // for progress until the sweep's length is known.
  SpreadingRun(const CommonScene& c, const SpreadingParams& P, const RunOptions& opts,
               const SupplyPowder& supply, int64_t planned_steps);

  // Release (free fall of the highest particle onto the feeding plate) and rest, both counted
  // in rest_time_ms; the kinetic-energy threshold can end the rest once the release is over.
  RestOutcome release_and_rest();
  // Places the blade's front just behind the rearmost particle (powder may have slumped
  // backwards during the rest) and sets it moving; it travels until its rear face has passed
  // the end of the building plate.
  BladeTravel start_blade();
  // Steps the sweep, every step observed by the samplers; stops the blade at the end and
  // returns the final position of its front.
  double sweep(const BladeTravel& travel, SweepSamplers& samplers);
  void settle();
  // Reports the analysis phase and takes out the powder that escaped since the last removal.
  void begin_analysis();

  System& sys() { return sys_; }
  double blade_front() { return sys_.walls()[blade_].hi.x; }
  int64_t steps_done() const { return done_; }
  double particle_steps() const { return particle_steps_; }
  size_t particles_removed() const { return removal_.removed(); }
  const VtkSnapshotSchedule& snapshots() const { return snapshots_; }

 private:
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
  int64_t rest_steps_, release_steps_, settle_steps_;
  int64_t planned_;
  int64_t done_ = 0;
  double particle_steps_ = 0;
};

}  // namespace ss
