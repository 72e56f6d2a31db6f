// The powder-spreading scene: a smoke run (bed, conservation, metrics present and finite,
// reproducibility) and the refusal of bad scenes.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <functional>
#include <string>

#include "engine/scene.hpp"
#include "engine/scenes/spreading/spreading_scene.hpp"

using namespace ss;

namespace {

Result run_scene(const json& scene) {
  RunOptions o;
  o.threads = 1;
  return parse_scene(scene)->run(o);
}

// One smoke run shared by the tests below (it is the expensive part of this suite).
const Result& smoke() {
  static const Result r = run_scene(preset_scene("spreading-smoke"));
  return r;
}

// A smaller scene for the reproducibility check (it runs twice).
json mini() {
  json s = preset_scene("spreading-smoke");
  s["supply_length_mm"] = 0.4;
  s["spreading_length_mm"] = 0.4;
  s["blind_length_mm"] = 0.1;
  s["analysis_length_mm"] = 0.2;
  s["rest_time_ms"] = 3.0;
  s["settle_time_ms"] = 0.5;
  s["heap_samples"] = 3;
  s["heap_small_large_samples"] = 4;
  return s;
}

// Every leaf number of a JSON value, with its path; null counts as a missing (NaN) value.
void for_each_leaf(const json& j, const std::string& path,
                   const std::function<void(const std::string&, const json&)>& f) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) for_each_leaf(*it, path + "." + it.key(), f);
  } else if (j.is_array()) {
    for (size_t k = 0; k < j.size(); ++k)
      for_each_leaf(j[k], path + "[" + std::to_string(k) + "]", f);
  } else {
    f(path, j);
  }
}

