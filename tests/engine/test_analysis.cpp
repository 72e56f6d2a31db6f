// Tests of the analysis module against geometry and closed forms (sphere caps, partitions
// by symmetry, D43 by hand, lines of known slope).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "engine/analysis/bed_metrics.hpp"
#include "engine/analysis/heap_metrics.hpp"
#include "engine/analysis/segregation.hpp"

namespace {

using namespace ss::analysis;
constexpr double kPi = std::numbers::pi;
constexpr double um = 1e-6;
constexpr double mm = 1e-3;

double sphere_volume(double r) { return 4.0 / 3.0 * kPi * r * r * r; }
double cap_volume(double r, double h) { return kPi * h * h * (3.0 * r - h) / 3.0; }

// Owns the arrays a ParticleView borrows.
struct Particles {
  std::vector<double> x, y, z, r, vx, vy, vz, wx, wy, wz;
  void add(double px, double py, double pz, double pr) {
    x.push_back(px);
    y.push_back(py);
    z.push_back(pz);
    r.push_back(pr);
    for (auto* v : {&vx, &vy, &vz, &wx, &wy, &wz}) v->push_back(0.0);
  }
  ParticleView view() const {
    ParticleView v{x.data(), y.data(), z.data(), r.data(), x.size()};
    v.vx = vx.data();
    v.vy = vy.data();
    v.vz = vz.data();
    v.wx = wx.data();
    v.wy = wy.data();
    v.wz = wz.data();
    return v;
  }
};

// ---------------------------------------------------------------- sphere geometry

TEST(AnalysisSphereVolume, WholeSphereAndPlaneCutsMatchCaps) {
  const double R = 10 * um;
  const double V = sphere_volume(R);
  // Prism far larger than the sphere: the whole volume.
  EXPECT_NEAR(sphere_volume_in_prism(0, 0, 0, R, -1, 1, -1, 1, -1), V, 1e-12 * V);
  // One vertical plane at distance d from the centre: the far side is a cap of height R - d.
  const double d = 3 * um;
  EXPECT_NEAR(sphere_volume_in_prism(0, 0, 0, R, d, 1, -1, 1, -1), cap_volume(R, R - d), 1e-9 * V);
  EXPECT_NEAR(sphere_volume_in_prism(0, 0, 0, R, -1, 1, -1, -d, -1), cap_volume(R, R - d),
              1e-9 * V);
  // The floor cutting into the sphere removes a cap of height R - d below it.
  EXPECT_NEAR(sphere_volume_in_prism(0, 0, 0, R, -1, 1, -1, 1, -d), V - cap_volume(R, R - d),
              1e-9 * V);
  EXPECT_EQ(sphere_volume_in_prism(0, 0, 0, R, R, 1, -1, 1, -1), 0.0);  // touching only
}

TEST(AnalysisSphereVolume, StraddlingSphereSplitsExactlyBetweenTwoBoxes) {
  const double R = 20 * um, a = 100 * um, d = 7 * um;
  const double cx = a - d, cy = 50 * um, cz = R;  // centre 7 um left of the boundary x = a
  const double left = sphere_volume_in_prism(cx, cy, cz, R, 0, a, 0, a, 0);
  const double right = sphere_volume_in_prism(cx, cy, cz, R, a, 2 * a, 0, a, 0);
  EXPECT_NEAR(left + right, sphere_volume(R), 1e-9 * sphere_volume(R));
  EXPECT_NEAR(right, cap_volume(R, R - d), 1e-9 * sphere_volume(R));
}

TEST(AnalysisSphereVolume, CornerSplitsIntoQuartersWithAndWithoutFloorCut) {
  // Centre on the corner of four boxes: each holds a quarter by symmetry. These clips need
  // the quadrature path (two crossing planes, plus the floor in the second case).
  const double R = 15 * um, a = 100 * um;
  const double V = sphere_volume(R);
  for (double floor_depth : {0.0, 4 * um}) {
    const double cz = R - floor_depth;  // floor at z = 0 cuts floor_depth into the sphere
    const double expected = (V - cap_volume(R, floor_depth)) / 4.0;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
        const double v =
            sphere_volume_in_prism(a, a, cz, R, i * a, (i + 1) * a, j * a, (j + 1) * a, 0.0);
        EXPECT_NEAR(v, expected, 1e-9 * V) << "box " << i << "," << j;
      }
  }
}

