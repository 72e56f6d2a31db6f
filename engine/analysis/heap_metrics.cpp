// The heap in front of the blade: its clusters, surface profile, recoating angles and flow zones
// (heap_metrics.hpp).
#include "engine/analysis/heap_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <numeric>
#include <stdexcept>

#include "engine/dem/cell_grid.hpp"

namespace ss::analysis {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDegPerRad = 180.0 / std::numbers::pi;

class DisjointSets {
 public:
  explicit DisjointSets(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  size_t find(size_t a) {
    while (parent_[a] != a) a = parent_[a] = parent_[parent_[a]];
    return a;
  }
  void unite(size_t a, size_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<size_t> parent_;
};

// Groups the candidates into touching clusters with the engine's cell grid (cells at least
// as large as the largest contact distance, so only the neighbouring cells can hold a
// partner). The clusters are the connected components of the touching pairs, so they do
// not depend on how the grid is laid out; the distances are those of the particles'
// coordinates, y through the minimum image.
DisjointSets touching_clusters(const ParticleView& p, const std::vector<size_t>& cand,
                               const HeapGeometry& g) {
  const size_t m = cand.size();
  DisjointSets sets(m);
  if (cand.empty()) return sets;
  const bool periodic = g.width > 0.0;
  // The candidates' coordinates, y wrapped into [0, width) for binning on a periodic axis.
  std::vector<double> x(m), y(m), y_cell(m), z(m), r(m);
  double r_max = 0.0;
  for (size_t a = 0; a < m; ++a) {
    const size_t i = cand[a];
    x[a] = p.x[i], y[a] = p.y[i], z[a] = p.z[i], r[a] = p.r[i];
    y_cell[a] = periodic ? p.y[i] - g.width * std::floor(p.y[i] / g.width) : p.y[i];
    r_max = std::max(r_max, p.r[i]);
  }
  std::array<CellGrid::Axis, 3> axes;
  if (periodic) axes[1] = {true, 0.0, g.width};
  const CellGrid grid(x.data(), y_cell.data(), z.data(), m, 2.0 * r_max + g.contact_gap, axes,
                      CellGrid::Layout::kFixedWidth);
  int64_t cells[27];
  for (size_t a = 0; a < m; ++a) {
    const int nc = grid.neighbour_cells(grid.cell_of(a), cells);
    for (int c = 0; c < nc; ++c)
      for (const int32_t bb : grid.points_in(cells[c])) {
        const size_t b = static_cast<size_t>(bb);
        if (b <= a) continue;  // each pair once
        const double ddx = x[b] - x[a], ddz = z[b] - z[a];
        double ddy = y[b] - y[a];
        if (periodic) ddy -= g.width * std::round(ddy / g.width);
        const double reach = r[a] + r[b] + g.contact_gap;
        if (ddx * ddx + ddy * ddy + ddz * ddz < reach * reach) sets.unite(a, b);
      }
  }
  return sets;
}

}  // namespace

std::vector<double> adaptive_moving_average(std::span<const double> h, double bin,
                                            double half_width, double length) {
  const size_t n = h.size();
  std::vector<double> prefix(n + 1, 0.0), out(n, 0.0);
  for (size_t k = 0; k < n; ++k) prefix[k + 1] = prefix[k] + h[k];
  for (size_t k = 0; k < n; ++k) {
    const double s = (k + 0.5) * bin;
    const double hw = std::max(0.0, std::min(half_width, length - s));
    const size_t m = static_cast<size_t>(std::floor(hw / bin + 1e-9));
    const size_t lo = k >= m ? k - m : 0, hi = std::min(n - 1, k + m);
    out[k] = (prefix[hi + 1] - prefix[lo]) / static_cast<double>(hi + 1 - lo);
  }
  return out;
}

double steepest_descent_angle_deg(std::span<const double> hs, double bin, double separation) {
  if (hs.size() < 2) return kNaN;
  const size_t m =
      std::clamp<size_t>(static_cast<size_t>(std::lround(separation / bin)), 1, hs.size() - 1);
  const double run = static_cast<double>(m) * bin;
  double best = -std::numeric_limits<double>::infinity();
  for (size_t k = 0; k + m < hs.size(); ++k)
    best = std::max(best, std::atan((hs[k] - hs[k + m]) / run));
  return best * kDegPerRad;
}

HeapResult measure_heap(const ParticleView& p, const HeapGeometry& g) {
  if (!(g.bin > 0.0) || !(g.half_width > 0.0) || g.contact_gap < 0.0)
    throw std::invalid_argument("measure_heap: bin and half_width must be > 0, gap >= 0");
  const double xb = g.blade_front_x;
  std::vector<size_t> cand;
  for (size_t i = 0; i < p.n; ++i) {
    const bool finite = std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]) &&
                        std::isfinite(p.r[i]) && p.r[i] > 0.0;
    if (finite && p.x[i] + p.r[i] > xb) cand.push_back(i);
  }

