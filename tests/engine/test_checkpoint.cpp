// Checkpoints of a System (engine/dem/checkpoint.hpp): a run stopped at step k, saved to a
// file, restored into a fresh System and run on must end bit for bit where the run that never
// stopped ends, at 1 and 2 threads and at steps right before and right after a neighbour-list
// rebuild; and a damaged or foreign checkpoint is refused with the file and the reason.
#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <memory>
#include <string_view>

#include "engine/cli.hpp"
#include "engine/dem/checkpoint.hpp"
#include "engine/generation.hpp"
#include "engine/scene.hpp"
#include "engine/scenes/run_checkpoints.hpp"
#include "engine/util/rng.hpp"
#include "tests/temp_dir.hpp"

using namespace ss;

namespace {

constexpr const char* kScene = "packing-like-bed";

// Particles falling onto a plate in a box periodic in x and y, with adhesion and rolling
// friction, while a blade-like wall sweeps through: lists, history and walls all change.
std::unique_ptr<System> falling_bed(int threads, size_t particles) {
  SystemConfig cfg;
  for (auto& c : cfg.contact) c = {0.5e-3, 0.7, 0.05, 0.6};
  cfg.threads = threads;
  cfg.skin = 1e-6;  // a thin skin: the list is rebuilt every few dozen steps
  cfg.domain.periodic = {true, true, false};
  const double side = particles > 1000 ? 300e-6 : 150e-6;
  cfg.domain.hi = {side, side, 0};
  auto sys = std::make_unique<System>(cfg);
  Rng rng = Rng::for_scene(7);
  std::vector<double> radii(particles);
  for (auto& r : radii) r = rng.uniform(5e-6, 12e-6);
  PlacementRegion reg;
  // About a third of the region's volume is powder.
  reg.hi = {side, side,
            120e-6 * static_cast<double>(particles) / 300.0 * (150e-6 / side) * (150e-6 / side)};
  reg.periodic = {true, true, false};
  const auto pos = place_without_overlap(radii, reg, rng);
  for (size_t i = 0; i < radii.size(); ++i) sys->add_particle(radii[i], pos[i], {0.1, 0, -0.5});
  BoxWall plate;
  plate.name = "plate";
  plate.lo = {-1, -1, -1e-3};
  plate.hi = {1, 1, 0};
  sys->add_wall(plate);
  BoxWall blade;
  blade.name = "blade";
  blade.lo = {-80e-6, -1, 0};
  blade.hi = {-20e-6, 1, 1};
  blade.velocity = {0.1, 0, 0};
  blade.type = ContactType::PoBl;
  sys->add_wall(blade);
  sys->set_dt(0.1 * sys->rayleigh_dt());
  return sys;
}

// Each particle array's bytes, in SS_PARTICLE_ARRAYS order.
std::vector<std::string_view> raw_arrays(const ParticleStore& p) {
  std::vector<std::string_view> out;
  p.for_each([&](const auto& v) {
    out.emplace_back(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(v[0]));
  });
  return out;
}

void expect_identical(const System& a, const System& b, const std::string& what) {
  ASSERT_EQ(a.particles().size(), b.particles().size()) << what;
  const char* names[] = {
#define SS_NAME_OF(type, name) #name,
      SS_PARTICLE_ARRAYS(SS_NAME_OF)
#undef SS_NAME_OF
  };
  const auto ours = raw_arrays(a.particles()), theirs = raw_arrays(b.particles());
  for (size_t k = 0; k < ours.size(); ++k)
    EXPECT_TRUE(ours[k] == theirs[k]) << what << ": array " << names[k] << " differs";
  EXPECT_EQ(a.steps(), b.steps()) << what;
  EXPECT_EQ(a.time(), b.time()) << what;
  EXPECT_EQ(a.rebuilds(), b.rebuilds()) << what;
  EXPECT_EQ(a.candidate_filters(), b.candidate_filters()) << what;
  EXPECT_EQ(a.max_overlap_ratio_seen(), b.max_overlap_ratio_seen()) << what;
  EXPECT_EQ(a.memory_bytes(), b.memory_bytes()) << what;
  for (size_t w = 0; w < 2; ++w) EXPECT_EQ(a.wall_force(w).x, b.wall_force(w).x) << what;
  EXPECT_EQ(a.status(), b.status()) << what;
}

CheckpointHeader header_for(const System& sys) {
  return {checkpoint_build_id(), sys.config().threads, kScene, sys.steps()};
}

void save(const System& sys, const std::string& path) {
  StateWriter out;
  sys.save_state(out);
  write_checkpoint(path, header_for(sys), out.bytes());
}

void restore(System& sys, const std::string& path) {
  const Checkpoint c = read_checkpoint(path, header_for(sys));
  StateReader in(c.payload, path);
  sys.load_state(in);
  in.expect_end();
}

// Steps k at which the next step rebuilds the list (before) and at which the last one did
// (after), from a probe run of n steps.
std::vector<int64_t> steps_around_rebuilds(int threads, size_t particles, int64_t n) {
  auto probe = falling_bed(threads, particles);
  probe->initialize();
  std::vector<int64_t> before, after;
  int64_t last = probe->rebuilds();
  for (int64_t k = 1; k < n; ++k) {
    probe->step();
    if (probe->rebuilds() != last) {
      if (k > 1) before.push_back(k - 1);
      after.push_back(k);
      last = probe->rebuilds();
    }
  }
  EXPECT_GE(after.size(), 2u) << "the probe run should rebuild its list several times";
  std::vector<int64_t> ks = {1, n / 3};
  if (!before.empty()) ks.push_back(before[before.size() / 2]);
  if (!after.empty()) ks.push_back(after[after.size() / 2]);
  return ks;
}

void check_resume_is_exact(int threads, size_t particles, int64_t n) {
  ss::testing::TempDir dir("ss-ckpt");
  auto straight = falling_bed(threads, particles);
  straight->initialize();
  straight->run(n);
  ASSERT_EQ(straight->status(), RunOutcome::Ok) << straight->reason();
  for (const int64_t k : steps_around_rebuilds(threads, particles, n)) {
    const std::string what =
        std::to_string(threads) + " threads, stopped at step " + std::to_string(k);
    auto first = falling_bed(threads, particles);
    first->initialize();
    first->run(k);
    save(*first, dir.file("k.ckpt"));
    first.reset();
    auto resumed = falling_bed(threads, particles);  // not initialized: the checkpoint does it
    restore(*resumed, dir.file("k.ckpt"));
    EXPECT_EQ(resumed->steps(), k) << what;
    resumed->run(n - k);
    expect_identical(*straight, *resumed, what);
  }
}

std::string read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), {}};
}
void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// The message read_checkpoint refuses `path` with (empty if it accepts it).
std::string refusal(const std::string& path, CheckpointHeader expected) {
  try {
    read_checkpoint(path, expected);
    return "";
  } catch (const CheckpointError& e) {
    return e.what();
  }
}

}  // namespace