TEST(AnalysisSphereVolume, OffCentreBoxesPartitionTheVolumeAboveTheFloor) {
  // Arbitrary position near a corner, with the floor cutting in: the 3x3 boxes around it
  // partition sphere-minus-cap exactly.
  const double R = 23 * um, a = 30 * um, depth = 5.5 * um;
  const double cx = 31.3 * um, cy = 58.1 * um, cz = R - depth;
  double sum = 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      sum += sphere_volume_in_prism(cx, cy, cz, R, i * a, (i + 1) * a, j * a, (j + 1) * a, 0.0);
  const double expected = sphere_volume(R) - cap_volume(R, depth);
  EXPECT_NEAR(sum, expected, 1e-9 * sphere_volume(R));
}

TEST(AnalysisSphereVolume, TopOverRectIsHighestPointOfThePartOverIt) {
  const double R = 20 * um, a = 100 * um, d = 7 * um, cz = 30 * um;
  const double cx = a - d;
  EXPECT_DOUBLE_EQ(sphere_top_over_rect(cx, 50 * um, cz, R, 0, a, 0, a), cz + R);
  EXPECT_NEAR(sphere_top_over_rect(cx, 50 * um, cz, R, a, 2 * a, 0, a),
              cz + std::sqrt(R * R - d * d), 1e-15);
  EXPECT_TRUE(std::isinf(sphere_top_over_rect(cx, 50 * um, cz, R, a + R, 2 * a, 0, a)));
}

// ---------------------------------------------------------------- bed metrics

TEST(AnalysisBed, SquareLayerOfEqualSpheresWithOneEmptyBox) {
  // Region x in [1, 1.5] mm, y in [50, 450] um: 5 x 4 boxes of 100 um. Four spheres of
  // R = 20 um resting on the plate in every box but one, none crossing a box edge.
  BedRegion region;
  region.x0 = 1 * mm;
  region.x1 = 1.5 * mm;
  region.width = 500 * um;
  region.plate_z = 0.2 * mm;
  const double R = 20 * um, a = 100 * um;
  const size_t empty_ix = 2, empty_iy = 1;
  Particles p;
  for (size_t ix = 0; ix < 5; ++ix)
    for (size_t iy = 0; iy < 4; ++iy) {
      if (ix == empty_ix && iy == empty_iy) continue;
      for (double ox : {25 * um, 75 * um})
        for (double oy : {25 * um, 75 * um})
          p.add(region.x0 + ix * a + ox, 50 * um + iy * a + oy, region.plate_z + R, R);
    }
  const BedMetrics m = compute_bed_metrics(p.view(), region);
  ASSERT_EQ(m.H_map.nx, 5u);
  ASSERT_EQ(m.H_map.ny, 4u);
  const double phi_full = 4.0 * sphere_volume(R) / (a * a * 2.0 * R);
  for (size_t iy = 0; iy < 4; ++iy)
    for (size_t ix = 0; ix < 5; ++ix) {
      const size_t k = iy * 5 + ix;
      const bool empty = ix == empty_ix && iy == empty_iy;
      EXPECT_NEAR(m.H_map.values[k], empty ? 0.0 : 2 * R, 1e-12) << ix << "," << iy;
      EXPECT_NEAR(m.phi_map.values[k], empty ? 0.0 : phi_full, 1e-9) << ix << "," << iy;
    }
  EXPECT_EQ(m.empty_boxes, 1u);
  // 19 boxes at (2R, phi_full) and one at 0: mean 19/20 of it, population std sqrt(19)/20.
  EXPECT_NEAR(m.H_mean, 2 * R * 19.0 / 20.0, 1e-12);
  EXPECT_NEAR(m.H_std, 2 * R * std::sqrt(19.0) / 20.0, 1e-12);
  EXPECT_NEAR(m.phi_mean, phi_full * 19.0 / 20.0, 1e-9);
  EXPECT_NEAR(m.phi_std, phi_full * std::sqrt(19.0) / 20.0, 1e-9);

  const nlohmann::json j = m.to_json();
  EXPECT_NEAR(j.at("H_mean_um").get<double>(), 2 * 20.0 * 19.0 / 20.0, 1e-6);
  EXPECT_EQ(j.at("empty_boxes").get<size_t>(), 1u);
  EXPECT_EQ(j.at("H_map_um").at("nx").get<size_t>(), 5u);
  EXPECT_EQ(j.at("phi_map").at("ny").get<size_t>(), 4u);
  EXPECT_EQ(j.at("H_map_um").at("values").size(), 20u);
  EXPECT_NEAR(j.at("H_map_um").at("values")[empty_iy * 5 + empty_ix].get<double>(), 0.0, 0.0);
  for (const char* key : {"H_std_um", "phi_mean", "phi_std"}) EXPECT_TRUE(j.contains(key));
}

