// Random sequential addition of non-overlapping spheres, from a seed (generation.hpp).
#include "engine/generation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <unordered_map>

namespace ss {

std::vector<Vec3> place_without_overlap(const std::vector<double>& radii, PlacementRegion region,
                                        Rng& rng, int attempts_per_sphere) {
  std::vector<Vec3> out;
  if (radii.empty()) return out;
  const double rmax = *std::max_element(radii.begin(), radii.end());
  const double cell = 2.0 * rmax;
  const Vec3 L = region.hi - region.lo;
  const double Ls[3] = {L.x, L.y, L.z};
  auto key = [&](int64_t a, int64_t b, int64_t c) {
    return (a * 73856093) ^ (b * 19349663) ^ (c * 83492791);
  };
  std::unordered_multimap<int64_t, size_t> grid;
  auto cell_of = [&](double v, int axis) {
    const double lo = axis == 0 ? region.lo.x : axis == 1 ? region.lo.y : region.lo.z;
    return static_cast<int64_t>(std::floor((v - lo) / cell));
  };
  auto ncell = [&](int axis) { return std::max<int64_t>(1, static_cast<int64_t>(std::floor(Ls[axis] / cell))); };
  auto wrapc = [&](int64_t c, int axis) {
    if (!region.periodic[static_cast<size_t>(axis)]) return c;
    const int64_t n = ncell(axis);
    return ((c % n) + n) % n;
  };
  auto fits = [&](const Vec3& p, double r) {
    const int64_t cx = cell_of(p.x, 0), cy = cell_of(p.y, 1), cz = cell_of(p.z, 2);
    for (int64_t dz = -1; dz <= 1; ++dz)
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dx = -1; dx <= 1; ++dx) {
          auto range = grid.equal_range(key(wrapc(cx + dx, 0), wrapc(cy + dy, 1), wrapc(cz + dz, 2)));
          for (auto it = range.first; it != range.second; ++it) {
            const Vec3& q = out[it->second];
            Vec3 d = q - p;
            if (region.periodic[0]) d.x -= Ls[0] * std::nearbyint(d.x / Ls[0]);
            if (region.periodic[1]) d.y -= Ls[1] * std::nearbyint(d.y / Ls[1]);
            if (region.periodic[2]) d.z -= Ls[2] * std::nearbyint(d.z / Ls[2]);
            const double s = r + radii[it->second];
            if (dot(d, d) < s * s) return false;
          }
        }
    return true;
  };
  for (size_t i = 0; i < radii.size(); ++i) {
    const double r = radii[i];
    bool placed = false;
    while (!placed) {
      // Non-periodic axes keep the whole sphere inside the region.
      auto lo_of = [&](double lo, int a) { return region.periodic[static_cast<size_t>(a)] ? lo : lo + r; };
      auto hi_of = [&](double hi, int a) { return region.periodic[static_cast<size_t>(a)] ? hi : hi - r; };
      const double x0 = lo_of(region.lo.x, 0), x1 = hi_of(region.hi.x, 0);
      const double y0 = lo_of(region.lo.y, 1), y1 = hi_of(region.hi.y, 1);
      const double z0 = lo_of(region.lo.z, 2), z1 = hi_of(region.hi.z, 2);
      if (x1 >= x0 && y1 >= y0 && z1 >= z0) {
        for (int a = 0; a < attempts_per_sphere && !placed; ++a) {
          const Vec3 p{rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(z0, z1)};
          if (fits(p, r)) {
            out.push_back(p);
            grid.emplace(key(wrapc(cell_of(p.x, 0), 0), wrapc(cell_of(p.y, 1), 1), wrapc(cell_of(p.z, 2), 2)), i);
            placed = true;
          }
        }
      }
      if (!placed) {
        if (!region.grow_z)
          throw std::runtime_error("no room to place sphere " + std::to_string(i) + " of " +
                                   std::to_string(radii.size()) + " without overlap");
        region.hi.z += 2.0 * rmax;
      }
    }
  }
  return out;
}

double sphere_slab_volume(double z, double r, double a, double b) {
  // Integral of pi (r^2 - (h - z)^2) over h in [max(a, z-r), min(b, z+r)].
  const double lo = std::max(a, z - r) - z, hi = std::min(b, z + r) - z;
  if (hi <= lo) return 0.0;
  auto F = [&](double u) { return r * r * u - u * u * u / 3.0; };
  return std::numbers::pi * (F(hi) - F(lo));
}

}  // namespace ss

#include "engine/dem/system.hpp"

namespace ss {

void perturb_velocities(System& sys, uint64_t seed, int64_t replicate, double amplitude) {
  if (replicate <= 0) return;
  Rng rng = Rng::for_scene(seed ^ (0xD1B54A32D192ED03ULL * static_cast<uint64_t>(replicate)));
  auto& p = sys.particles();
  for (size_t i = 0; i < p.size(); ++i) {
    p.vx[i] += amplitude * rng.uniform(-1, 1);
    p.vy[i] += amplitude * rng.uniform(-1, 1);
    p.vz[i] += amplitude * rng.uniform(-1, 1);
  }
}

}  // namespace ss