  DisjointSets sets = touching_clusters(p, cand, g);
  std::vector<char> touches_blade(cand.size(), 0);
  for (size_t a = 0; a < cand.size(); ++a)
    if (p.x[cand[a]] - p.r[cand[a]] <= xb + g.contact_gap) touches_blade[sets.find(a)] = 1;

  HeapResult res;
  res.bin = g.bin;
  res.sample.blade_x = xb;
  double reach = 0.0;  // furthest point of the heap from the blade face
  for (size_t a = 0; a < cand.size(); ++a) {
    const size_t i = cand[a];
    if (touches_blade[sets.find(a)]) {
      res.heap_indices.push_back(i);
      reach = std::max(reach, p.x[i] + p.r[i] - xb);
    } else {
      res.outlier_indices.push_back(i);
    }
  }
  res.sample.heap_particles = res.heap_indices.size();
  res.sample.outliers_dropped = res.outlier_indices.size();
  res.sample.RA_HL_deg = kNaN;
  res.sample.RA_attack_deg = kNaN;
  if (res.heap_indices.empty()) return res;

  // Raw profile: per bin, the highest point of any heap particle over that bin.
  const size_t nbins = static_cast<size_t>(std::ceil(reach / g.bin));
  std::vector<double> top(nbins, 0.0);
  std::vector<char> occupied(nbins, 0);
  for (size_t i : res.heap_indices) {
    const double s = p.x[i] - xb, r = p.r[i];
    const double first = std::max(0.0, std::floor((s - r) / g.bin));
    const size_t k1 = std::min(nbins - 1, static_cast<size_t>(std::floor((s + r) / g.bin)));
    for (size_t k = static_cast<size_t>(first); k <= k1; ++k) {
      const double lo = k * g.bin, hi = lo + g.bin;
      const double d = std::max({lo - s, 0.0, s - hi});
      if (d >= r) continue;
      const double h = std::max(0.0, p.z[i] + std::sqrt(r * r - d * d) - g.floor_z);
      top[k] = occupied[k] ? std::max(top[k], h) : h;
      occupied[k] = 1;
    }
  }
  // The heap ends at the first bin without powder.
  size_t end = 0;
  while (end < nbins && occupied[end]) ++end;
  if (end == 0) return res;
  double length = 0.0;
  for (size_t i : res.heap_indices)
    if (p.x[i] - p.r[i] - xb < end * g.bin) length = std::max(length, p.x[i] + p.r[i] - xb);
  length = std::min(length, end * g.bin);

  res.profile.assign(top.begin(), top.begin() + static_cast<std::ptrdiff_t>(end));
  res.smoothed = adaptive_moving_average(res.profile, g.bin, g.half_width, length);
  res.sample.H_heap = res.profile.front();
  res.sample.L_heap = length;
  res.sample.RA_HL_deg = std::atan2(res.sample.H_heap, length) * kDegPerRad;
  res.sample.RA_attack_deg = steepest_descent_angle_deg(res.smoothed, g.bin, g.half_width);
  return res;
}

nlohmann::json HeapSample::to_json() const {
  return {{"blade_x_mm", blade_x * 1e3},
          {"H_heap_um", H_heap * 1e6},
          {"L_heap_um", L_heap * 1e6},
          {"RA_HL_deg", json_number_or_null(RA_HL_deg)},
          {"RA_attack_deg", json_number_or_null(RA_attack_deg)},
          {"heap_particles", heap_particles},
          {"outliers_dropped", outliers_dropped}};
}