TEST(Checkpoint, ResumeIsBitwiseExactOnOneThread) { check_resume_is_exact(1, 300, 600); }

TEST(Checkpoint, ResumeIsBitwiseExactOnTwoThreads) {
  static_assert(System::kParallelMinParticles < 2400);
  check_resume_is_exact(2, 2400, 300);
}

TEST(Checkpoint, TwoStopsInOneRunAreExact) {
  ss::testing::TempDir dir("ss-ckpt");
  auto straight = falling_bed(1, 300);
  straight->initialize();
  straight->run(300);
  auto sys = falling_bed(1, 300);
  sys->initialize();
  sys->run(90);
  save(*sys, dir.file("a.ckpt"));
  sys = falling_bed(1, 300);
  restore(*sys, dir.file("a.ckpt"));
  sys->run(111);
  save(*sys, dir.file("b.ckpt"));
  sys = falling_bed(1, 300);
  sys->initialize();  // an initialized System takes a checkpoint too
  restore(*sys, dir.file("b.ckpt"));
  sys->run(99);
  expect_identical(*straight, *sys, "two stops");
}

TEST(Checkpoint, DamagedOrForeignCheckpointsAreRefused) {
  ss::testing::TempDir dir("ss-ckpt");
  auto sys = falling_bed(1, 300);
  sys->initialize();
  sys->run(20);
  const std::string good = dir.file("good.ckpt");
  save(*sys, good);
  const CheckpointHeader expected = header_for(*sys);
  ASSERT_EQ(refusal(good, expected), "");
  const std::string bytes = read_bytes(good);
  const std::string bad = dir.file("bad.ckpt");
  auto refused = [&](const std::string& content, const std::string& why) {
    write_bytes(bad, content);
    const std::string msg = refusal(bad, expected);
    EXPECT_NE(msg.find(bad), std::string::npos) << msg;
    EXPECT_NE(msg.find(why), std::string::npos) << "expected \"" << why << "\" in: " << msg;
  };
  refused(bytes.substr(0, bytes.size() / 2), "truncated");
  refused(bytes.substr(0, 20), "truncated");
  refused(bytes.substr(0, bytes.size() - 1), "truncated");
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  refused(flipped, "checksum");
  std::string magic = bytes;
  magic[0] = 'X';
  refused(magic, "wrong magic");
  std::string version = bytes;
  version[8] = 9;  // the format version follows the 8-byte magic
  refused(version, "format version 9");
  refused("", "wrong magic");
  EXPECT_NE(refusal(dir.file("missing.ckpt"), expected).find("cannot be read"), std::string::npos);

  CheckpointHeader other_scene = expected;
  other_scene.scene_hash = "another-scene";
  EXPECT_NE(refusal(good, other_scene).find("belongs to scene \"packing-like-bed\""),
            std::string::npos);
  CheckpointHeader other_threads = expected;
  other_threads.threads = 2;
  EXPECT_NE(refusal(good, other_threads).find("1 threads, this run uses 2"), std::string::npos);
  CheckpointHeader other_build = expected;
  other_build.build_id = "another-build";
  EXPECT_NE(refusal(good, other_build).find("another build"), std::string::npos);
}