TEST(AnalysisBed, SphereOnABoxBoundaryContributesToBothBoxes) {
  BedRegion region;
  region.x0 = 0;
  region.x1 = 200 * um;
  region.width = 200 * um;  // one box row: y in [50, 150] um
  const double R = 20 * um, a = 100 * um, d = 7 * um;
  Particles p;
  p.add(a - d, 100 * um, R, R);
  const BedMetrics m = compute_bed_metrics(p.view(), region);
  ASSERT_EQ(m.volume_map.values.size(), 2u);
  const double V = sphere_volume(R);
  EXPECT_NEAR(m.volume_map.values[0], V - cap_volume(R, R - d), 1e-9 * V);
  EXPECT_NEAR(m.volume_map.values[1], cap_volume(R, R - d), 1e-9 * V);
  EXPECT_NEAR(m.volume_map.values[0] + m.volume_map.values[1], V, 1e-9 * V);
  // Each box sees the highest point of its own part of the sphere.
  EXPECT_NEAR(m.H_map.values[0], 2 * R, 1e-15);
  EXPECT_NEAR(m.H_map.values[1], R + std::sqrt(R * R - d * d), 1e-15);
  EXPECT_NEAR(m.phi_map.values[1], cap_volume(R, R - d) / (a * a * m.H_map.values[1]), 1e-9);
  EXPECT_EQ(m.empty_boxes, 0u);
}

TEST(AnalysisBed, PeriodicImageReachesAcrossTheWidth) {
  // A large sphere centred 10 um below y = W overlaps the region [50, 450] um at its top
  // edge (cap of height 30 um) and, through its image at y = -10 um, at its bottom edge
  // (cap of height 10 um).
  BedRegion region;
  region.x0 = 0;
  region.x1 = 300 * um;
  region.width = 500 * um;
  const double R = 70 * um;
  Particles p;
  p.add(150 * um, 490 * um, R + 1 * um, R);
  const BedMetrics m = compute_bed_metrics(p.view(), region);
  double total = 0.0;
  for (double v : m.volume_map.values) total += v;
  EXPECT_NEAR(total, cap_volume(R, 30 * um) + cap_volume(R, 10 * um), 1e-9 * sphere_volume(R));
  region.periodic_y = false;
  total = 0.0;
  for (double v : compute_bed_metrics(p.view(), region).volume_map.values) total += v;
  EXPECT_NEAR(total, cap_volume(R, 30 * um), 1e-9 * sphere_volume(R));
}

// ---------------------------------------------------------------- segregation

