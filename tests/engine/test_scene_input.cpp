// Bad scenes are refused with a message naming the field and the allowed range.
#include <gtest/gtest.h>

#include "engine/scene.hpp"

using namespace ss;

namespace {
std::string error_of(const json& s) {
  try {
    parse_scene(s);
  } catch (const InputError& e) {
    return std::string(e.what()) + " |field=" + e.field();
  }
  return "";
}
}  // namespace

TEST(SceneInput, EveryPresetIsValid) {
  for (const auto& n : preset_names()) EXPECT_NO_THROW(parse_scene(preset_scene(n))) << n;
  EXPECT_THROW(preset_scene("nope"), InputError);
}

TEST(SceneInput, RestitutionOutsideUnitIntervalIsRefused) {
  for (double e : {-0.1, 1.5}) {
    json s = preset_scene("collision");
    s["contact"]["po/pl"]["restitution"] = e;
    const std::string msg = error_of(s);
    EXPECT_NE(msg.find("contact.po/pl.restitution"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[0, 1]"), std::string::npos) << msg;
  }
}

TEST(SceneInput, UnknownKeysAreRefused) {
  json s = preset_scene("rolling");
  s["radius_mm"] = 1.0;
  EXPECT_NE(error_of(s).find("radius_mm: unknown key"), std::string::npos) << error_of(s);
  json t = preset_scene("rolling");
  t["contact"]["po/po"]["friction"] = 0.3;
  EXPECT_NE(error_of(t).find("contact.po/po.friction: unknown key"), std::string::npos);
  json u = preset_scene("rolling");
  u["material"]["E"] = 1.0;
  EXPECT_NE(error_of(u).find("material.E: unknown key"), std::string::npos);
}

TEST(SceneInput, WrongTypesAndRanges) {
  json s = preset_scene("collision");
  s["radii_um"] = {10.0, -5.0};
  EXPECT_NE(error_of(s).find("radii_um[1]"), std::string::npos) << error_of(s);
  s = preset_scene("collision");
  s["normal_velocity_m_s"] = "fast";
  EXPECT_NE(error_of(s).find("normal_velocity_m_s: must be a number"), std::string::npos);
  s = preset_scene("collision");
  s["normal_velocity_m_s"] = 0.0;
  EXPECT_NE(error_of(s).find("normal_velocity_m_s: must be in (0"), std::string::npos) << error_of(s);
  s = preset_scene("collision");
  s["material"]["nu"] = 0.5;
  EXPECT_NE(error_of(s).find("material.nu"), std::string::npos);
  s = preset_scene("collision");
  s["dt_fraction"] = 0.0;
  EXPECT_NE(error_of(s).find("dt_fraction"), std::string::npos);
  s = preset_scene("collision");
  s["kind"] = "explosion";
  EXPECT_NE(error_of(s).find("kind: must be one of"), std::string::npos);
  EXPECT_NE(error_of(json::array()).find("must be a JSON object"), std::string::npos);
}

TEST(SceneInput, MissingContactTypeIsRefusedUnlessAllIsGiven) {
  json s = preset_scene("collision");
  s["contact"].erase("po/bl");
  EXPECT_NE(error_of(s).find("contact.po/bl: is required"), std::string::npos) << error_of(s);
  s["contact"]["all"] = {{"surface_energy", 0.0}, {"sliding_friction", 0.5}, {"rolling_friction", 0.0},
                         {"restitution", 0.5}};
  EXPECT_EQ(error_of(s), "");
  // `all` supplies what a type leaves out.
  s["contact"]["po/po"] = {{"restitution", 0.2}};
  EXPECT_EQ(error_of(s), "");
}

TEST(SceneInput, SurfaceEnergyIsScaledWithModulus) {
  // gamma given at the reference modulus 2e8 Pa; at E = 2e7 the simulated pull-off force is
  // 3/2 pi gamma (0.1)^0.4 R*.
  json s = preset_scene("pull_off");
  s["material"]["E_Pa"] = 2e7;
  RunOptions o;
  Result r = parse_scene(s)->run(o);
  ASSERT_EQ(r.status, RunOutcome::Ok);
  const double expected = 1.5 * M_PI * 0.5e-3 * std::pow(0.1, 0.4) * 5e-6;
  EXPECT_NEAR(r.metrics["pull_off_force_N"].get<double>(), expected, 0.01 * expected);
}

#include <unistd.h>

#include "engine/io/lammps_data.hpp"

TEST(SceneInput, InitialStateBoxMustMatchThePeriodicBox) {
  // A 100 x 100 um periodic state: the scene must state the same periodic lengths.
  LammpsSphereData d;
  d.resize(1);
  d.id[0] = 1, d.type[0] = 1, d.diameter[0] = 20e-6, d.density[0] = 7900;
  d.x[0] = 50e-6, d.y[0] = 50e-6, d.z[0] = 10e-6;
  d.box = {0, 100e-6, 0, 100e-6, 0, 100e-6};
  const std::string path = "/tmp/ss_state_" + std::to_string(::getpid()) + ".data";
  write_lammps_data(path, d);
  json s = preset_scene("packing");
  s.erase("particles");
  s.erase("diameter_um");
  s["initial_state"] = {{"lammps_data", path}};
  s["steps"] = 10;
  s["box_um"] = {100.0, 100.0, 100.0};
  EXPECT_EQ(error_of(s), "");
  s["box_um"] = {150.0, 100.0, 100.0};
  EXPECT_NE(error_of(s).find("box_um[0]: periodic length 150 um differs"), std::string::npos) << error_of(s);
  s["initial_state"] = {{"lammps_data", path + ".missing"}};
  EXPECT_NE(error_of(s).find("initial_state.lammps_data: cannot open"), std::string::npos);
  std::remove(path.c_str());
}
