#pragma once
// The analysis of a spreading run's final state (metrics.md): the particle classes, the
// generation and phase metrics, the bed's height/density grid and its D43 profile.
//
// Particle classes at the end (each particle in exactly one, so deposited + heap + removed =
// generated):
//   removed:   taken out during the run or by the final pass: centre more than one largest
//              diameter past the far end of the building plate, or below z = -d_max (fell off
//              an edge);
//   deposited: centre over the building plate (0 <= x <= L_spreading), z >= 0, and behind
//              the blade's front face (all of the plate once the blade has passed its end);
//   heap:      everything else still in the system: in front of the blade (the heap and any
//              ejected particles), hanging or falling beyond the plate's far end but not yet
//              past the removal line, and powder left over the feeding plate (x < 0); the last
//              two are also reported on their own.
#include <cstddef>

#include "engine/analysis/bed_metrics.hpp"
#include "engine/scene.hpp"
#include "engine/scenes/spreading/params.hpp"
#include "engine/scenes/spreading/particle_views.hpp"
#include "engine/scenes/spreading/phases.hpp"
#include "engine/scenes/spreading/samplers.hpp"
#include "engine/scenes/spreading/setup.hpp"

namespace ss {

// metrics.md bed quality (H and phi over the bed region) of the given bed particles.
json bed_quality_json(const analysis::ParticleView& bed, const SpreadingParams& P);
// metrics.md D43 profile along the building plate, relative to the powder's D43.
json d43_profile_json(const analysis::ParticleView& bed, const SpreadingParams& P,
                      double d43_powder);

// What a run's phases produced, for the metrics of the final state.
struct RunRecord {
  const SupplyPowder& supply;
  const RestOutcome& rest;
  const BladeTravel& travel;
  double blade_end_x = 0;  // the blade front's final position [m]
};

// Classifies the particles still in the system and writes the counts, the generation and
// phase metrics, and (from a sound state, where asked for) the bed quality and D43 profile.
void analyse_final_state(json& metrics, SpreadingRun& run, const SpreadingParams& P,
                         const RunRecord& record);

}  // namespace ss
