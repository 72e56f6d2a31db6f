#pragma once
// VTK XML PolyData (.vtp) particle snapshots for ParaView, and the .pvd collection that makes a
// time series of them. Format: "VTK XML file formats" (kitware.com, VTK User's Guide, ch. 19):
// a <PolyData> piece with <Points> (Float64 x 3), one <Verts> cell per particle so that every
// representation shows them, and <PointData> arrays id, radius (for the "Point Gaussian" or
// glyph scale), velocity and angular_velocity. ASCII with 17 significant digits, so files can be read, diffed and read back exactly.
#include <string>
#include <vector>

#include "engine/dem/system.hpp"

namespace ss {

// Writes the particles of `p` to `path` atomically (a temporary file, then rename); `time_s`
// goes into the file's FieldData as TimeValue. Throws std::runtime_error if it cannot write.
void write_vtp(const std::string& path, const ParticleStore& p, double time_s);

struct VtkSnapshot {
  double time_s = 0;
  std::string file;  // relative to the .pvd's directory
};
// The ParaView collection file listing the snapshots with their times, written atomically.
void write_pvd(const std::string& path, const std::vector<VtkSnapshot>& snapshots);

}  // namespace ss