std::string refusal(const json& scene) {
  try {
    parse_scene(scene);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(SpreadingSmoke, RunsAndFormsABed) {
  const Result& r = smoke();
  ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
  const json& m = r.metrics;
  EXPECT_GT(m["H_mean_um"].get<double>(), 0.0);
  // A bed is a loose packing: denser than nothing, looser than the densest sphere packing.
  EXPECT_GT(m["phi_mean"].get<double>(), 0.0);
  EXPECT_LT(m["phi_mean"].get<double>(), 0.74);
  // The blade gap bounds the bed from above (plus at most one oversize particle's excess).
  EXPECT_LT(m["H_mean_um"].get<double>(),
            preset_scene("spreading-smoke")["spreading_height_um"].get<double>() +
                preset_scene("spreading-smoke")["powder"]["d_max_um"].get<double>());
  EXPECT_GT(m["particles_deposited"].get<int64_t>(), 0);
  EXPECT_LT(m["max_overlap_ratio"].get<double>(), 0.05);
}

TEST(SpreadingSmoke, ParticlesAreConserved) {
  const json& m = smoke().metrics;
  const int64_t gen = m["particles_generated"].get<int64_t>();
  EXPECT_GT(gen, 0);
  EXPECT_EQ(m["particles_deposited"].get<int64_t>() + m["particles_in_heap"].get<int64_t>() +
                m["particles_removed"].get<int64_t>(),
            gen);
  // The count the estimate announces is the count generated.
  const auto scene = parse_scene(preset_scene("spreading-smoke"));
  const auto* sp = dynamic_cast<const SpreadingScene*>(scene.get());
  ASSERT_NE(sp, nullptr);
  EXPECT_EQ(sp->estimate()["particles"].get<int64_t>(), gen);
}

TEST(SpreadingSmoke, EveryMetricPresentAndFinite) {
  const Result& r = smoke();
  ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
  const json& m = r.metrics;
  for (const char* key : {"H_mean_um",
                          "H_std_um",
                          "phi_mean",
                          "phi_std",
                          "empty_boxes",
                          "H_map_um",
                          "phi_map",
                          "D43_profile",
                          "D43_profile_vs_fraction",
                          "heap_small_large",
                          "RA_HL_deg",
                          "RA_attack_deg",
                          "RA_attack_std_deg",
                          "RA_series",
                          "outliers_dropped",
                          "flow_zones",
                          "max_overlap_ratio",
                          "blade_force_max_N",
                          "particles_generated",
                          "particles_deposited",
                          "particles_in_heap",
                          "particles_removed",
                          "generation_height_um"})
    EXPECT_TRUE(m.contains(key)) << key;
  for (const char* key : {"blade_force", "flow_snapshot", "heap_profiles"})
    EXPECT_TRUE(r.series.contains(key)) << key;
  for (const char* key : {"wall_time_s", "steps", "particles", "dt_s", "particle_steps_per_s"})
    EXPECT_TRUE(r.timings.contains(key)) << key;
  for_each_leaf(m, "metrics", [](const std::string& path, const json& v) {
    EXPECT_FALSE(v.is_null()) << path << " is null (an undefined value)";
    if (v.is_number()) {
      EXPECT_TRUE(std::isfinite(v.get<double>())) << path;
    }
  });
  EXPECT_GT(m["blade_force_max_N"].get<double>(), 0.0);
  EXPECT_EQ(m["RA_series"].size(), preset_scene("spreading-smoke")["heap_samples"].get<size_t>());
}

TEST(SpreadingSmoke, RecordSelectsMetrics) {
  // Only what the scene asks for is measured: without "heap" and "flow" there are no angles.
  json s = mini();
  s["record"] = {"bed"};
  s["settle_time_ms"] = 0.0;
  const Result r = run_scene(s);
  ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
  EXPECT_TRUE(r.metrics.contains("H_mean_um"));
  EXPECT_FALSE(r.metrics.contains("RA_HL_deg"));
  EXPECT_FALSE(r.metrics.contains("flow_zones"));
  EXPECT_FALSE(r.metrics.contains("blade_force_max_N"));
  EXPECT_FALSE(r.metrics.contains("D43_profile"));
}

TEST(SpreadingDeterminism, SameSeedSameResult) {
  const Result a = run_scene(mini());
  const Result b = run_scene(mini());
  ASSERT_EQ(a.status, RunOutcome::Ok) << a.reason;
  EXPECT_EQ(a.metrics.dump(), b.metrics.dump());
  EXPECT_EQ(a.series.dump(), b.series.dump());
}

TEST(SpreadingScene, EstimateCountsEveryPhase) {
  json s = preset_scene("spreading-paper");
  const auto scene = parse_scene(s);
  const auto* sp = dynamic_cast<const SpreadingScene*>(scene.get());
  ASSERT_NE(sp, nullptr);
  const json e = sp->estimate();
  const double dt = e["dt_s"].get<double>();
  // Rest and settle last their stated times; the blade covers supply + plate + its thickness.
  EXPECT_NEAR(e["steps"]["release_rest"].get<double>() * dt, 0.300, 1e-6);
  EXPECT_NEAR(e["steps"]["settle"].get<double>() * dt, 0.100, 1e-6);
  EXPECT_NEAR(e["steps"]["spreading"].get<double>() * dt * 0.050, 15e-3 + 15e-3 + 100e-6, 5e-6);
  EXPECT_DOUBLE_EQ(scene->estimated_particle_steps(),
                   e["particles"].get<double>() * e["steps"]["total"].get<double>());
  // spreading-scene.md: the reference is about 3e5 particles and 1e8 steps.
  EXPECT_GT(e["particles"].get<double>(), 1e5);
  EXPECT_LT(e["particles"].get<double>(), 1e6);
  EXPECT_GT(e["steps"]["total"].get<double>(), 3e7);
  EXPECT_LT(e["steps"]["total"].get<double>(), 3e8);
}

TEST(SpreadingScene, PresetsAreValidScenes) {
  for (const char* name :
       {"spreading-smoke", "spreading-quick", "spreading-standard", "spreading-paper"}) {
    const json s = preset_scene(name);
    EXPECT_NO_THROW(parse_scene(s)) << name;
  }
}

TEST(SpreadingScene, BadScenesAreRefusedNamingTheField) {
  const json base = preset_scene("spreading-smoke");
  auto with = [&](const std::function<void(json&)>& f) {
    json s = base;
    f(s);
    return refusal(s);
  };
  auto expect_field = [](const std::string& msg, const std::string& field) {
    EXPECT_NE(msg.find(field), std::string::npos)
        << "message \"" << msg << "\" should name " << field;
  };
  expect_field(with([](json& s) { s["supply_length_mm"] = -1.0; }), "supply_length_mm");
  expect_field(with([](json& s) { s["spreading_length_mm"] = -2.0; }), "spreading_length_mm");
  expect_field(with([](json& s) { s["width_um"] = -200.0; }), "width_um");
  expect_field(with([](json& s) { s["blade_thickness_um"] = -5.0; }), "blade_thickness_um");
  expect_field(with([](json& s) { s["spreading_height_um"] = 0.0; }), "spreading_height_um");
  expect_field(with([](json& s) { s["spreading_height_um"] = -60.0; }), "spreading_height_um");
  expect_field(with([](json& s) { s["contact"]["po/bl"]["restitution"] = 1.2; }),
               "contact.po/bl.restitution");
  expect_field(with([](json& s) { s["contact"]["po/po"]["restitution"] = -0.1; }),
               "contact.po/po.restitution");
  expect_field(with([](json& s) { s["blade_sped_mm_s"] = 50.0; }), "blade_sped_mm_s");
  expect_field(with([](json& s) { s["powder"]["D5O_um"] = 18.0; }), "powder.D5O_um");
  expect_field(with([](json& s) { s["powder"]["D90_um"] = 12.0; }), "powder.D90_um");
  expect_field(with([](json& s) { s["powder"]["porosity"] = 1.0; }), "powder.porosity");
  expect_field(with([](json& s) { s["record"] = {"bed", "beds"}; }), "record[1]");
  expect_field(with([](json& s) { s["analysis_length_mm"] = 5.0; }), "analysis_length_mm");
  expect_field(with([](json& s) { s["width_um"] = 60.0; }), "width_um");
  expect_field(with([](json& s) { s.erase("rest_time_ms"); }), "rest_time_ms");
  EXPECT_TRUE(with([](json&) {}).empty());
}

TEST(SpreadingScene, ReportsPhasesAndHonoursCancellation) {
  std::vector<std::string> phases;
  std::atomic<bool> cancel{false};
  RunOptions o;
  o.progress = [&](const RunProgress& p) {
    if (phases.empty() || phases.back() != p.phase) phases.push_back(p.phase);
    if (p.phase == "spreading") cancel = true;
  };
  o.cancel = &cancel;
  const Result r = parse_scene(mini())->run(o);
  EXPECT_EQ(r.status, RunOutcome::Cancelled);
  // Reports are throttled in wall time, so a short phase may go unreported; those reported
  // come in the scene's order, starting with the release.
  const std::vector<std::string> order = {"release", "rest", "spreading", "settle", "analysis"};
  ASSERT_FALSE(phases.empty());
  EXPECT_EQ(phases.front(), "release");
  EXPECT_NE(std::find(phases.begin(), phases.end(), "spreading"), phases.end());
  size_t at = 0;
  for (const auto& ph : phases) {
    while (at < order.size() && order[at] != ph) ++at;
    EXPECT_LT(at, order.size()) << "phase " << ph << " out of order or unknown";
  }
  // Stopped within a removal interval of the first spreading report, not at the end.
  EXPECT_LT(r.timings["steps"].get<double>(),
            parse_scene(mini())->estimated_particle_steps() / r.timings["particles"].get<double>());
}

TEST(SpreadingScene, VtkSnapshotsAtRequestedTimesChangeNothing) {
  json s = mini();
  s["record"] = {"bed"};
  s["settle_time_ms"] = 0.0;
  const Result plain = run_scene(s);
  ASSERT_EQ(plain.status, RunOutcome::Ok) << plain.reason;
  // 0 (the generated powder), one during the rest, one while the blade moves, one past the end.
  s["vtk_snapshots_ms"] = {0.0, 1.5, 3.5, 1e4};
  const auto dir = std::filesystem::temp_directory_path() / "ss_spreading_vtk";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  RunOptions o;
  o.threads = 1;
  o.out_dir = dir.string();
  const Result r = parse_scene(s)->run(o);
  ASSERT_EQ(r.status, RunOutcome::Ok) << r.reason;
  // Snapshots only look: the metrics are those of the run without them.
  EXPECT_EQ(r.metrics.dump(), plain.metrics.dump());
  ASSERT_TRUE(r.series.contains("vtk_snapshots"));
  const json& snaps = r.series["vtk_snapshots"];
  ASSERT_EQ(snaps.size(), 3u);
  EXPECT_TRUE(r.series.contains("vtk_snapshots_skipped"));
  const double dt = r.timings.value("dt_s", 0.0);
  const double want_ms[] = {0.0, 1.5, 3.5};
  for (size_t k = 0; k < 3; ++k) {
    // Each at the step nearest the requested time.
    if (dt > 0) {
      EXPECT_NEAR(snaps[k]["t_ms"].get<double>(), want_ms[k], 0.51 * dt * 1e3) << k;
    }
    const auto file = dir / snaps[k]["file"].get<std::string>();
    ASSERT_TRUE(std::filesystem::exists(file)) << file;
    std::ifstream in(file);
    std::stringstream xml;
    xml << in.rdbuf();
    const std::string text = xml.str();
    const auto at = text.find("NumberOfPoints=\"");
    ASSERT_NE(at, std::string::npos);
    const long n = std::stol(text.substr(at + 16));
    // Nothing is removed before the blade pushes powder off the plate's end.
    if (k < 2) {
      EXPECT_EQ(n, r.metrics["particles_generated"].get<long>()) << k;
    }
    EXPECT_GT(n, 0);
  }
  std::ifstream pvd(dir / "snapshots" / "particles.pvd");
  std::stringstream c;
  c << pvd.rdbuf();
  const std::string col = c.str();
  EXPECT_NE(col.find("particles_0000.vtp"), std::string::npos);
  EXPECT_NE(col.find("particles_0002.vtp"), std::string::npos);
  EXPECT_EQ(col.find("particles_0003.vtp"), std::string::npos);
  // Bad times are refused naming the field.
  s["vtk_snapshots_ms"] = {1.0, 1.0};
  EXPECT_NE(refusal(s).find("vtk_snapshots_ms[1]"), std::string::npos);
  s["vtk_snapshots_ms"] = {-1.0};
  EXPECT_NE(refusal(s).find("vtk_snapshots_ms[0]"), std::string::npos);
}
