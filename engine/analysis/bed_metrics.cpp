// Bed quality: local height and packing density per box of the analysis zone (bed_metrics.hpp).
#include "engine/analysis/bed_metrics.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace ss::analysis {

namespace {

constexpr double kPi = std::numbers::pi;

double sphere_volume(double r) { return 4.0 / 3.0 * kPi * r * r * r; }

// Volume of a cap of height h cut from a sphere of radius r.
double cap_volume(double r, double h) {
  h = std::clamp(h, 0.0, 2.0 * r);
  return kPi * h * h * (3.0 * r - h) / 3.0;
}

// Primitive of sqrt(rho^2 - u^2) (half chord), u clamped to [-rho, rho].
double half_chord_primitive(double u, double rho) {
  u = std::clamp(u, -rho, rho);
  const double s = std::sqrt(std::max(0.0, rho * rho - u * u));
  return 0.5 * (u * s + rho * rho * std::asin(std::clamp(u / rho, -1.0, 1.0)));
}

// Area of the disc of radius rho about the origin with u in [u1, u2] and v >= v0.
double clipped_disc_area(double rho, double u1, double u2, double v0) {
  if (rho <= 0.0 || v0 >= rho) return 0.0;
  u1 = std::max(u1, -rho);
  u2 = std::min(u2, rho);
  if (u1 >= u2) return 0.0;
  auto half_chords = [rho](double a, double b) {
    return half_chord_primitive(b, rho) - half_chord_primitive(a, rho);
  };
  if (v0 <= -rho) return 2.0 * half_chords(u1, u2);
  // For |u| < c the line v = v0 crosses the chord; outside it the chord is whole (v0 < 0)
  // or entirely below the line (v0 > 0).
  const double c = std::sqrt(rho * rho - v0 * v0);
  double area = 0.0;
  double a = std::max(u1, -c), b = std::min(u2, c);
  if (a < b) area += half_chords(a, b) - v0 * (b - a);
  if (v0 < 0.0) {
    a = u1;
    b = std::min(u2, -c);
    if (a < b) area += 2.0 * half_chords(a, b);
    a = std::max(u1, c);
    b = u2;
    if (a < b) area += 2.0 * half_chords(a, b);
  }
  return std::max(area, 0.0);
}

// Gauss-Legendre rule on [-1, 1], nodes found by Newton iteration on P_n.
template <int N>
struct GaussRule {
  std::array<double, N> node{};
  std::array<double, N> weight{};
  GaussRule() {
    for (int i = 0; i < N; ++i) {
      double t = std::cos(kPi * (i + 0.75) / (N + 0.5));
      double dp = 1.0;
      for (int iter = 0; iter < 100; ++iter) {
        double p0 = 1.0, p1 = t;
        for (int k = 2; k <= N; ++k) {
          const double p2 = ((2.0 * k - 1.0) * t * p1 - (k - 1.0) * p0) / k;
          p0 = p1;
          p1 = p2;
        }
        dp = N * (t * p1 - p0) / (t * t - 1.0);
        const double step = p1 / dp;
        t -= step;
        if (std::abs(step) < 1e-16) break;
      }
      node[i] = t;
      weight[i] = 2.0 / ((1.0 - t * t) * dp * dp);
    }
  }
};

template <class F>
double gauss(const F& f, double a, double b) {
  static const GaussRule<8> rule;
  const double mid = 0.5 * (a + b), half = 0.5 * (b - a);
  double sum = 0.0;
  for (int i = 0; i < 8; ++i) sum += rule.weight[i] * f(mid + half * rule.node[i]);
  return sum * half;
}

// Bisect until the two halves agree with the whole; intervals come pre-split at the kinks
// of the integrand, so only weak (x^1.5) end singularities remain.
template <class F>
double adaptive_gauss(const F& f, double a, double b, double whole, double tol, int depth) {
  const double mid = 0.5 * (a + b);
  const double left = gauss(f, a, mid), right = gauss(f, mid, b);
  if (std::abs(left + right - whole) <= tol || depth >= 40) return left + right;
  return adaptive_gauss(f, a, mid, left, 0.5 * tol, depth + 1) +
         adaptive_gauss(f, mid, b, right, 0.5 * tol, depth + 1);
}

}  // namespace