TEST(AnalysisSegregation, D43PerBoxFromHandSums) {
  Particles p;
  // Box 0 (x in [0, 0.5) mm): R = 5 and 10 um -> D43 = 2 (5^4 + 10^4) / (5^3 + 10^3) um.
  p.add(0.1 * mm, 0, 0, 5 * um);
  p.add(0.4 * mm, 0, 0, 10 * um);
  // Box 1: three equal spheres of 8 um -> D43 = 16 um. Box 2 empty. Last box gets x = end.
  for (double x : {0.6, 0.7, 0.99}) p.add(x * mm, 0, 0, 8 * um);
  p.add(15 * mm, 0, 0, 4 * um);
  p.add(15.2 * mm, 0, 0, 50 * um);  // beyond the plate: ignored
  const double powder = 16 * um;
  const D43Profile prof = compute_d43_profile(p.view(), 0.0, 15 * mm, 0.5 * mm, powder);
  ASSERT_EQ(prof.boxes.size(), 30u);
  const double d0 = 2.0 * (625.0 + 10000.0) / (125.0 + 1000.0) * um;
  EXPECT_NEAR(prof.boxes[0].d43, d0, 1e-15);
  EXPECT_NEAR(prof.boxes[1].d43, 16 * um, 1e-15);
  EXPECT_NEAR(prof.boxes[1].d43_rel, 1.0, 1e-12);
  EXPECT_EQ(prof.boxes[1].particles, 3u);
  EXPECT_TRUE(std::isnan(prof.boxes[2].d43));
  EXPECT_NEAR(prof.boxes[29].d43, 8 * um, 1e-15);
  const std::vector<double> pair = {5 * um, 10 * um};
  EXPECT_NEAR(d43_of_radii(pair), d0, 1e-15);
  EXPECT_TRUE(std::isnan(d43_of_radii(std::vector<double>{})));

  const nlohmann::json j = prof.to_json();
  const auto& b0 = j.at("D43_profile")[0];
  EXPECT_NEAR(b0.at("x_mm").get<double>(), 0.25, 1e-12);
  EXPECT_NEAR(b0.at("d43_um").get<double>(), d0 / um, 1e-9);
  EXPECT_NEAR(b0.at("d43_rel").get<double>(), d0 / powder, 1e-12);
  EXPECT_TRUE(j.at("D43_profile")[2].at("d43_um").is_null());
  EXPECT_NEAR(j.at("D43_profile_vs_fraction").at("bed_fraction")[29].get<double>(), 59.0 / 60.0,
              1e-12);
}

TEST(AnalysisSegregation, SmallAndLargeClassMeans) {
  Particles p;
  p.add(0, 0, 100 * um, 3 * um);   // small
  p.add(0, 0, 140 * um, 4 * um);   // small
  p.add(0, 0, 500 * um, 3 * um);   // small but not in the subset
  p.add(0, 0, 60 * um, 10 * um);   // neither
  p.add(0, 0, 200 * um, 20 * um);  // large
  p.vz = {-1e-3, -3e-3, 9.0, 0.0, 4e-3};
  const std::vector<size_t> subset = {0, 1, 3, 4};
  const SmallLargeSample s = sample_small_large(p.view(), subset, 5 * um, 16 * um, 2 * mm);
  EXPECT_EQ(s.small_count, 2u);
  EXPECT_EQ(s.large_count, 1u);
  EXPECT_NEAR(s.small_height, 120 * um, 1e-15);
  EXPECT_NEAR(s.small_vz, -2e-3, 1e-15);
  EXPECT_NEAR(s.large_height, 200 * um, 1e-15);
  EXPECT_NEAR(s.large_vz, 4e-3, 1e-15);
  const nlohmann::json j = small_large_series_json(std::vector<SmallLargeSample>{s});
  EXPECT_NEAR(j.at("heap_small_large")[0].at("small_height_um").get<double>(), 120.0, 1e-9);
}

// ---------------------------------------------------------------- heap

// Spheres on a square lattice (spacing 2R, touching) filling the triangle in front of the
// blade face with height H0 at the blade and slope angle theta: a sphere is kept if its top
// lies under the line, so the top surface runs parallel to the line. Periodic in y.
Particles triangle_heap(double blade_x, double theta_deg, double length, double R, double width) {
  Particles p;
  const double slope = std::tan(theta_deg * kPi / 180.0);
  const size_t rows = static_cast<size_t>(std::lround(width / (2 * R)));
  for (size_t i = 0;; ++i) {
    const double s = R + 2 * R * i;
    if (s + R > length) break;
    for (size_t k = 0;; ++k) {
      const double z = R + 2 * R * k;
      if (z + R > slope * (length - s)) break;
      for (size_t j = 0; j < rows; ++j) p.add(blade_x + s, R + 2 * R * j, z, R);
    }
  }
  return p;
}

struct HeapCase {
  double theta_deg;
  double length_mm;
};

class AnalysisHeapAngle : public ::testing::TestWithParam<HeapCase> {};

