// VTK XML PolyData snapshots: what a reader (ParaView's vtkXMLPolyDataReader) needs is there and
// the numbers read back are the particles written.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "engine/io/vtk_writer.hpp"

using namespace ss;

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The whitespace-separated numbers of the DataArray named `name` (plain string search: std::regex
// trips GCC 12's maybe-uninitialized warning under the sanitizers).
std::vector<double> data_array(const std::string& xml, const std::string& name) {
  const auto at = xml.find("Name=\"" + name + "\"");
  if (at == std::string::npos) return {};
  const auto open = xml.find('>', at), close = xml.find("</DataArray>", at);
  if (open == std::string::npos || close == std::string::npos || close < open) return {};
  std::istringstream in(xml.substr(open + 1, close - open - 1));
  std::vector<double> v;
  for (double x; in >> x;) v.push_back(x);
  return v;
}

std::string temp_dir() {
  const auto d = std::filesystem::temp_directory_path() /
                 ("ss_vtk_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                  "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d.string();
}

}  // namespace

TEST(VtkWriter, PolyDataHoldsEveryParticle) {
  ParticleStore p;
  auto add = [&](int64_t id, double x, double y, double z, double r, double vx) {
    p.id.push_back(id), p.x.push_back(x), p.y.push_back(y), p.z.push_back(z), p.r.push_back(r);
    p.vx.push_back(vx), p.vy.push_back(0), p.vz.push_back(-1.5);
    p.wx.push_back(0), p.wy.push_back(2e3), p.wz.push_back(0);
  };
  add(7, 1e-5, 2e-5, 3e-5, 9e-6, 0.25);
  add(9, -4e-5, 0.0, 1.2345678901e-4, 1.1e-5, -0.5);
  const std::string dir = temp_dir();
  write_vtp(dir + "/a.vtp", p, 0.0125);
  EXPECT_FALSE(std::filesystem::exists(dir + "/a.vtp.tmp"));
  const std::string xml = slurp(dir + "/a.vtp");
  EXPECT_NE(xml.find("<VTKFile type=\"PolyData\""), std::string::npos);
  EXPECT_NE(xml.find("NumberOfPoints=\"2\" NumberOfVerts=\"2\""), std::string::npos);
  EXPECT_EQ(data_array(xml, "TimeValue"), std::vector<double>{0.0125});
  const auto pos = data_array(xml, "position");
  ASSERT_EQ(pos.size(), 6u);
  EXPECT_DOUBLE_EQ(pos[0], 1e-5);
  EXPECT_DOUBLE_EQ(pos[3], -4e-5);
  // Every digit survives the text form (17 significant digits read back to the same double).
  EXPECT_EQ(pos[5], 1.2345678901e-4);
  EXPECT_EQ(data_array(xml, "id"), (std::vector<double>{7, 9}));
  EXPECT_EQ(data_array(xml, "radius"), (std::vector<double>{9e-6, 1.1e-5}));
  EXPECT_EQ(data_array(xml, "velocity"), (std::vector<double>{0.25, 0, -1.5, -0.5, 0, -1.5}));
  EXPECT_EQ(data_array(xml, "angular_velocity"), (std::vector<double>{0, 2e3, 0, 0, 2e3, 0}));
  // One vertex cell per point: connectivity 0..n-1, offsets 1..n.
  EXPECT_EQ(data_array(xml, "connectivity"), (std::vector<double>{0, 1}));
  EXPECT_EQ(data_array(xml, "offsets"), (std::vector<double>{1, 2}));
}

TEST(VtkWriter, CollectionListsSnapshotsWithTheirTimes) {
  const std::string dir = temp_dir();
  write_pvd(dir + "/s.pvd", {{0.0, "particles_0000.vtp"}, {0.002, "particles_0001.vtp"}});
  const std::string xml = slurp(dir + "/s.pvd");
  EXPECT_NE(xml.find("<VTKFile type=\"Collection\""), std::string::npos);
  EXPECT_NE(xml.find("timestep=\"0\" group=\"\" part=\"0\" file=\"particles_0000.vtp\""),
            std::string::npos);
  EXPECT_NE(xml.find("timestep=\"0.002\" group=\"\" part=\"0\" file=\"particles_0001.vtp\""),
            std::string::npos);
}

TEST(VtkWriter, UnwritablePathThrows) {
  ParticleStore p;
  EXPECT_THROW(write_vtp("/nonexistent-dir/x/a.vtp", p, 0), std::runtime_error);
}