nlohmann::json HeapResult::profile_json() const {
  std::vector<double> s_um(profile.size()), h_um(profile.size()), hs_um(smoothed.size());
  for (size_t k = 0; k < profile.size(); ++k) {
    s_um[k] = (k + 0.5) * bin * 1e6;
    h_um[k] = profile[k] * 1e6;
  }
  for (size_t k = 0; k < smoothed.size(); ++k) hs_um[k] = smoothed[k] * 1e6;
  return {{"heap_profile",
           {{"blade_x_mm", sample.blade_x * 1e3},
            {"distance_um", s_um},
            {"height_um", h_um},
            {"smoothed_um", hs_um}}}};
}

RecoatingAngleSummary summarise_recoating_angles(std::span<const HeapSample> samples,
                                                 double plate_x0, double spreading_length,
                                                 double attack_from_fraction) {
  if (!(spreading_length > 0.0))
    throw std::invalid_argument("summarise_recoating_angles: spreading_length must be > 0");
  RecoatingAngleSummary out;
  out.series.assign(samples.begin(), samples.end());
  out.plate_x0 = plate_x0;
  out.spreading_length = spreading_length;
  std::vector<double> f, hl, attack;
  for (const HeapSample& s : samples) {
    out.outliers_dropped += s.outliers_dropped;
    const double fraction = (s.blade_x - plate_x0) / spreading_length;
    if (std::isfinite(s.RA_HL_deg)) {
      f.push_back(fraction);
      hl.push_back(s.RA_HL_deg);
    }
    if (std::isfinite(s.RA_attack_deg) && fraction > attack_from_fraction)
      attack.push_back(s.RA_attack_deg);
  }

  // Least squares RA_HL = a + b f, evaluated at f = 1 (end of the building plate).
  out.RA_HL_samples = hl.size();
  out.RA_HL_deg = kNaN;
  out.RA_HL_slope_deg = kNaN;
  if (!hl.empty()) {
    const double n = static_cast<double>(hl.size());
    const double f_mean = std::accumulate(f.begin(), f.end(), 0.0) / n;
    const double y_mean = std::accumulate(hl.begin(), hl.end(), 0.0) / n;
    double sxx = 0.0, sxy = 0.0;
    for (size_t k = 0; k < hl.size(); ++k) {
      sxx += (f[k] - f_mean) * (f[k] - f_mean);
      sxy += (f[k] - f_mean) * (hl[k] - y_mean);
    }
    // One sample, or all at one position: no trend can be fitted, report the mean.
    out.RA_HL_slope_deg = sxx > 1e-12 ? sxy / sxx : 0.0;
    out.RA_HL_deg = y_mean + out.RA_HL_slope_deg * (1.0 - f_mean);
  }

  out.RA_attack_samples = attack.size();
  out.RA_attack_deg = kNaN;
  out.RA_attack_std_deg = kNaN;
  if (!attack.empty()) {
    const double n = static_cast<double>(attack.size());
    out.RA_attack_deg = std::accumulate(attack.begin(), attack.end(), 0.0) / n;
    double ss = 0.0;
    for (double a : attack) ss += (a - out.RA_attack_deg) * (a - out.RA_attack_deg);
    out.RA_attack_std_deg = attack.size() > 1 ? std::sqrt(ss / (n - 1.0)) : 0.0;
  }
  return out;
}

nlohmann::json RecoatingAngleSummary::to_json() const {
  nlohmann::json list = nlohmann::json::array();
  for (const HeapSample& s : series) {
    nlohmann::json j = s.to_json();
    j["blade_fraction"] = (s.blade_x - plate_x0) / spreading_length;
    list.push_back(j);
  }
  return {{"RA_HL_deg", json_number_or_null(RA_HL_deg)},
          {"RA_HL_slope_deg", json_number_or_null(RA_HL_slope_deg)},
          {"RA_HL_samples", RA_HL_samples},
          {"RA_attack_deg", json_number_or_null(RA_attack_deg)},
          {"RA_attack_std_deg", json_number_or_null(RA_attack_std_deg)},
          {"RA_attack_samples", RA_attack_samples},
          {"outliers_dropped", outliers_dropped},
          {"RA_series", list}};
}