TEST_P(AnalysisHeapAngle, TriangleOfKnownSlope) {
  const auto [theta, length_mm] = GetParam();
  const double R = 10 * um, W = 100 * um, xb = 3 * mm;
  Particles p = triangle_heap(xb, theta, length_mm * mm, R, W);
  // The layer already laid behind the blade must not count.
  for (double x = 0.5 * mm; x < xb - 2 * R; x += 2 * R) p.add(x, 50 * um, R, R);
  HeapGeometry g;
  g.blade_front_x = xb;
  g.width = W;
  const HeapResult res = measure_heap(p.view(), g);
  EXPECT_EQ(res.sample.outliers_dropped, 0u);
  EXPECT_NEAR(res.sample.RA_HL_deg, theta, 1.0);
  EXPECT_NEAR(res.sample.RA_attack_deg, theta, 1.0);
  // The heap reaches to the front of the last column of spheres.
  EXPECT_LE(res.sample.L_heap, length_mm * mm);
  EXPECT_GT(res.sample.L_heap, length_mm * mm - 4 * R / std::tan(theta * kPi / 180.0) - 2 * R);
  EXPECT_EQ(res.profile.size(), res.smoothed.size());
}

INSTANTIATE_TEST_SUITE_P(Slopes, AnalysisHeapAngle,
                         ::testing::Values(HeapCase{30.0, 1.5}, HeapCase{20.0, 2.0},
                                           HeapCase{45.0, 1.0}));

TEST(AnalysisHeap, EjectedParticlesAreDroppedAndCounted) {
  const double R = 10 * um, W = 100 * um, xb = 3 * mm, theta = 30.0, length = 1.5 * mm;
  Particles p = triangle_heap(xb, theta, length, R, W);
  HeapGeometry g;
  g.blade_front_x = xb;
  g.width = W;
  const HeapResult clean = measure_heap(p.view(), g);
  const size_t heap_n = p.x.size();
  p.add(xb + length + 400 * um, 50 * um, R, R);  // landed on the plate ahead of the heap
  p.add(xb + 0.8 * mm, 30 * um, 1.2 * mm, R);    // flying high over the heap
  const HeapResult res = measure_heap(p.view(), g);
  EXPECT_EQ(res.sample.outliers_dropped, 2u);
  ASSERT_EQ(res.outlier_indices.size(), 2u);
  EXPECT_EQ(res.outlier_indices[0], heap_n);
  EXPECT_EQ(res.outlier_indices[1], heap_n + 1);
  EXPECT_EQ(res.sample.heap_particles, heap_n);
  EXPECT_DOUBLE_EQ(res.sample.L_heap, clean.sample.L_heap);
  EXPECT_DOUBLE_EQ(res.sample.H_heap, clean.sample.H_heap);
  EXPECT_NEAR(res.sample.RA_HL_deg, theta, 1.0);
  EXPECT_NEAR(res.sample.RA_attack_deg, theta, 1.0);
  EXPECT_EQ(res.sample.to_json().at("outliers_dropped").get<size_t>(), 2u);
}

TEST(AnalysisHeap, ContactAcrossThePeriodicBoundaryKeepsAParticleInTheHeap) {
  // A touches the blade face. B (not touching the blade: 4 um off it) is 4 um from A in x
  // and 12 um in y through the periodic boundary: |d| = sqrt(16 + 144) um < 2r + gap = 13 um.
  const double W = 200 * um, xb = 1 * mm, r = 6 * um;
  Particles p;
  p.add(xb + r, 5 * um, r, r);
  p.add(xb + r + 4 * um, W - 7 * um, r, r);
  HeapGeometry g;
  g.blade_front_x = xb;
  g.width = W;
  const HeapResult periodic = measure_heap(p.view(), g);
  EXPECT_EQ(periodic.sample.heap_particles, 2u);
  EXPECT_EQ(periodic.sample.outliers_dropped, 0u);
  g.width = 0.0;  // not periodic: 188 um apart in y
  const HeapResult open = measure_heap(p.view(), g);
  EXPECT_EQ(open.sample.heap_particles, 1u);
  EXPECT_EQ(open.sample.outliers_dropped, 1u);
}

