// The spreading presets: the reference scene of spreading-scene.md (spreading-paper) and the
// fidelity levels spreading-smoke, -quick and -standard, every knob written out.
#include "engine/scene.hpp"
#include "engine/scenes/common_presets.hpp"

namespace ss {
namespace {

// The reference scene of spreading-scene.md (Tables 2 and 3).
json reference_spreading() {
  json j = reference_common("spreading", 9.81);
  j["supply_length_mm"] = 15.0;
  j["spreading_length_mm"] = 15.0;
  j["width_um"] = 500.0;
  j["blade_speed_mm_s"] = 50.0;
  j["blind_length_mm"] = 4.0;
  j["analysis_length_mm"] = 9.0;
  j["supply_height_um"] = 90.0;
  j["spreading_height_um"] = 60.0;
  j["blade_thickness_um"] = 100.0;
  j["generation_gap_um"] = 5.0;
  j["powder"] = {{"D10_um", 10.0},  {"D50_um", 18.0},   {"D90_um", 32.0},
                 {"d_min_um", 5.0}, {"d_max_um", 70.0}, {"porosity", 0.5}};
  j["rest_time_ms"] = 300.0;
  j["settle_time_ms"] = 100.0;
  j["record"] = {"bed", "segregation", "heap", "flow", "blade_force"};
  j["heap_samples"] = 6;
  j["heap_sample_range"] = {0.0, 0.84};
  j["heap_small_large_samples"] = 30;
  j["flow_snapshot_fraction"] = 0.5;
  j["blade_force_points"] = 400;
  j["removal_interval_steps"] = 200;
  return j;
}

// The fidelity knobs of spreading-scene.md that the levels change.
struct FidelityLevel {
  double supply_length_mm, spreading_length_mm, blind_length_mm, analysis_length_mm, width_um;
  double d_min_um;
  double E_Pa;  // surface energy scales with (E / 2e8)^(2/5)
  double dt_fraction, rest_time_ms, settle_time_ms;
};

void set_level(json& j, const FidelityLevel& l) {
  j["supply_length_mm"] = l.supply_length_mm;
  j["spreading_length_mm"] = l.spreading_length_mm;
  j["blind_length_mm"] = l.blind_length_mm;
  j["analysis_length_mm"] = l.analysis_length_mm;
  j["width_um"] = l.width_um;
  j["powder"]["d_min_um"] = l.d_min_um;
  j["material"]["E_Pa"] = l.E_Pa;
  j["dt_fraction"] = l.dt_fraction;
  j["rest_time_ms"] = l.rest_time_ms;
  j["settle_time_ms"] = l.settle_time_ms;
}

// Short plates (up to about 1 mm): fewer samples, and the heap (about 0.3 mm long) must still
// end on the plate.
void set_short_plate(json& j, double d_max_um) {
  j["powder"]["d_max_um"] = d_max_um;
  j["heap_samples"] = 4;
  j["heap_sample_range"] = {0.0, 0.4};
  j["heap_small_large_samples"] = 10;
  j["blade_force_points"] = 100;
}

}  // namespace

// Between levels only the fidelity knobs of spreading-scene.md change (lengths, width,
// truncation, modulus, dt fraction, rest and settle), plus the heap-sampling range that a short
// plate needs; gap, heights, blade, powder D-values, contacts and blade speed stay those of the
// reference.
json preset_spreading(const std::string& name) {
  json j = reference_spreading();
  if (name == "spreading-smoke") {
    // CI: seconds. Large, few particles, a soft modulus and the shortest rest that covers the
    // release; four recoating-angle samples.
    set_level(j, {.supply_length_mm = 0.6,
                  .spreading_length_mm = 0.6,
                  .blind_length_mm = 0.15,
                  .analysis_length_mm = 0.4,
                  .width_um = 200.0,
                  .d_min_um = 15.0,
                  .E_Pa = 2e6,
                  .dt_fraction = 0.2,
                  .rest_time_ms = 6.0,
                  .settle_time_ms = 3.0});
    set_short_plate(j, 40.0);
  } else if (name == "spreading-quick") {
    // From the fidelity study (experiments/accuracy, README "Accuracy against time"): per knob
    // the cheapest setting whose metrics stay within 2 replicate spreads of the finest one
    // measured, with the overlap criterion of physics.md (< 0.01) met: E 2e7 (2e6 broke the
    // criterion, 0.024, and changed the OAT conclusions), dt 0.3, a 0.9 mm supply (0.6 moved
    // D43), d_min 12 um (15 moved RA_attack), the smoke plate, width, d_max, rest and settle.
    set_level(j, {.supply_length_mm = 0.9,
                  .spreading_length_mm = 0.6,
                  .blind_length_mm = 0.15,
                  .analysis_length_mm = 0.4,
                  .width_um = 200.0,
                  .d_min_um = 12.0,
                  .E_Pa = 2e7,
                  .dt_fraction = 0.3,
                  .rest_time_ms = 6.0,
                  .settle_time_ms = 3.0});
    set_short_plate(j, 40.0);
  } else if (name == "spreading-standard") {
    // Every knob at the finest setting the fidelity study's ladder measured (README "Accuracy
    // against time"), so that a campaign here is the study's finest affordable level: width
    // 300 um, supply and plate 0.9 mm, d_min 12 um, d_max 50 um, rest 10 ms, settle 6 ms; and
    // E 6e7 with dt 0.2 instead of the ladder's 2e8 and 0.05, both within 2 spreads of those at
    // a sixth of their cost, with the overlap criterion met with margin (0.0059 at 6e7 against
    // 0.0081 at 2e7). The previous standard (3 mm supply and plate, d_min 10, d_max 60, E 2e7,
    // dt 0.3; 26 CPU-min a run) went unstable in 1 of 2 runs (overlap 0.05).
    set_level(j, {.supply_length_mm = 0.9,
                  .spreading_length_mm = 0.9,
                  .blind_length_mm = 0.15,
                  .analysis_length_mm = 0.4,
                  .width_um = 300.0,
                  .d_min_um = 12.0,
                  .E_Pa = 6e7,
                  .dt_fraction = 0.2,
                  .rest_time_ms = 10.0,
                  .settle_time_ms = 6.0});
    set_short_plate(j, 50.0);
  } else if (name != "spreading-paper") {
    throw InputError("preset", "unknown spreading preset \"" + name + "\"");
  }
  return j;
}

}  // namespace ss
