// VTK XML PolyData particle snapshots and their .pvd collection (vtk_writer.hpp).
#include "engine/io/vtk_writer.hpp"

#include <sstream>
#include <stdexcept>

#include "engine/util/file_io.hpp"

namespace ss {

namespace {

// The text `body` streams, doubles at 17 significant digits (max_digits10: they read back
// exactly), written atomically: a reader never sees half a file.
template <class Body>
void write_atomically(const std::string& path, Body body) {
  std::ostringstream out;
  out.precision(17);
  body(out);
  write_file_atomic(path, out.str());
}
void vector_array(std::ostream& out, const char* name, const std::vector<double>& a,
                  const std::vector<double>& b, const std::vector<double>& c) {
  out << "        <DataArray type=\"Float64\" Name=\"" << name
      << "\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (size_t i = 0; i < a.size(); ++i) out << "          " << a[i] << ' ' << b[i] << ' ' << c[i] << '\n';
  out << "        </DataArray>\n";
}

}  // namespace

void write_vtp(const std::string& path, const ParticleStore& p, double time_s) {
  const size_t n = p.size();
  write_atomically(path, [&](std::ostream& out) {
    out << "<?xml version=\"1.0\"?>\n"
           "<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
           "  <PolyData>\n"
           "    <FieldData>\n"
           "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" "
           "format=\"ascii\">"
        << time_s
        << "</DataArray>\n"
           "    </FieldData>\n"
           "    <Piece NumberOfPoints=\""
        << n << "\" NumberOfVerts=\"" << n
        << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n"
           "      <Points>\n";
    vector_array(out, "position", p.x, p.y, p.z);
    out << "      </Points>\n"
           "      <PointData Scalars=\"radius\" Vectors=\"velocity\">\n"
           "        <DataArray type=\"Int64\" Name=\"id\" format=\"ascii\">\n";
    for (size_t i = 0; i < n; ++i) out << "          " << p.id[i] << '\n';
    out << "        </DataArray>\n"
           "        <DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">\n";
    for (size_t i = 0; i < n; ++i) out << "          " << p.r[i] << '\n';
    out << "        </DataArray>\n";
    vector_array(out, "velocity", p.vx, p.vy, p.vz);
    vector_array(out, "angular_velocity", p.wx, p.wy, p.wz);
    out << "      </PointData>\n"
           "      <Verts>\n"
           "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
    for (size_t i = 0; i < n; ++i) out << "          " << i << '\n';
    out << "        </DataArray>\n"
           "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
    for (size_t i = 0; i < n; ++i) out << "          " << i + 1 << '\n';
    out << "        </DataArray>\n"
           "      </Verts>\n"
           "    </Piece>\n"
           "  </PolyData>\n"
           "</VTKFile>\n";
  });
}

void write_pvd(const std::string& path, const std::vector<VtkSnapshot>& snapshots) {
  write_atomically(path, [&](std::ostream& out) {
    out << "<?xml version=\"1.0\"?>\n"
           "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
           "  <Collection>\n";
    for (const auto& s : snapshots)
      out << "    <DataSet timestep=\"" << s.time_s << "\" group=\"\" part=\"0\" file=\"" << s.file
          << "\"/>\n";
    out << "  </Collection>\n"
           "</VTKFile>\n";
  });
}

}  // namespace ss
