// LAMMPS data files (`atom_style sphere`): ss::parse_lammps_data, then, for what it accepts,
// the writer and a second read, which must give the same atoms back.
#include <cstring>

#include "engine/input_error.hpp"
#include "engine/io/lammps_data.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  ss::LammpsSphereData d;
  try {
    d = ss::parse_lammps_data(text, "fuzz.data");
  } catch (const ss::InputError& e) {
    if (std::strlen(e.what()) == 0) __builtin_trap();
    return 0;
  }
  // Whatever the reader accepts, the writer writes and the reader reads back bit for bit.
  const std::string again = ss::format_lammps_data(d);
  const auto back = ss::parse_lammps_data(again, "round-trip.data");
  if (back.size() != d.size() || back.id != d.id || back.type != d.type) __builtin_trap();
  for (std::size_t i = 0; i < d.size(); ++i)
    if (std::memcmp(&back.x[i], &d.x[i], sizeof(double)) != 0 ||
        std::memcmp(&back.diameter[i], &d.diameter[i], sizeof(double)) != 0)
      __builtin_trap();
  return 0;
}