double sphere_top_over_rect(double cx, double cy, double cz, double r, double x_lo, double x_hi,
                            double y_lo, double y_hi) {
  const double dx = std::max({x_lo - cx, 0.0, cx - x_hi});
  const double dy = std::max({y_lo - cy, 0.0, cy - y_hi});
  const double d2 = dx * dx + dy * dy;
  if (d2 >= r * r) return -std::numeric_limits<double>::infinity();
  return cz + std::sqrt(r * r - d2);
}

double sphere_volume_in_prism(double cx, double cy, double cz, double r, double x_lo, double x_hi,
                              double y_lo, double y_hi, double z_floor) {
  const double xa = std::max(x_lo, cx - r), xb = std::min(x_hi, cx + r);
  const double ya = std::max(y_lo, cy - r), yb = std::min(y_hi, cy + r);
  if (xa >= xb || ya >= yb || z_floor >= cz + r) return 0.0;
  const double floor_depth = z_floor - (cz - r);  // how far the floor cuts into the sphere
  const bool x_whole = x_lo <= cx - r && x_hi >= cx + r;
  const bool y_whole = y_lo <= cy - r && y_hi >= cy + r;
  const bool z_whole = floor_depth <= 0.0;
  const double full = sphere_volume(r);
  // Closed forms when at most one pair of parallel planes clips the sphere.
  if (x_whole && y_whole) return full - cap_volume(r, floor_depth);
  if (z_whole && y_whole)
    return full - cap_volume(r, x_lo - (cx - r)) - cap_volume(r, (cx + r) - x_hi);
  if (z_whole && x_whole)
    return full - cap_volume(r, y_lo - (cy - r)) - cap_volume(r, (cy + r) - y_hi);

  const double u1 = y_lo - cy, u2 = y_hi - cy, v0 = z_floor - cz;
  auto slice_area = [&](double x) {
    const double d = x - cx;
    return clipped_disc_area(std::sqrt(std::max(0.0, r * r - d * d)), u1, u2, v0);
  };
  // The slice area changes form where the slice radius passes a clip distance or a corner.
  std::vector<double> cuts = {xa, xb};
  const double corner_radii[] = {std::abs(u1), std::abs(u2), std::abs(v0), std::hypot(u1, v0),
                                 std::hypot(u2, v0)};
  for (double rho : corner_radii) {
    if (rho >= r) continue;
    const double dx = std::sqrt(r * r - rho * rho);
    for (double xc : {cx - dx, cx + dx})
      if (xc > xa && xc < xb) cuts.push_back(xc);
  }
  std::sort(cuts.begin(), cuts.end());
  const double tol = 1e-12 * full;
  double volume = 0.0;
  for (size_t k = 0; k + 1 < cuts.size(); ++k) {
    const double a = cuts[k], b = cuts[k + 1];
    if (b <= a) continue;
    volume +=
        adaptive_gauss(slice_area, a, b, gauss(slice_area, a, b), tol * (b - a) / (xb - xa), 0);
  }
  return std::clamp(volume, 0.0, full);
}

nlohmann::json BoxGrid::to_json(double scale) const {
  std::vector<double> scaled(values.size());
  for (size_t k = 0; k < values.size(); ++k) scaled[k] = values[k] * scale;
  return {{"nx", nx},          {"ny", ny},          {"box_um", box * 1e6},
          {"x0_um", x0 * 1e6}, {"y0_um", y0 * 1e6}, {"order", "row-major, values[iy*nx+ix]"},
          {"values", scaled}};
}

nlohmann::json BedMetrics::to_json() const {
  return {{"H_mean_um", H_mean * 1e6},      {"H_std_um", H_std * 1e6},
          {"phi_mean", phi_mean},           {"phi_std", phi_std},
          {"empty_boxes", empty_boxes},     {"H_map_um", H_map.to_json(1e6)},
          {"phi_map", phi_map.to_json(1.0)}};
}

