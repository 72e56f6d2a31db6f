#pragma once
// Bed quality after the final settle (metrics.md "Bed quality"): local height H and local
// packing density phi on a grid of square boxes over the analysis zone of the building plate.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <vector>

#include "engine/util/json_number.hpp"

namespace ss::analysis {

// Structure-of-arrays view of particle state, borrowed from the engine (SI units).
struct ParticleView {
  const double* x;
  const double* y;
  const double* z;
  const double* r;
  size_t n;
  const double* vx = nullptr;  // optional velocities [m/s]
  const double* vy = nullptr;
  const double* vz = nullptr;
  const double* wx = nullptr;  // optional angular velocities [rad/s]
  const double* wy = nullptr;
  const double* wz = nullptr;
};

// The analysis region: x in [x0, x1], y in [margin, width - margin], boxes of side `box`.
// If the lengths are not multiples of `box`, the remainder strip at the far side is dropped.
struct BedRegion {
  double x0 = 0.0;         // [m]
  double x1 = 0.0;         // [m]
  double width = 0.0;      // periodic width W in y [m]
  double plate_z = 0.0;    // top of the building plate [m]
  double margin = 50e-6;   // removed at each periodic side [m]
  double box = 100e-6;     // box side a [m]
  bool periodic_y = true;  // also count periodic images at y +- W
};

// A row-major grid over the region: values[iy * nx + ix], box (ix, iy) spans
// x in [x0 + ix*box, x0 + (ix+1)*box], y in [y0 + iy*box, ...].
struct BoxGrid {
  size_t nx = 0;
  size_t ny = 0;
  double box = 0.0;  // [m]
  double x0 = 0.0;   // [m]
  double y0 = 0.0;   // [m]
  std::vector<double> values;
  // `scale` converts the stored SI values to the unit of the key (1e6 for um).
  nlohmann::json to_json(double scale) const;
};

struct BedMetrics {
  double H_mean = 0.0;  // [m], population statistics over all boxes, empty ones included
  double H_std = 0.0;   // [m]
  double phi_mean = 0.0;
  double phi_std = 0.0;
  size_t empty_boxes = 0;
  BoxGrid H_map;       // [m] above the plate
  BoxGrid phi_map;     // [-]
  BoxGrid volume_map;  // [m^3] particle volume inside each box (not exported)
  // Keys: H_mean_um, H_std_um, phi_mean, phi_std, empty_boxes, H_map_um, phi_map.
  nlohmann::json to_json() const;
};

// Caller excludes removed particles and those with centres below the plate. O(N): every
// particle visits only the few boxes its footprint overlaps.
BedMetrics compute_bed_metrics(const ParticleView& particles, const BedRegion& region);

// Exact volume of the sphere inside the vertical prism [x_lo,x_hi] x [y_lo,y_hi] above
// z_floor (closed forms where the clip allows, else adaptive Gauss over x of the closed-form
// clipped slice area; relative error well below 1e-9).
double sphere_volume_in_prism(double cx, double cy, double cz, double r, double x_lo, double x_hi,
                              double y_lo, double y_hi, double z_floor);

// Highest point (z) of the part of the sphere lying over the rectangle; -infinity if the
// sphere does not overlap it (touching counts as not overlapping).
double sphere_top_over_rect(double cx, double cy, double cz, double r, double x_lo, double x_hi,
                            double y_lo, double y_hi);

}  // namespace ss::analysis
