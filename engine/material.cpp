// Materials and contact parameters: validation and the equivalent quantities (material.hpp).
#include "engine/material.hpp"

#include <cmath>
#include <numbers>

namespace ss {

double effective_modulus(const Material& a, const Material& b) {
  return 1.0 / ((1.0 - a.nu * a.nu) / a.E + (1.0 - b.nu * b.nu) / b.E);
}

double effective_shear_modulus(const Material& a, const Material& b) {
  return 1.0 / ((2.0 - a.nu) / a.shear_modulus() + (2.0 - b.nu) / b.shear_modulus());
}

double damping_ratio_beta(double e) {
  if (e <= 0.0) return 1.0;  // limit of -ln e / sqrt(pi^2 + ln^2 e) as e -> 0
  if (e >= 1.0) return 0.0;
  double l = std::log(e);
  return -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

double rayleigh_time(double radius, const Material& m) {
  return std::numbers::pi * radius * std::sqrt(2.0 * m.rho * (1.0 + m.nu)) /
         (std::sqrt(m.E) * (0.163 * m.nu + 0.8766));
}

double scaled_surface_energy(double gamma_ref, double E_sim, double E_ref) {
  return gamma_ref * std::pow(E_sim / E_ref, 0.4);
}

}  // namespace ss
