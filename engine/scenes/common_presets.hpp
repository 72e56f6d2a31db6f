#pragma once
// The reference contact parameter set of spreading-scene.md, as scene JSON.
#include "engine/input_error.hpp"

namespace ss {

inline json reference_contact(double gamma_popo, double gamma_walls = 0.0) {
  auto one = [](double g) {
    return json{{"surface_energy", g}, {"sliding_friction", 0.7}, {"rolling_friction", 0.05},
                {"restitution", 0.6}};
  };
  return {{"po/po", one(gamma_popo)}, {"po/pl", one(gamma_walls)}, {"po/bl", one(gamma_walls)}};
}

inline json reference_common(const char* kind, double gravity) {
  return {{"kind", kind},
          {"material", {{"E_Pa", 2e8}, {"nu", 0.3}, {"rho_kg_m3", 7900}}},
          {"contact", reference_contact(0.0005)},
          {"dt_fraction", 0.1},
          {"seed", 1},
          {"replicate", 0},
          {"surface_energy_reference_E_Pa", 2e8},
          {"overlap_abort", 0.05},
          {"max_speed_m_s", 100.0},
          {"gravity_m_s2", gravity},
          {"kernel", "auto"}};
}

}  // namespace ss
