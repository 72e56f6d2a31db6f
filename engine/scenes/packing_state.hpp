#pragma once
// Moving particle states between the engine and LAMMPS data files (atom_style sphere).
#include <string>

#include "engine/dem/system.hpp"

namespace ss {

// Adds the file's particles (with velocities and spins) to `sys`; the mass of each comes
// from its own density in the file.
void load_packing_state(const std::string& path, System& sys, double scene_rho);
void save_packing_state(const std::string& path, const System& sys);
// Reads and checks the file at parse time (before anything runs) and returns its box.
struct LammpsBox;
LammpsBox read_packing_state_box(const std::string& path);

}  // namespace ss
