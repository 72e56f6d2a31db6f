// Reading and validation of the spreading scene's keys (spreading-scene.md): every error names
// the field and the allowed range, and cross-field checks run once every key was read.
#include "engine/scenes/spreading/params.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace ss {
namespace {

// Scene keys of the powder distribution, in um inside the SizeDistribution: errors from it name
// "powder.D10"; map them to the scene's key names.
std::string powder_field(const std::string& f) {
  for (const char* k : {"D10", "D50", "D90", "d_min", "d_max"})
    if (f == std::string("powder.") + k) return f + "_um";
  if (f.rfind("powder.classes[", 0) == 0) {
    const auto close = f.find(']');
    const std::string head = f.substr(0, close + 1), tail = f.substr(close + 1);
    return head + (tail == ".diameter" ? "[0]" : tail == ".fraction" ? "[1]" : tail);
  }
  return f;
}

// "classes": a table of [diameter_um, volume_fraction] pairs, truncated by d_min_um / d_max_um.
SizeDistribution read_class_table(ObjectReader& pw) {
  const json& cl = pw.raw("classes");
  if (!cl.is_array() || cl.empty())
    throw InputError(pw.path_of("classes"),
                     "must be a non-empty array of [diameter_um, volume_fraction] pairs");
  const double lo = pw.number_or("d_min_um", 0.0, 0.0, 1e5);
  const double hi = pw.number_or("d_max_um", 1e5, 0.0, 1e5);
  std::vector<SizeClass> classes;
  for (size_t k = 0; k < cl.size(); ++k) {
    const std::string at = pw.path_of("classes") + "[" + std::to_string(k) + "]";
    if (!cl[k].is_array() || cl[k].size() != 2)
      throw InputError(at, "must be a pair [diameter_um, volume_fraction]");
    const double d = check_number(cl[k][0], at + "[0]", 1e-3, 1e5);
    const double f = check_number(cl[k][1], at + "[1]", 0.0, 1e12);
    // d_min_um / d_max_um truncate a table by dropping the classes outside them.
    if (d >= lo && d <= hi) classes.push_back({d, f});
  }
  if (classes.empty())
    throw InputError(pw.path_of("classes"), "no class lies within [d_min_um, d_max_um]");
  pw.finish();
  return SizeDistribution::from_volume_table(classes, "powder");
}

// D10_um / D50_um / D90_um with the truncation d_min_um / d_max_um.
SizeDistribution read_quantiles(ObjectReader& pw) {
  const double d10 = pw.number_excl("D10_um", 0, true, 1e5, false);
  const double d50 = pw.number_excl("D50_um", 0, true, 1e5, false);
  const double d90 = pw.number_excl("D90_um", 0, true, 1e5, false);
  // Truncation is required: without d_min the smallest particle (hence dt) is unbounded.
  const double lo = pw.number_excl("d_min_um", 0, true, 1e5, false);
  const double hi = pw.number_excl("d_max_um", 0, true, 1e5, false);
  pw.finish();
  return SizeDistribution::from_volume_quantiles(d10, d50, d90, lo, hi, "powder");
}

double positive(ObjectReader& r, const char* key, double scale, double hi) {
  return r.number_excl(key, 0, true, hi, false) * scale;
}

void read_geometry(ObjectReader& r, SpreadingParams& P) {
  P.supply_length = positive(r, "supply_length_mm", 1e-3, 1e3);
  P.spreading_length = positive(r, "spreading_length_mm", 1e-3, 1e3);
  P.width = positive(r, "width_um", 1e-6, 1e6);
  P.blade_speed = positive(r, "blade_speed_mm_s", 1e-3, 1e5);
  P.blind_length = r.number("blind_length_mm", 0.0, 1e3) * 1e-3;
  P.analysis_length = positive(r, "analysis_length_mm", 1e-3, 1e3);
  P.supply_height = positive(r, "supply_height_um", 1e-6, 1e6);
  P.spreading_height = positive(r, "spreading_height_um", 1e-6, 1e6);
  P.blade_thickness = positive(r, "blade_thickness_um", 1e-6, 1e6);
  P.generation_gap = r.number_or("generation_gap_um", 5.0, 0.0, 1e6) * 1e-6;
}

void read_phase_times(ObjectReader& r, SpreadingParams& P) {
  P.rest_time = r.number("rest_time_ms", 0.0, 1e5) * 1e-3;
  if (r.has("rest_ke_threshold_J"))
    P.rest_ke_threshold = r.number_excl("rest_ke_threshold_J", 0, true, 1.0, false);
  P.settle_time = r.number("settle_time_ms", 0.0, 1e5) * 1e-3;
}

// "record": which metric groups to compute; all of them when absent.
void read_record_list(ObjectReader& r, SpreadingParams& P) {
  if (!r.has("record")) return;
  const json& rec = r.raw("record");
  if (!rec.is_array())
    throw InputError(
        r.path_of("record"),
        "must be an array of \"bed\", \"segregation\", \"heap\", \"flow\", \"blade_force\"");
  P.record_bed = P.record_segregation = P.record_heap = P.record_flow = P.record_blade_force =
      false;
  for (size_t k = 0; k < rec.size(); ++k) {
    const std::string s = rec[k].is_string() ? rec[k].get<std::string>() : "";
    bool* flag = s == "bed"           ? &P.record_bed
                 : s == "segregation" ? &P.record_segregation
                 : s == "heap"        ? &P.record_heap
                 : s == "flow"        ? &P.record_flow
                 : s == "blade_force" ? &P.record_blade_force
                                      : nullptr;
    if (!flag)
      throw InputError(
          r.path_of("record") + "[" + std::to_string(k) + "]",
          "must be one of \"bed\", \"segregation\", \"heap\", \"flow\", \"blade_force\"");
    *flag = true;
  }
}

void read_sampling(ObjectReader& r, SpreadingParams& P) {
  P.heap_samples = static_cast<int>(r.integer_or("heap_samples", 6, 1, 1000));
  if (r.has("heap_sample_range")) {
    const auto v = r.numbers("heap_sample_range", 2, 2, 0.0, 1.0);
    if (v[1] < v[0])
      throw InputError(r.path_of("heap_sample_range"), "must be [from, to] with from <= to");
    P.heap_from = v[0], P.heap_to = v[1];
  }
  P.small_large_samples = static_cast<int>(r.integer_or("heap_small_large_samples", 30, 1, 10000));
  P.flow_snapshot_fraction = r.number_or("flow_snapshot_fraction", 0.5, 0.0, 1.0);
  P.blade_force_points = static_cast<int>(r.integer_or("blade_force_points", 400, 1, 1000000));
  P.removal_interval = r.integer_or("removal_interval_steps", 200, 1, 1000000);
}

void read_vtk_times(ObjectReader& r, SpreadingParams& P) {
  if (!r.has("vtk_snapshots_ms")) return;
  P.vtk_times = r.numbers("vtk_snapshots_ms", 0, 1000, 0.0, 1e5);
  for (size_t k = 1; k < P.vtk_times.size(); ++k)
    if (!(P.vtk_times[k] > P.vtk_times[k - 1]))
      throw InputError(r.path_of("vtk_snapshots_ms") + "[" + std::to_string(k) + "]",
                       "snapshot times must increase strictly, got " +
                           format_number(P.vtk_times[k]) + " after " +
                           format_number(P.vtk_times[k - 1]));
  for (double& t : P.vtk_times) t *= 1e-3;
}

// The analysis zone must lie on the plate; the periodic width must hold the largest particle
// twice and, for the bed metrics, one box between the margins.
void check_geometry(const SpreadingParams& P) {
  if (P.blind_length + P.analysis_length > P.spreading_length * (1 + 1e-9))
    throw InputError("analysis_length_mm",
                     "blind_length_mm + analysis_length_mm (" +
                         format_number((P.blind_length + P.analysis_length) * 1e3) +
                         ") must not exceed spreading_length_mm (" +
                         format_number(P.spreading_length * 1e3) + ")");
  if (!(P.width > 2.0 * P.d_max))
    throw InputError("width_um", "must exceed twice the largest diameter (d_max " +
                                     format_number(P.d_max * 1e6) + " um), got " +
                                     format_number(P.width * 1e6));
  if (P.record_bed) {
    if (P.width - 2 * kBedMargin < kBedBox * (1 - 1e-9))
      throw InputError("width_um",
                       "must be >= 200 um for the bed metrics (50 um margins and one "
                       "100 um box); got " +
                           format_number(P.width * 1e6));
    if (P.analysis_length < kBedBox * (1 - 1e-9))
      throw InputError("analysis_length_mm", "must be >= 0.1 (one 100 um box) for the bed metrics");
  }
}

// Particles the supply box holds at the powder's porosity, within what the engine accepts.
int64_t supply_particle_count(const SpreadingParams& P, const SizeDistribution& powder_um) {
  const double mean_v = powder_um.mean_particle_volume() * 1e-18;
  const double n = (1.0 - P.porosity) * P.supply_length * P.width * P.supply_height / mean_v;
  if (!(n >= 1.0))
    throw InputError("powder.porosity", "the supply box holds no particle at this porosity (" +
                                            format_number(n) + " expected)");
  if (n > 5e7)
    throw InputError("supply_length_mm", "the supply would hold " + format_number(n) +
                                             " particles, above the 5e7 the engine accepts");
  return std::llround(n);
}

}  // namespace

SizeDistribution read_powder(ObjectReader& pw, double& porosity) {
  porosity = pw.number_excl("porosity", 0.26, false, 1.0, true);
  try {
    return pw.has("classes") ? read_class_table(pw) : read_quantiles(pw);
  } catch (const InputError& e) {
    const std::string f = powder_field(e.field());
    if (f == e.field()) throw;
    const std::string what = e.what();
    throw InputError(f, what.substr(std::min(what.size(), e.field().size() + 2)));
  }
}

SpreadingParams read_spreading_keys(ObjectReader& r) {
  SpreadingParams P;
  read_geometry(r, P);
  read_phase_times(r, P);
  read_record_list(r, P);
  read_sampling(r, P);
  read_vtk_times(r, P);
  return P;
}

void derive_and_check(SpreadingParams& P, const SizeDistribution& powder_um) {
  P.d_min = powder_um.min_diameter() * 1e-6;
  P.d_max = powder_um.max_diameter() * 1e-6;
  check_geometry(P);
  P.particles = supply_particle_count(P, powder_um);
}

}  // namespace ss
