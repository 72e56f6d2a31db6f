#pragma once
// Materials, contact parameters per contact type, and the equivalent quantities of
// physics.md. Everything here is SI.
#include <array>
#include <string>

namespace ss {

struct Material {
  double E = 2e8;      // Young's modulus, Pa
  double nu = 0.3;     // Poisson ratio
  double rho = 7900;   // density, kg/m^3
  double shear_modulus() const { return E / (2.0 * (1.0 + nu)); }
};

enum class ContactType : int { PoPo = 0, PoPl = 1, PoBl = 2 };
inline constexpr std::array<const char*, 3> kContactTypeNames = {"po/po", "po/pl", "po/bl"};

struct ContactParams {
  double surface_energy = 0.0;    // gamma, J/m^2
  double sliding_friction = 0.0;  // mu_sl
  double rolling_friction = 0.0;  // mu_ro
  double restitution = 1.0;       // e in [0, 1]
};

using ContactTable = std::array<ContactParams, 3>;

// E* = ((1-nu_i^2)/E_i + (1-nu_j^2)/E_j)^-1
double effective_modulus(const Material& a, const Material& b);
// G* = ((2-nu_i)/G_i + (2-nu_j)/G_j)^-1
double effective_shear_modulus(const Material& a, const Material& b);
inline double effective_radius(double ri, double rj) { return ri * rj / (ri + rj); }
inline double effective_mass(double mi, double mj) { return mi * mj / (mi + mj); }
// beta = -ln(e) / sqrt(pi^2 + ln(e)^2); finite limit 1 at e -> 0, 0 at e = 1.
double damping_ratio_beta(double e);
// Rayleigh time pi R sqrt(2 rho (1+nu)) / (sqrt(E) (0.163 nu + 0.8766)); physics.md uses
// rho (1 + nu) with the shear-wave form written through E.
double rayleigh_time(double radius, const Material& m);
// gamma_sim = gamma_ref (E_sim / E_ref)^(2/5): keeps adhesion physically equivalent when the
// modulus is lowered.
double scaled_surface_energy(double gamma_ref, double E_sim, double E_ref);
// JKR pull-off force 3/2 pi gamma R* (the largest tensile force a contact can carry).
inline double jkr_pull_off_force(double gamma, double r_eff) {
  return 1.5 * 3.14159265358979323846 * gamma * r_eff;
}

}  // namespace ss
