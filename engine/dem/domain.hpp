#pragma once
// The simulation domain: which axes are periodic, their extents, and the minimum-image
// separation of two particles.
#include <array>
#include <limits>

#include "engine/dem/particle_store.hpp"
#include "engine/vec3.hpp"

namespace ss {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

struct Domain {
  std::array<bool, 3> periodic{false, false, false};
  std::array<double, 3> lo{0, 0, 0}, hi{0, 0, 0};  // used on periodic axes
};

// Minimum image for a separation already below one period (centres are kept in the box);
// `half` is +inf on bounded axes, so there it is a no-op.
// Written as an add of a selected shift (d - L == d + (-L) exactly) so that loops using it
// vectorise and do not branch.
inline double min_image(double d, double L, double half) {
  return d + (d > half ? -L : (d < -half ? L : 0.0));
}

// Period and half period per axis, resolved once at set-up (0 and +inf on bounded axes).
struct PeriodicBox {
  std::array<double, 3> period{0, 0, 0};
  std::array<double, 3> half{kInf, kInf, kInf};

  // x_j - x_i with the minimum image on periodic axes.
  Vec3 separation(const ParticleStore& p, size_t i, size_t j) const {
    return {min_image(p.x[j] - p.x[i], period[0], half[0]),
            min_image(p.y[j] - p.y[i], period[1], half[1]),
            min_image(p.z[j] - p.z[i], period[2], half[2])};
  }
};

}  // namespace ss
