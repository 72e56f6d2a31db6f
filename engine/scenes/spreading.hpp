#pragma once
// `spreading`: the powder-spreading scene of spreading-scene.md (feeding plate, building plate a
// step lower, a blade sweeping the supply across the building plate) with the metrics of
// metrics.md. Public so that a CLI `--estimate` and the tests can read the parsed scene.
#include <optional>
#include <string>
#include <vector>

#include "engine/scene.hpp"
#include "engine/size_distribution.hpp"

namespace ss {

// The scene's own keys, converted to SI (names of spreading-scene.md in the comments).
struct SpreadingParams {
  double supply_length = 0;     // supply_length_mm
  double spreading_length = 0;  // spreading_length_mm
  double width = 0;             // width_um (periodic in y)
  double blade_speed = 0;       // blade_speed_mm_s
  double blind_length = 0;      // blind_length_mm
  double analysis_length = 0;   // analysis_length_mm
  double supply_height = 0;     // supply_height_um (generation box)
  double spreading_height = 0;  // spreading_height_um (step between the plates = blade gap)
  double blade_thickness = 0;   // blade_thickness_um
  double generation_gap = 0;    // generation_gap_um: generation box raised above the feeding plate

  double porosity = 0.5;  // powder.porosity of the generated powder
  double rest_time = 0;   // rest_time_ms: from t = 0 (release included) to the blade's start
  std::optional<double> rest_ke_threshold;  // rest_ke_threshold_J, per particle
  double settle_time = 0;                   // settle_time_ms

  bool record_bed = true, record_segregation = true, record_heap = true, record_flow = true,
       record_blade_force = true;
  int heap_samples = 6;                    // recoating-angle samples over the building plate
  double heap_from = 0.0, heap_to = 0.84;  // heap_sample_range, fractions of spreading_length
  int small_large_samples = 30;            // heap_small_large samples over the blade's travel
  double flow_snapshot_fraction = 0.5;     // blade position of the flow-zone snapshot
  int blade_force_points = 400;            // points of the blade-force series
  int64_t removal_interval = 200;          // removal_interval_steps
  // vtk_snapshots_ms: simulated times of .vtp particle snapshots (ascending; none by default),
  // written as OUT/snapshots/particles_NNNN.vtp with the collection OUT/snapshots/particles.pvd.
  std::vector<double> vtk_times;

  // Derived at parse time.
  int64_t particles = 0;  // (1 - porosity) * box volume / mean particle volume
  double d_min = 0;       // smallest diameter the distribution can draw [m]
  double d_max = 0;       // largest [m]
};

class SpreadingScene : public Scene {
 public:
  SpreadingScene(CommonScene common, SpreadingParams params, SizeDistribution powder_um);

  Result run(const RunOptions& opts) override;
  double estimated_particle_steps() const override;
  // {particles, dt_s, steps: {release_rest, spreading, settle, total}, particle_steps,
  //  simulated_time_s}; dt from the smallest diameter the distribution can draw, the rest at
  // its full length (an early end through rest_ke_threshold_J only shortens the run).
  json estimate() const override;

  // Bed metrics (height/density grid, D43 profile) of a final particle state from any DEM
  // code, for this scene's geometry. Bed particles: centre over the building plate, z >= 0.
  // d43_rel is relative to the D43 of the powder this scene generates from its seed.
  json analyze_state(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const std::vector<double>& r) const;

  const CommonScene& common() const { return c_; }
  const SpreadingParams& params() const { return p_; }

 private:
  double estimated_dt() const;

  CommonScene c_;
  SpreadingParams p_;
  SizeDistribution powder_;  // diameters in um
};

}  // namespace ss
