#pragma once
// `spreading`: the powder-spreading scene of spreading-scene.md (feeding plate, building plate a
// step lower, a blade sweeping the supply across the building plate) with the metrics of
// metrics.md. Public so that a CLI `--estimate`, `analyze` and the tests can read the parsed
// scene. Its parts live beside it: params (keys), presets, setup (generation, plates, blade,
// bed region), phases, samplers, final_analysis, vtk_snapshots.
#include <vector>

#include "engine/scene.hpp"
#include "engine/scenes/spreading/params.hpp"
#include "engine/size_distribution.hpp"

namespace ss {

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
