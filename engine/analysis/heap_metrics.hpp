#pragma once
// The heap in front of the blade (metrics.md "Heap in front of the blade: recoating angles")
// and the flow zones inside it (metrics.md "Flow zones").
#include <array>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "engine/analysis/bed_metrics.hpp"

namespace ss::analysis {

struct HeapGeometry {
  double blade_front_x = 0.0;  // x of the blade's front (+x) face [m]
  double floor_z = 0.0;        // top of the plate under the heap [m]
  double width = 0.0;          // periodic width in y [m]; 0 = not periodic
  double bin = 5e-6;           // profile resolution along x [m]
  double contact_gap = 1e-6;   // surfaces closer than this count as touching [m]
  double half_width = 200e-6;  // moving-average half-width, also the slope baseline [m]
};

// One sample of the heap at one blade position. Angles are NaN when there is no heap.
struct HeapSample {
  double blade_x = 0.0;    // [m]
  double H_heap = 0.0;     // [m] profile height in the first bin at the blade face
  double L_heap = 0.0;     // [m] blade face to the first point without powder
  double RA_HL_deg = 0.0;  // atan(H_heap / L_heap)
  double RA_attack_deg = 0.0;
  size_t heap_particles = 0;
  size_t outliers_dropped = 0;  // particles in front of the blade not connected to the heap
  nlohmann::json to_json() const;
};

struct HeapResult {
  HeapSample sample;
  std::vector<size_t> heap_indices;     // into the ParticleView
  std::vector<size_t> outlier_indices;  // ejected: in front of the blade, detached from heap
  double bin = 0.0;                     // [m]
  std::vector<double> profile;          // [m] raw top surface per bin, bins [0, L_heap)
  std::vector<double> smoothed;         // [m] adaptive moving average of `profile`
  // Key heap_profile: distance from the blade and both heights, for a dashboard.
  nlohmann::json profile_json() const;
};

// The heap is the set of particles in front of the blade face that are connected, through
// chains of touching particles (periodic in y), to a particle touching the blade face.
// Everything else in front of the blade (ejected particles, flying or landed ahead of the
// heap) is an outlier: dropped from the profile and counted. O(N) with a cell grid.
// Meant for blade positions over the building plate (the supply is then behind the blade).
HeapResult measure_heap(const ParticleView& particles, const HeapGeometry& geometry);

// Moving average over bins of width `bin` with half-width hw = min(half_width, length - s) at
// distance s from the blade: symmetric and narrowed near the heap's end so it never reaches
// past it (a straight profile is kept exactly there), cut off at the blade face. Near the
// blade the one-sided window flattens the profile, which can only lower the steepest slope;
// narrowing there instead would expose the raw particle staircase.
std::vector<double> adaptive_moving_average(std::span<const double> heights, double bin,
                                            double half_width, double length);

// Largest descending slope angle [deg] between two profile points `separation` apart
// (shortened to the profile length for small heaps); NaN for fewer than two points.
double steepest_descent_angle_deg(std::span<const double> smoothed, double bin, double separation);

struct RecoatingAngleSummary {
  double RA_HL_deg = 0.0;        // linear regression over blade fraction, at 100 %
  double RA_HL_slope_deg = 0.0;  // slope of that regression [deg per full spreading length]
  size_t RA_HL_samples = 0;
  double RA_attack_deg = 0.0;      // mean of samples beyond `attack_from_fraction`
  double RA_attack_std_deg = 0.0;  // sample standard deviation (n - 1); 0 for one sample
  size_t RA_attack_samples = 0;
  size_t outliers_dropped = 0;  // sum over the samples
  std::vector<HeapSample> series;
  double plate_x0 = 0.0;
  double spreading_length = 0.0;
  // Keys: RA_HL_deg, RA_HL_slope_deg, RA_HL_samples, RA_attack_deg, RA_attack_std_deg,
  // RA_attack_samples, outliers_dropped, RA_series (each with blade_fraction).
  nlohmann::json to_json() const;
};

// Blade fraction of a sample = (blade_x - plate_x0) / spreading_length. Samples with NaN
// angles (no heap) are left out of the statistics but kept in the series.
RecoatingAngleSummary summarise_recoating_angles(std::span<const HeapSample> samples,
                                                 double plate_x0, double spreading_length,
                                                 double attack_from_fraction = 0.2);

// Flow zones. The bands are our reading of metrics.md: "moving with the blade" is a linear
// speed within +-20 % of the blade speed; surface speed |w| R below 1 mm/s is quasi-static,
// above 20 mm/s rolling, and everything between (the 1-10 mm/s band and the gap up to
// 20 mm/s) unstable.
struct FlowZoneThresholds {
  double with_blade_band = 0.2;          // relative to the blade speed
  double surface_static_below = 1e-3;    // [m/s]
  double surface_rolling_above = 20e-3;  // [m/s]
};

enum class LinearZone : std::uint8_t { quasi_static = 0, avalanche = 1, deceleration = 2 };
enum class SurfaceZone : std::uint8_t { quasi_static = 0, unstable = 1, rolling = 2 };

struct FlowZones {
  double blade_speed = 0.0;  // [m/s]
  std::vector<size_t> indices;
  std::vector<double> speed;          // |v| in the plate frame [m/s]
  std::vector<double> surface_speed;  // |w| R [m/s]
  std::vector<LinearZone> linear;
  std::vector<SurfaceZone> surface;
  std::array<size_t, 3> linear_counts{};
  std::array<size_t, 3> surface_counts{};
  double fraction(LinearZone zone) const;  // NaN for an empty set
  double fraction(SurfaceZone zone) const;
  // Key flow_zones: {particles, linear: {quasi_static, avalanche, deceleration},
  // surface: {quasi_static, unstable, rolling}} as fractions.
  nlohmann::json to_json() const;
  // Key flow_snapshot: per-particle x_mm, z_um, speed_mm_s, surface_speed_mm_s, zones.
  nlohmann::json snapshot_json(const ParticleView& particles) const;
};

// Needs velocities and angular velocities; `subset` indexes the heap particles.
FlowZones classify_flow_zones(const ParticleView& particles, std::span<const size_t> subset,
                              double blade_speed, const FlowZoneThresholds& thresholds = {});

}  // namespace ss::analysis
