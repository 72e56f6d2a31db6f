#pragma once
// One contact of physics.md: Hertz + JKR normal force, restitution damping, Mindlin
// tangential spring with history and Coulomb limit. Header-only so the kernels inline it;
// `kAdhesion` compiles the JKR term in or out (effects resolved at set-up, not per contact).
#include <cmath>
#include <numbers>

#include "engine/material.hpp"
#include "engine/vec3.hpp"

namespace ss {

// Constants of one contact type, resolved once from materials and parameters.
struct ContactConstants {
  double E_eff = 0;      // E*
  double G_eff = 0;      // G*
  double mu_sl = 0;
  double mu_ro = 0;
  double jkr = 0;        // sqrt(8 pi E* gamma): F_jkr = jkr * a^1.5
  double damp = 0;       // 2 sqrt(5/6) beta
  double gamma = 0;
  double restitution = 1;
  double two_E = 0;        // 2 E*: S_n = 2 E* a
  double shear_ratio = 0;  // sqrt(S_t / S_n) = sqrt(4 G* / E*)

  static ContactConstants make(const Material& a, const Material& b, const ContactParams& p) {
    ContactConstants c;
    c.E_eff = effective_modulus(a, b);
    c.G_eff = effective_shear_modulus(a, b);
    c.mu_sl = p.sliding_friction;
    c.mu_ro = p.rolling_friction;
    c.gamma = p.surface_energy;
    c.restitution = p.restitution;
    c.jkr = std::sqrt(8.0 * std::numbers::pi * c.E_eff * p.surface_energy);
    c.damp = 2.0 * std::sqrt(5.0 / 6.0) * damping_ratio_beta(p.restitution);
    c.two_E = 2.0 * c.E_eff;
    c.shear_ratio = std::sqrt(4.0 * c.G_eff / c.E_eff);
    return c;
  }
  bool adhesive() const { return gamma > 0; }
  bool rolling() const { return mu_ro > 0; }
};

struct ContactResult {
  Vec3 force;        // total force on body i
  Vec3 tangential;   // tangential part of it (for the torque)
  double fn_abs;     // |F_n|, magnitude of the total normal force (Coulomb and rolling limits)
  double fn_signed;  // F_hertz - F_jkr + damping; positive pushes the bodies apart
};

// n: unit normal from i towards j (or towards the wall); delta > 0: overlap;
// v_rel: velocity of i's contact point minus j's; xi: tangential spring, updated in place.
template <bool kAdhesion>
inline ContactResult contact_force(const ContactConstants& c, const Vec3& n, double delta,
                                   double r_eff, double m_eff, const Vec3& v_rel, Vec3& xi,
                                   double dt) {
  const double a = std::sqrt(r_eff * delta);  // contact radius
  // 4/3 E* sqrt(R*) delta^(3/2) written as 4/3 E* a delta (one square root fewer).
  const double f_hertz = (4.0 / 3.0) * c.E_eff * a * delta;
  double f_el = f_hertz;
  if constexpr (kAdhesion) f_el -= c.jkr * a * std::sqrt(a);
  const double vn = dot(v_rel, n);  // > 0 while approaching
  const double sqrt_sn_m = std::sqrt(c.two_E * a * m_eff);  // sqrt(S_n m*)
  const double fn = f_el + c.damp * sqrt_sn_m * vn;
  const double fn_abs = std::fabs(fn);

  // Mindlin spring: rotate the old spring into the new tangent plane keeping its length,
  // then add this step's tangential displacement. Written branch-free (selects, and
  // divisions whose denominators are never zero) so the batch kernel vectorises it; the
  // values are those of the plain if/else form.
  const Vec3 vt = v_rel - n * vn;
  const double xi2 = dot(xi, xi);
  const Vec3 p = xi - n * dot(xi, n);
  const double p2 = dot(p, p);
  const double keep = std::sqrt(xi2 / (p2 > 0 ? p2 : 1.0));
  const bool rotate = xi2 > 0, degenerate = !(p2 > 0);
  xi = Vec3{rotate ? (degenerate ? 0.0 : p.x * keep) : xi.x,
            rotate ? (degenerate ? 0.0 : p.y * keep) : xi.y,
            rotate ? (degenerate ? 0.0 : p.z * keep) : xi.z};
  xi += vt * dt;
  const double k_t = 8.0 * c.G_eff * a;
  const double eta_t = c.damp * sqrt_sn_m * c.shear_ratio;  // 2 sqrt(5/6) beta sqrt(S_t m*)
  Vec3 ft = -(xi * k_t) - vt * eta_t;
  const double ft2 = dot(ft, ft);
  const double limit = c.mu_sl * fn_abs;
  // Sliding: cap the force and make the spring carry exactly the capped force, so it
  // does not keep growing while the contact slides (ft2 > limit^2 >= 0 implies ft2 > 0).
  const bool slide = ft2 > limit * limit;
  const double cap = limit / std::sqrt(slide ? ft2 : 1.0);
  const double inv_kt = -1.0 / (k_t != 0 ? k_t : 1.0);
  const Vec3 ft_cap = ft * cap;
  ft = Vec3{slide ? ft_cap.x : ft.x, slide ? ft_cap.y : ft.y, slide ? ft_cap.z : ft.z};
  const Vec3 xi_cap = ft * inv_kt;
  xi = Vec3{slide ? xi_cap.x : xi.x, slide ? xi_cap.y : xi.y, slide ? xi_cap.z : xi.z};
  return {n * (-fn) + ft, ft, fn_abs, fn};
}

}  // namespace ss
