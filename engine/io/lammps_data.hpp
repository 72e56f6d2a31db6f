#pragma once
// LAMMPS data files for `atom_style sphere`, read strictly and written so that LAMMPS
// `read_data` accepts them. Numbers are taken as LAMMPS `units si`: metres, kg/m^3, m/s,
// rad/s; nothing is converted.
//
// Accepted layout: a title line; header lines `N atoms`, `N atom types`, `xlo xhi`,
// `ylo yhi`, `zlo zhi` and optionally `xy xz yz` (all zero; tilted boxes are refused);
// `0 bonds` and the like are tolerated only with a zero count. Sections: `Atoms` (required,
// style comment `# sphere` or none), `Velocities` (optional, after Atoms), `Masses`
// (optional, checked and ignored: sphere style takes mass from diameter and density).
// `#` starts a comment anywhere. Any other section is refused by name.
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace ss {

struct LammpsBox {
  double xlo = 0, xhi = 0, ylo = 0, yhi = 0, zlo = 0, zhi = 0;
};

// Structure of arrays, one entry per atom, in file order. Velocities (v, w) and image
// flags are zero when the file has none.
struct LammpsSphereData {
  std::string title;
  int n_atom_types = 1;
  LammpsBox box;
  std::vector<int64_t> id;
  std::vector<int> type;
  std::vector<double> diameter;    // m
  std::vector<double> density;     // kg/m^3
  std::vector<double> x, y, z;     // m
  std::vector<int> ix, iy, iz;     // periodic image flags
  std::vector<double> vx, vy, vz;  // m/s
  std::vector<double> wx, wy, wz;  // rad/s

  size_t size() const { return id.size(); }
  void resize(size_t n);  // every per-atom array to n, new entries zero
};

// Largest atom count accepted, so a corrupt header cannot make us allocate without bound.
inline constexpr int64_t kLammpsMaxAtoms = 100'000'000;

// Reads and checks a file; throws ss::InputError whose field is "path:line".
LammpsSphereData read_lammps_data(const std::string& path);

// Same, from text in memory; `name` stands for the path in error messages.
LammpsSphereData parse_lammps_data(std::string_view text, const std::string& name);

// Checks what the reader checks (array sizes, unique positive ids, types in
// [1, n_atom_types], positive finite diameter and density, finite values, atoms inside the
// box); throws ss::InputError with field "data.<array>[i]".
void check_lammps_data(const LammpsSphereData& data);

// The file's text: shortest round-trip decimal form of every double, so reading it back
// gives bitwise equal values. Always writes image flags and a Velocities section.
std::string format_lammps_data(const LammpsSphereData& data);

// Checks, then writes path + ".tmp" and renames it over `path`, so readers never see a
// half-written file. Throws std::runtime_error on I/O failure.
void write_lammps_data(const std::string& path, const LammpsSphereData& data);

}  // namespace ss
