// A packing scene's initial and final states as LAMMPS data files.
#include "engine/scenes/packing_state.hpp"

#include <fstream>
#include <numbers>

#include "engine/input_error.hpp"
#include "engine/io/lammps_data.hpp"

namespace ss {

LammpsBox read_packing_state_box(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw InputError("initial_state.lammps_data", "cannot open \"" + path + "\"");
  return read_lammps_data(path).box;
}

void load_packing_state(const std::string& path, System& sys, double scene_rho) {
  const LammpsSphereData d = read_lammps_data(path);
  (void)scene_rho;
  for (size_t k = 0; k < d.size(); ++k) {
    const double r = 0.5 * d.diameter[k];
    const size_t i = sys.add_particle(r, {d.x[k], d.y[k], d.z[k]}, {d.vx[k], d.vy[k], d.vz[k]},
                                      {d.wx[k], d.wy[k], d.wz[k]}, d.id[k]);
    auto& p = sys.particles();
    const double m = d.density[k] * 4.0 / 3.0 * std::numbers::pi * r * r * r;
    p.m[i] = m;
    p.inv_m[i] = 1.0 / m;
    p.inv_I[i] = 1.0 / (0.4 * m * r * r);
  }
}

void save_packing_state(const std::string& path, const System& sys) {
  const auto& p = sys.particles();
  LammpsSphereData d;
  d.title = "spreadsense final state (units si, atom_style sphere)";
  d.resize(p.size());
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  const auto& dom = sys.config().domain;
  for (size_t i = 0; i < p.size(); ++i) {
    d.id[i] = p.id[i];
    d.type[i] = 1;
    d.diameter[i] = 2 * p.r[i];
    d.density[i] = p.m[i] / (4.0 / 3.0 * std::numbers::pi * p.r[i] * p.r[i] * p.r[i]);
    d.x[i] = p.x[i], d.y[i] = p.y[i], d.z[i] = p.z[i];
    d.vx[i] = p.vx[i], d.vy[i] = p.vy[i], d.vz[i] = p.vz[i];
    d.wx[i] = p.wx[i], d.wy[i] = p.wy[i], d.wz[i] = p.wz[i];
    const double c[3] = {p.x[i], p.y[i], p.z[i]};
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], c[a] - p.r[i]), hi[a] = std::max(hi[a], c[a] + p.r[i]);
  }
  // Periodic axes keep the simulation box; bounded axes get the particles' extent.
  for (int a = 0; a < 3; ++a)
    if (dom.periodic[static_cast<size_t>(a)]) lo[a] = dom.lo[static_cast<size_t>(a)], hi[a] = dom.hi[static_cast<size_t>(a)];
  if (p.size() == 0) lo[0] = lo[1] = lo[2] = 0, hi[0] = hi[1] = hi[2] = 1e-6;
  d.box = {lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]};
  write_lammps_data(path, d);
}

}  // namespace ss
