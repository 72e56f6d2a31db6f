#pragma once
// The spreading scene's own keys (spreading-scene.md names), converted to SI, and their
// reading and validation from scene JSON.
#include <cstdint>
#include <optional>
#include <vector>

#include "engine/input_error.hpp"
#include "engine/size_distribution.hpp"

namespace ss {

// Regions of metrics.md that the validation and the analysis share.
inline constexpr double kBedMargin = 50e-6;  // bed region: removed at each periodic side [m]
inline constexpr double kBedBox = 100e-6;    // bed region: box side [m]
inline constexpr double kD43Box = 500e-6;    // segregation boxes along x [m]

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

// The scene's keys other than the common ones and "powder", in the order they are checked.
SpreadingParams read_spreading_keys(ObjectReader& r);
// The "powder" object: the size distribution (diameters in um) and its porosity.
SizeDistribution read_powder(ObjectReader& pw, double& porosity);
// Fills the derived fields and refuses geometry that the analysis or the periodic box cannot
// use (checks across fields, after every key was read).
void derive_and_check(SpreadingParams& P, const SizeDistribution& powder_um);

}  // namespace ss