TEST(AnalysisHeap, NoPowderInFrontGivesNoAngles) {
  Particles p;
  p.add(1 * mm, 50 * um, 10 * um, 10 * um);
  HeapGeometry g;
  g.blade_front_x = 2 * mm;
  const HeapResult res = measure_heap(p.view(), g);
  EXPECT_EQ(res.sample.heap_particles, 0u);
  EXPECT_TRUE(std::isnan(res.sample.RA_HL_deg));
  EXPECT_TRUE(res.sample.to_json().at("RA_attack_deg").is_null());
}

TEST(AnalysisHeap, MovingAverageKeepsALineAndSlopeAngleIsItsAtan) {
  const double bin = 5 * um, slope = 0.7;
  const size_t n = 300;
  const double length = n * bin;
  std::vector<double> h(n);
  for (size_t k = 0; k < n; ++k) h[k] = slope * (length - (k + 0.5) * bin);
  const std::vector<double> hs = adaptive_moving_average(h, bin, 200 * um, length);
  // Symmetric windows (from one half-width off the blade to the end, narrowing there) keep a
  // line exactly; the window cut off at the blade averages [0, s + 200 um], i.e. the line's
  // value at (s + 200 um) / 2.
  const size_t m = 40;  // 200 um / 5 um
  for (size_t k = 0; k < n; ++k) {
    const double expected = k >= m ? h[k] : slope * (length - 0.5 * (k + m + 1) * bin);
    EXPECT_NEAR(hs[k], expected, 1e-15) << k;
  }
  EXPECT_NEAR(steepest_descent_angle_deg(hs, bin, 200 * um), std::atan(slope) * 180 / kPi, 1e-9);
  // A step (a single ejected-looking spike) is smoothed: the average over the 81-bin window.
  std::vector<double> spike(n, 0.0);
  spike[150] = 81.0;
  EXPECT_NEAR(adaptive_moving_average(spike, bin, 200 * um, length)[150], 1.0, 1e-12);
}

TEST(AnalysisHeap, SummaryRecoversLinearTrendAndAttackStatistics) {
  const double L = 15 * mm, x0 = 0.0;
  std::vector<HeapSample> samples;
  const double fractions[] = {0.0, 0.168, 0.336, 0.504, 0.672, 0.84};
  const double attack[] = {80.0, 70.0, 40.0, 42.0, 44.0, 46.0};  // first two below 20 %
  for (size_t k = 0; k < 6; ++k) {
    HeapSample s;
    s.blade_x = x0 + fractions[k] * L;
    s.RA_HL_deg = 30.0 + 5.0 * fractions[k];  // exact trend: 35 deg at 100 %
    s.RA_attack_deg = attack[k];
    s.outliers_dropped = k;
    samples.push_back(s);
  }
  HeapSample empty;  // no heap: excluded from the statistics, kept in the series
  empty.blade_x = 0.9 * L;
  empty.RA_HL_deg = std::nan("");
  empty.RA_attack_deg = std::nan("");
  samples.push_back(empty);
  const RecoatingAngleSummary sum = summarise_recoating_angles(samples, x0, L);
  EXPECT_NEAR(sum.RA_HL_deg, 35.0, 1e-9);
  EXPECT_NEAR(sum.RA_HL_slope_deg, 5.0, 1e-9);
  EXPECT_EQ(sum.RA_HL_samples, 6u);
  EXPECT_NEAR(sum.RA_attack_deg, 43.0, 1e-12);
  // Sample std of 40, 42, 44, 46: sqrt((9 + 1 + 1 + 9) / 3).
  EXPECT_NEAR(sum.RA_attack_std_deg, std::sqrt(20.0 / 3.0), 1e-12);
  EXPECT_EQ(sum.RA_attack_samples, 4u);
  EXPECT_EQ(sum.outliers_dropped, 15u);
  const nlohmann::json j = sum.to_json();
  EXPECT_EQ(j.at("RA_series").size(), 7u);
  EXPECT_NEAR(j.at("RA_series")[1].at("blade_fraction").get<double>(), 0.168, 1e-12);
  EXPECT_NEAR(j.at("RA_HL_deg").get<double>(), 35.0, 1e-9);
  EXPECT_TRUE(j.contains("RA_attack_std_deg"));
}

