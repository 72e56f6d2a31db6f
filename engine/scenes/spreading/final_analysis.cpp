// The analysis of a spreading run's final state; see final_analysis.hpp.
#include "engine/scenes/spreading/final_analysis.hpp"

#include "engine/analysis/segregation.hpp"

namespace ss {
namespace {

// The final particle classes: deposited particles with arrays of their own, and the two
// parts of the heap class that are also reported on their own.
struct PlateCensus {
  OwnedParticles bed;
  size_t on_supply = 0;   // left over the feeding plate
  size_t beyond_end = 0;  // past the far end of the building plate, not yet removed
};

PlateCensus take_census(const ParticleStore& p, const SpreadingParams& P, double blade_front) {
  PlateCensus c;
  for (size_t i = 0; i < p.size(); ++i) {
    if (over_building_plate(P, p.x[i], p.z[i]) && p.x[i] < blade_front)
      c.bed.add(p, i);
    else if (p.x[i] < 0.0)
      ++c.on_supply;
    else if (p.x[i] > P.spreading_length || p.z[i] < 0.0)
      ++c.beyond_end;
  }
  return c;
}

void write_generation(json& m, const SupplyPowder& s, const SpreadingParams& P) {
  const double height = s.top_z - s.box_floor_z;
  m["generation_height_um"] = height * 1e6;
  m["generation_porosity"] = 1.0 - s.solid_volume / (P.supply_length * P.width * height);
  m["powder_D10_um"] = s.D10 * 1e6;
  m["powder_D50_um"] = s.D50 * 1e6;
  m["powder_D90_um"] = s.D90 * 1e6;
  m["powder_d_min_um"] = 2e6 * s.r_min();
  m["powder_d_max_um"] = 2e6 * s.r_max();
}

void write_phases(json& m, const RunRecord& r) {
  m["rest_end_time_ms"] = r.rest.end_time_s * 1e3;
  m["rest_ended_by_ke_threshold"] = r.rest.ended_by_ke_threshold;
  m["rest_ke_per_particle_J"] = r.rest.ke_per_particle_J;
  m["blade_start_x_mm"] = r.travel.start_x * 1e3;
  m["blade_end_x_mm"] = r.blade_end_x * 1e3;
}

}  // namespace

json bed_quality_json(const analysis::ParticleView& bed, const SpreadingParams& P) {
  return analysis::compute_bed_metrics(bed, bed_region(P)).to_json();
}

json d43_profile_json(const analysis::ParticleView& bed, const SpreadingParams& P,
                      double d43_powder) {
  return analysis::compute_d43_profile(bed, 0.0, P.spreading_length, kD43Box, d43_powder).to_json();
}

void analyse_final_state(json& m, SpreadingRun& run, const SpreadingParams& P,
                         const RunRecord& record) {
  const ParticleStore& p = run.sys().particles();
  const PlateCensus census = take_census(p, P, run.blade_front());
  const size_t deposited = census.bed.size(), heap = p.size() - deposited;
  m["particles_generated"] = record.supply.radii.size();
  m["particles_deposited"] = deposited;
  m["particles_in_heap"] = heap;
  m["particles_left_on_supply"] = census.on_supply;
  m["particles_beyond_plate_end"] = census.beyond_end;
  m["particles_removed"] = run.particles_removed();
  write_generation(m, record.supply, P);
  write_phases(m, record);
  const bool state_ok = run.sys().status() == RunOutcome::Ok;
  if (P.record_bed && state_ok) m.update(bed_quality_json(census.bed.view(), P));
  if (P.record_segregation && state_ok)
    m.update(d43_profile_json(census.bed.view(), P, record.supply.d43));
}

}  // namespace ss
