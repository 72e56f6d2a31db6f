// Size segregation: the D43 profile of the bed and the heap's small/large sample (segregation.hpp).
#include "engine/analysis/segregation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ss::analysis {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

double d43_of_radii(std::span<const double> radii) {
  double s3 = 0.0, s4 = 0.0;
  for (double r : radii) {
    s3 += r * r * r;
    s4 += r * r * r * r;
  }
  return s3 > 0.0 ? 2.0 * s4 / s3 : kNaN;
}

D43Profile compute_d43_profile(const ParticleView& bed, double x_start, double x_end,
                               double box_length, double d43_powder) {
  if (!(box_length > 0.0) || !(x_end > x_start))
    throw std::invalid_argument("compute_d43_profile: empty range or box_length <= 0");
  // Epsilon so that 15 mm / 0.5 mm gives 30 boxes despite rounding.
  const size_t count =
      std::max<size_t>(1, static_cast<size_t>(std::ceil((x_end - x_start) / box_length - 1e-9)));
  std::vector<double> s3(count, 0.0), s4(count, 0.0);
  std::vector<size_t> n(count, 0);
  for (size_t i = 0; i < bed.n; ++i) {
    const double x = bed.x[i];
    if (!(x >= x_start && x <= x_end)) continue;  // also skips NaN
    const size_t k = std::min(count - 1, static_cast<size_t>((x - x_start) / box_length));
    const double r3 = bed.r[i] * bed.r[i] * bed.r[i];
    s3[k] += r3;
    s4[k] += r3 * bed.r[i];
    ++n[k];
  }
  D43Profile profile;
  profile.x_start = x_start;
  profile.x_end = x_end;
  profile.d43_powder = d43_powder;
  profile.boxes.resize(count);
  for (size_t k = 0; k < count; ++k) {
    D43Box& b = profile.boxes[k];
    b.x_lo = x_start + k * box_length;
    b.x_hi = std::min(x_end, b.x_lo + box_length);
    b.particles = n[k];
    b.d43 = s3[k] > 0.0 ? 2.0 * s4[k] / s3[k] : kNaN;
    b.d43_rel = d43_powder > 0.0 ? b.d43 / d43_powder : kNaN;
  }
  return profile;
}

nlohmann::json D43Profile::to_json() const {
  nlohmann::json per_box = nlohmann::json::array();
  nlohmann::json fractions = nlohmann::json::array(), rel = nlohmann::json::array();
  for (const D43Box& b : boxes) {
    const double fraction = (b.x_mid() - x_start) / (x_end - x_start);
    per_box.push_back({{"x_mm", b.x_mid() * 1e3},
                       {"bed_fraction", fraction},
                       {"d43_um", json_number_or_null(b.d43 * 1e6)},
                       {"d43_rel", json_number_or_null(b.d43_rel)},
                       {"particles", b.particles}});
    fractions.push_back(fraction);
    rel.push_back(json_number_or_null(b.d43_rel));
  }
  return {{"D43_profile", per_box},
          {"D43_profile_vs_fraction", {{"bed_fraction", fractions}, {"d43_rel", rel}}},
          {"D43_powder_um", json_number_or_null(d43_powder * 1e6)}};
}

SmallLargeSample sample_small_large(const ParticleView& p, std::span<const size_t> subset,
                                    double r_small_below, double r_large_above, double blade_x,
                                    double z_ref) {
  if (p.vz == nullptr) throw std::invalid_argument("sample_small_large: needs velocities (vz)");
  SmallLargeSample s;
  s.blade_x = blade_x;
  double zs = 0.0, vs = 0.0, zl = 0.0, vl = 0.0;
  for (size_t i : subset) {
    if (i >= p.n) throw std::out_of_range("sample_small_large: subset index out of range");
    if (p.r[i] < r_small_below) {
      ++s.small_count;
      zs += p.z[i] - z_ref;
      vs += p.vz[i];
    }
    if (p.r[i] > r_large_above) {
      ++s.large_count;
      zl += p.z[i] - z_ref;
      vl += p.vz[i];
    }
  }
  s.small_height = s.small_count ? zs / s.small_count : kNaN;
  s.small_vz = s.small_count ? vs / s.small_count : kNaN;
  s.large_height = s.large_count ? zl / s.large_count : kNaN;
  s.large_vz = s.large_count ? vl / s.large_count : kNaN;
  return s;
}

nlohmann::json SmallLargeSample::to_json() const {
  return {{"blade_x_mm", blade_x * 1e3},
          {"small_count", small_count},
          {"small_height_um", json_number_or_null(small_height * 1e6)},
          {"small_vz_mm_s", json_number_or_null(small_vz * 1e3)},
          {"large_count", large_count},
          {"large_height_um", json_number_or_null(large_height * 1e6)},
          {"large_vz_mm_s", json_number_or_null(large_vz * 1e3)}};
}

nlohmann::json small_large_series_json(std::span<const SmallLargeSample> samples) {
  nlohmann::json list = nlohmann::json::array();
  for (const SmallLargeSample& s : samples) list.push_back(s.to_json());
  return {{"heap_small_large", list}};
}

}  // namespace ss::analysis