TEST(Checkpoint, StateOfAnotherSceneLayoutIsRefused) {
  ss::testing::TempDir dir("ss-ckpt");
  auto sys = falling_bed(1, 300);
  sys->initialize();
  sys->run(5);
  StateWriter out;
  sys->save_state(out);
  // A System with one wall fewer (another scene) must not take the state.
  SystemConfig cfg = sys->config();
  System other(cfg);
  other.add_wall(sys->walls()[0]);
  StateReader in(out.bytes(), "state");
  EXPECT_THROW(other.load_state(in), CheckpointError);
}

// The interval a run gets with --checkpoint and no interval: every 300 s, unless the scene's
// own estimate says it ends within 10 minutes (then only when it is stopped).
TEST(CheckpointDefaults, LongRunsEveryFiveMinutesShortRunsOnlyWhenStopped) {
  const auto interval_for = [](json scene) {
    const auto parsed = parse_scene(scene);
    const double estimate = parsed->estimate().is_object()
                                ? parsed->estimate().value("wall_time_s", -1.0)
                                : -1.0;
    CheckpointOptions o;
    o.dir = "ck";
    finish_checkpoint_options(o, scene, *parsed);
    EXPECT_EQ(o.scene_hash.rfind("sha256-", 0), 0u) << o.scene_hash;
    EXPECT_EQ(o.scene_hash.size(), 7u + 64u);
    return std::make_pair(o.every_s, estimate);
  };
  const auto [smoke_every, smoke_estimate] = interval_for(preset_scene("spreading-smoke"));
  ASSERT_GT(smoke_estimate, 0);
  ASSERT_LE(smoke_estimate, kShortRunS);
  EXPECT_EQ(smoke_every, 0);
  json paper = preset_scene("spreading-paper");
  const auto [paper_every, paper_estimate] = interval_for(paper);
  ASSERT_GT(paper_estimate, kShortRunS);
  EXPECT_EQ(paper_every, kDefaultCheckpointEveryS);
  // No estimate (packing): treated as long.
  EXPECT_EQ(interval_for(preset_scene("packing")).first, kDefaultCheckpointEveryS);
  // A given interval stands; the same scene text always has the same hash, another scene not.
  CheckpointOptions given;
  given.dir = "ck";
  given.every_steps = 1000;
  const json smoke = preset_scene("spreading-smoke");
  finish_checkpoint_options(given, smoke, *parse_scene(smoke));
  EXPECT_EQ(given.every_s, 0);
  EXPECT_EQ(given.every_steps, 1000);
  EXPECT_EQ(given.scene_hash, checkpoint_scene_hash(preset_scene("spreading-smoke")));
  EXPECT_NE(given.scene_hash, checkpoint_scene_hash(preset_scene("spreading-quick")));
}