BedMetrics compute_bed_metrics(const ParticleView& p, const BedRegion& region) {
  const double a = region.box;
  const double y0 = region.margin, y1 = region.width - region.margin;
  if (!(a > 0.0) || !(region.x1 > region.x0) || !(y1 > y0))
    throw std::invalid_argument("compute_bed_metrics: empty analysis region or box <= 0");
  // Small epsilon so that a length that is a multiple of the box in decimal still counts.
  const size_t nx = static_cast<size_t>(std::floor((region.x1 - region.x0) / a + 1e-9));
  const size_t ny = static_cast<size_t>(std::floor((y1 - y0) / a + 1e-9));
  if (nx == 0 || ny == 0)
    throw std::invalid_argument("compute_bed_metrics: region smaller than one box");
  const double x_end = region.x0 + nx * a, y_end = y0 + ny * a;

  const double none = -std::numeric_limits<double>::infinity();
  std::vector<double> top(nx * ny, none), volume(nx * ny, 0.0);
  auto box_range = [a](double lo, double hi, double origin, size_t count) {
    const double first = std::floor((lo - origin) / a), last = std::floor((hi - origin) / a);
    const auto clamp_index = [count](double v) {
      return static_cast<size_t>(std::clamp(v, 0.0, static_cast<double>(count - 1)));
    };
    return std::pair<size_t, size_t>{clamp_index(first), clamp_index(last)};
  };

  const bool periodic = region.periodic_y && region.width > 0.0;
  for (size_t i = 0; i < p.n; ++i) {
    const double cx = p.x[i], cz = p.z[i], r = p.r[i];
    if (!std::isfinite(cx) || !std::isfinite(p.y[i]) || !std::isfinite(cz) || !std::isfinite(r) ||
        !(r > 0.0))
      continue;
    if (cx + r <= region.x0 || cx - r >= x_end) continue;
    for (int image = -1; image <= 1; ++image) {
      if (image != 0 && !periodic) continue;
      const double cy = p.y[i] + image * region.width;
      if (cy + r <= y0 || cy - r >= y_end) continue;
      const auto [ix0, ix1] = box_range(cx - r, cx + r, region.x0, nx);
      const auto [iy0, iy1] = box_range(cy - r, cy + r, y0, ny);
      for (size_t iy = iy0; iy <= iy1; ++iy) {
        const double ylo = y0 + iy * a, yhi = ylo + a;
        for (size_t ix = ix0; ix <= ix1; ++ix) {
          const double xlo = region.x0 + ix * a, xhi = xlo + a;
          const double t = sphere_top_over_rect(cx, cy, cz, r, xlo, xhi, ylo, yhi);
          if (t == none) continue;
          const size_t k = iy * nx + ix;
          top[k] = std::max(top[k], t);
          volume[k] += sphere_volume_in_prism(cx, cy, cz, r, xlo, xhi, ylo, yhi, region.plate_z);
        }
      }
    }
  }

  BedMetrics m;
  for (BoxGrid* g : {&m.H_map, &m.phi_map, &m.volume_map}) {
    g->nx = nx;
    g->ny = ny;
    g->box = a;
    g->x0 = region.x0;
    g->y0 = y0;
    g->values.assign(nx * ny, 0.0);
  }
  double h_sum = 0.0, phi_sum = 0.0;
  for (size_t k = 0; k < nx * ny; ++k) {
    const double h = top[k] == none ? 0.0 : std::max(0.0, top[k] - region.plate_z);
    const double phi = h > 0.0 ? volume[k] / (a * a * h) : 0.0;
    if (top[k] == none) ++m.empty_boxes;
    m.H_map.values[k] = h;
    m.phi_map.values[k] = phi;
    m.volume_map.values[k] = volume[k];
    h_sum += h;
    phi_sum += phi;
  }
  const double count = static_cast<double>(nx * ny);
  m.H_mean = h_sum / count;
  m.phi_mean = phi_sum / count;
  double h_var = 0.0, phi_var = 0.0;  // two-pass: population variance over all boxes
  for (size_t k = 0; k < nx * ny; ++k) {
    h_var += (m.H_map.values[k] - m.H_mean) * (m.H_map.values[k] - m.H_mean);
    phi_var += (m.phi_map.values[k] - m.phi_mean) * (m.phi_map.values[k] - m.phi_mean);
  }
  m.H_std = std::sqrt(h_var / count);
  m.phi_std = std::sqrt(phi_var / count);
  return m;
}

}  // namespace ss::analysis