TEST(AnalysisHeap, SummaryOfHeapsAlongTheTravel) {
  // Heaps of known angles at 6 blade positions: the regression of a constant is constant.
  const double R = 10 * um, W = 60 * um, L = 15 * mm;
  HeapGeometry g;
  g.width = W;
  std::vector<HeapSample> samples;
  for (double f : {0.0, 0.168, 0.336, 0.504, 0.672, 0.84}) {
    g.blade_front_x = f * L;
    samples.push_back(
        measure_heap(triangle_heap(g.blade_front_x, 30, 1.2 * mm, R, W).view(), g).sample);
  }
  const RecoatingAngleSummary sum = summarise_recoating_angles(samples, 0.0, L);
  EXPECT_NEAR(sum.RA_HL_deg, 30.0, 1.0);
  EXPECT_NEAR(sum.RA_attack_deg, 30.0, 1.0);
  EXPECT_LT(sum.RA_attack_std_deg, 0.1);  // identical heaps, different positions only
}

// ---------------------------------------------------------------- flow zones

TEST(AnalysisFlowZones, HandMadeVelocities) {
  const double Vb = 50 * mm;  // 50 mm/s
  const double R = 10 * um;
  Particles p;
  for (int k = 0; k < 5; ++k) p.add(k * 100 * um, 0, 50 * um, R);
  p.vx = {Vb, 2.0 * Vb, 0.0, 0.9 * Vb, 3.0 * Vb};
  p.vz = {0.0, -0.5 * Vb, 0.0, 0.0, 0.0};
  // Surface speed |w| R: 0, 30 mm/s, 5 mm/s, 0.5 mm/s, 15 mm/s (between the bands).
  p.wy = {0.0, 30 * mm / R, 0.0, 0.5 * mm / R, 0.0};
  p.wx = {0.0, 0.0, 3 * mm / R, 0.0, 15 * mm / R};
  p.wz = {0.0, 0.0, 4 * mm / R, 0.0, 0.0};  // |w| = 5 mm/s / R for particle 2
  const std::vector<size_t> heap = {0, 1, 2, 3};
  const FlowZones z = classify_flow_zones(p.view(), heap, Vb);
  EXPECT_EQ(z.linear[0], LinearZone::quasi_static);
  EXPECT_EQ(z.linear[1], LinearZone::avalanche);
  EXPECT_EQ(z.linear[2], LinearZone::deceleration);
  EXPECT_EQ(z.linear[3], LinearZone::quasi_static);
  EXPECT_EQ(z.surface[0], SurfaceZone::quasi_static);
  EXPECT_EQ(z.surface[1], SurfaceZone::rolling);
  EXPECT_EQ(z.surface[2], SurfaceZone::unstable);
  EXPECT_EQ(z.surface[3], SurfaceZone::quasi_static);
  EXPECT_NEAR(z.surface_speed[2], 5 * mm, 1e-15);
  EXPECT_DOUBLE_EQ(z.fraction(LinearZone::quasi_static), 0.5);
  EXPECT_DOUBLE_EQ(z.fraction(LinearZone::avalanche), 0.25);
  EXPECT_DOUBLE_EQ(z.fraction(SurfaceZone::unstable), 0.25);
  const nlohmann::json j = z.to_json();
  EXPECT_EQ(j.at("flow_zones").at("particles").get<size_t>(), 4u);
  EXPECT_DOUBLE_EQ(j.at("flow_zones").at("surface").at("quasi_static").get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(j.at("flow_zones").at("linear").at("deceleration").get<double>(), 0.25);
  const nlohmann::json snap = z.snapshot_json(p.view());
  EXPECT_EQ(snap.at("flow_snapshot").at("x_mm").size(), 4u);
  EXPECT_EQ(snap.at("flow_snapshot").at("surface_zone")[1].get<std::string>(), "rolling");

  const std::vector<size_t> last = {4};  // 15 mm/s falls in the gap: unstable
  EXPECT_EQ(classify_flow_zones(p.view(), last, Vb).surface[0], SurfaceZone::unstable);
  ParticleView no_spin = p.view();
  no_spin.wx = nullptr;
  EXPECT_THROW(classify_flow_zones(no_spin, heap, Vb), std::invalid_argument);
}

}  // namespace