FlowZones classify_flow_zones(const ParticleView& p, std::span<const size_t> subset,
                              double blade_speed, const FlowZoneThresholds& t) {
  if (!p.vx || !p.vy || !p.vz || !p.wx || !p.wy || !p.wz)
    throw std::invalid_argument("classify_flow_zones: needs velocities and angular velocities");
  if (!(blade_speed > 0.0))
    throw std::invalid_argument("classify_flow_zones: blade_speed must be > 0");
  FlowZones z;
  z.blade_speed = blade_speed;
  const double slow = (1.0 - t.with_blade_band) * blade_speed;
  const double fast = (1.0 + t.with_blade_band) * blade_speed;
  for (size_t i : subset) {
    if (i >= p.n) throw std::out_of_range("classify_flow_zones: subset index out of range");
    const double v = std::sqrt(p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
    const double w = std::sqrt(p.wx[i] * p.wx[i] + p.wy[i] * p.wy[i] + p.wz[i] * p.wz[i]);
    const double surface = w * p.r[i];
    const LinearZone lz = v > fast   ? LinearZone::avalanche
                          : v < slow ? LinearZone::deceleration
                                     : LinearZone::quasi_static;
    const SurfaceZone sz = surface < t.surface_static_below    ? SurfaceZone::quasi_static
                           : surface > t.surface_rolling_above ? SurfaceZone::rolling
                                                               : SurfaceZone::unstable;
    z.indices.push_back(i);
    z.speed.push_back(v);
    z.surface_speed.push_back(surface);
    z.linear.push_back(lz);
    z.surface.push_back(sz);
    ++z.linear_counts[static_cast<size_t>(lz)];
    ++z.surface_counts[static_cast<size_t>(sz)];
  }
  return z;
}

double FlowZones::fraction(LinearZone zone) const {
  return indices.empty() ? kNaN
                         : static_cast<double>(linear_counts[static_cast<size_t>(zone)]) /
                               static_cast<double>(indices.size());
}

double FlowZones::fraction(SurfaceZone zone) const {
  return indices.empty() ? kNaN
                         : static_cast<double>(surface_counts[static_cast<size_t>(zone)]) /
                               static_cast<double>(indices.size());
}

nlohmann::json FlowZones::to_json() const {
  auto f = [](double v) { return json_number_or_null(v); };
  return {{"flow_zones",
           {{"particles", indices.size()},
            {"blade_speed_mm_s", blade_speed * 1e3},
            {"linear",
             {{"quasi_static", f(fraction(LinearZone::quasi_static))},
              {"avalanche", f(fraction(LinearZone::avalanche))},
              {"deceleration", f(fraction(LinearZone::deceleration))}}},
            {"surface",
             {{"quasi_static", f(fraction(SurfaceZone::quasi_static))},
              {"unstable", f(fraction(SurfaceZone::unstable))},
              {"rolling", f(fraction(SurfaceZone::rolling))}}}}}};
}

nlohmann::json FlowZones::snapshot_json(const ParticleView& p) const {
  static const char* const kLinear[] = {"quasi_static", "avalanche", "deceleration"};
  static const char* const kSurface[] = {"quasi_static", "unstable", "rolling"};
  nlohmann::json x = nlohmann::json::array(), zz = nlohmann::json::array(),
                 v = nlohmann::json::array(), s = nlohmann::json::array(),
                 lz = nlohmann::json::array(), sz = nlohmann::json::array();
  for (size_t k = 0; k < indices.size(); ++k) {
    x.push_back(p.x[indices[k]] * 1e3);
    zz.push_back(p.z[indices[k]] * 1e6);
    v.push_back(speed[k] * 1e3);
    s.push_back(surface_speed[k] * 1e3);
    lz.push_back(kLinear[static_cast<size_t>(linear[k])]);
    sz.push_back(kSurface[static_cast<size_t>(surface[k])]);
  }
  return {{"flow_snapshot",
           {{"x_mm", x},
            {"z_um", zz},
            {"speed_mm_s", v},
            {"surface_speed_mm_s", s},
            {"linear_zone", lz},
            {"surface_zone", sz}}}};
}

}  // namespace ss::analysis
