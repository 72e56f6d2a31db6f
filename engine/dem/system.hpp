#pragma once
// The DEM system: composes the particle store, the box walls and periodic axes, the
// neighbour list and contact candidates, the pair and wall force passes, velocity-Verlet
// integration and the stability monitors of physics.md. Each of those lives in its own file
// of engine/dem/; this class owns their state and runs a step.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine/dem/box_wall.hpp"
#include "engine/dem/contact_candidates.hpp"
#include "engine/dem/contact_law.hpp"
#include "engine/dem/domain.hpp"
#include "engine/dem/integrator.hpp"
#include "engine/dem/monitors.hpp"
#include "engine/dem/neighbour_list.hpp"
#include "engine/dem/pair_forces.hpp"
#include "engine/dem/particle_store.hpp"
#include "engine/dem/thread_team.hpp"
#include "engine/dem/wall_candidates.hpp"
#include "engine/dem/wall_forces.hpp"
#include "engine/material.hpp"
#include "engine/run_outcome.hpp"
#include "engine/vec3.hpp"

namespace ss {

class StateWriter;
class StateReader;

struct SystemConfig {
  Material material;     // the powder's
  ContactTable contact;  // po/po, po/pl, po/bl
  Domain domain;
  double gravity = 9.81;  // along -z
  double dt = 0;          // required: set from dt_fraction * rayleigh_dt() or explicit
  double skin = 0;        // 0: 0.4 x the mean radius, set in initialize()
  // Contact candidates: list entries closer than R_i + R_j + candidate_margin x skin
  // (0 < fraction <= 1; at 1 every entry is a candidate until the next rebuild).
  double candidate_margin = 0.25;
  double overlap_abort = 0.05;  // delta / 2R above which the run stops as unstable
  double max_speed = 100.0;     // m/s; runaway above it
  int threads = 1;
  bool force_general_kernel = false;  // for tests: run the kernel with every effect compiled in
};

class System {
 public:
  // Systems at least this large sort their particles along the cell grid once at set-up
  // (neighbours close in memory); smaller ones keep the order particles were added in.
  static constexpr size_t kSortMinParticles = 1024;
  // Contacts evaluated per batch of the pair kernel.
  static constexpr size_t kPairBatch = PairForces::kBatch;
  // Systems smaller than this step on one thread (a team costs more than it saves).
  static constexpr size_t kParallelMinParticles = ss::kParallelMinParticles;
  System() = default;
  explicit System(SystemConfig cfg);

  // Set-up
  size_t add_particle(double radius, const Vec3& pos, const Vec3& vel = {}, const Vec3& w = {},
                      int64_t id = -1);
  size_t add_wall(const BoxWall& w);
  void set_kinematic(size_t i);  // prescribed motion: keeps its velocity, forces do not move it
  // Smallest Rayleigh time over particles and wall materials (physics.md time step).
  double rayleigh_dt() const;
  void set_dt(double dt) { cfg_.dt = dt; }
  void initialize();  // resolves effects, builds lists, computes the first forces

  // Run
  void step();
  // Steps until `n` steps are done or the status is no longer Ok. Returns steps done.
  int64_t run(int64_t n);

  // State
  ParticleStore& particles() { return p_; }
  const ParticleStore& particles() const { return p_; }
  std::vector<BoxWall>& walls() { return walls_; }
  const SystemConfig& config() const { return cfg_; }
  double time() const { return time_; }
  int64_t steps() const { return steps_; }
  double dt() const { return cfg_.dt; }
  RunOutcome status() const { return status_; }
  const std::string& reason() const { return reason_; }
  double max_overlap_ratio_seen() const { return monitor_.max_overlap_seen(); }
  double last_max_overlap_ratio() const { return monitor_.last_max_overlap(); }
  // Simulated time (s) at which max_overlap_ratio_seen() was reached.
  double max_overlap_time() const { return monitor_.max_overlap_time(); }
  // The largest delta/2R seen per contact kind: "pairs" (2 min(R_i, R_j)), then each wall by
  // name, in wall order.
  std::vector<std::pair<std::string, double>> max_overlap_by_contact() const {
    return monitor_.by_contact(walls_);
  }
  // The contact with the largest overlap now: which particles or wall, where, how fast. A
  // scan of every contact, for the reason of an unstable run.
  std::string describe_largest_overlap() const;
  ContactCounts contact_counts() const { return monitor_.counts(); }
  // Force the particles exerted on wall w during the last force evaluation (N), e.g. the
  // blade force; zero for an inactive wall.
  Vec3 wall_force(size_t w) const { return monitor_.wall_force(w); }
  int64_t rebuilds() const { return list_.builds(); }
  // Times the contact candidates were filtered from the neighbour list (every build, and
  // in between when the particles moved far enough).
  int64_t candidate_filters() const { return candidates_.filters(); }
  // Candidate pairs now and neighbour-list entries now (contact-law work per step).
  size_t candidate_pairs() const { return candidates_.pairs(); }
  size_t neighbour_entries() const { return list_.entries(); }
  const char* kernel_name() const { return kernel_name_; }

  double kinetic_energy() const { return ss::kinetic_energy(p_); }
  double potential_energy() const;  // gravity + Hertz elastic (no adhesion term)
  // Bytes held per particle in particle arrays, neighbour lists and contact history.
  size_t memory_bytes() const;
  // Mark the run failed/unstable from outside (e.g. a scene's own checks).
  void set_status(RunOutcome s, const std::string& reason);
  // Remove particles (e.g. powder that left the plate); history of the rest is kept.
  void remove_particles(const std::vector<size_t>& indices);

  // Checkpoints (engine/dem/checkpoint.hpp, system_state.cpp): the whole state a run needs
  // to continue exactly. load_state takes a System set up by the same scene (config, walls),
  // initialized or not, and replaces its particles, lists, history, walls' motion, monitors,
  // clock and status by the saved ones; its next step is the one the saved run would take.
  void save_state(StateWriter& out) const;
  void load_state(StateReader& in);

  // Relative vector x_j - x_i with the minimum image on periodic axes.
  Vec3 separation(size_t i, size_t j) const { return box_.separation(p_, i, j); }

 private:
  // Forces of every contact, gravity, the rolling limit and (with `kick`) the closing half
  // kick, in one parallel region.
  template <bool kAdhesion, bool kRolling>
  void forces(bool kick);
  void validate_and_wrap();
  void resolve_effects();
  void sort_spatially();
  void build_lists();
  void filter_candidates();
  bool needs_rebuild() const;
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s);
  int threads_now() const { return threads_for(p_.size(), cfg_.threads); }
  Material wall_material(const BoxWall& w) const {
    return w.has_material ? w.material : cfg_.material;
  }

  SystemConfig cfg_;
  ParticleStore p_;
  std::vector<BoxWall> walls_;
  PeriodicBox box_;
  // Contact constants per type pair and the kernels compiled for their effects.
  ContactConstants pair_constants_;
  std::vector<ContactConstants> wall_constants_;
  void (System::*force_kernel_)(bool) = nullptr;
  std::vector<WallKernel> wall_kernels_;
  const char* kernel_name_ = "";

  NeighbourList list_;
  ContactCandidates candidates_;
  WallCandidates wall_candidates_;
  PairForces pair_forces_;
  Integrator integrator_;
  ForcePassTally tally_;
  ContactMonitor monitor_;

  bool initialized_ = false;
  double time_ = 0;
  int64_t steps_ = 0;
  RunOutcome status_ = RunOutcome::Ok;
  std::string reason_;
};

}  // namespace ss
