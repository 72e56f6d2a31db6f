#pragma once
// The DEM system: particles (structure of arrays), analytic box walls, periodic axes,
// Verlet neighbour lists with contact history, velocity-Verlet integration and the
// stability monitors of physics.md.
#include <array>
#include <limits>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine/contact_batch.hpp"
#include "engine/contact_law.hpp"
#include "engine/material.hpp"
#include "engine/run_outcome.hpp"
#include "engine/vec3.hpp"

namespace ss {

inline constexpr double kInf = std::numeric_limits<double>::infinity();

struct ParticleStore {
  std::vector<double> x, y, z, vx, vy, vz, wx, wy, wz;
  std::vector<double> fx, fy, fz, tx, ty, tz;
  std::vector<double> r, m, inv_m, inv_I;
  std::vector<double> roll;  // rolling-torque capacity sum_contacts mu_ro |F_n| R_i, per step
  std::vector<int64_t> id;
  size_t size() const { return x.size(); }
};

// An axis-aligned box with prescribed translation: plates, the blade, side and end walls.
// Faces, edges and corners contact through the closest point of the box to the sphere.
struct BoxWall {
  std::string name;
  Vec3 lo, hi;
  Vec3 velocity;
  ContactType type = ContactType::PoPl;
  bool has_material = false;  // false: the powder's material
  Material material;
  bool active = true;         // an inactive wall costs nothing (e.g. a blade at rest, far away)
};

struct Domain {
  std::array<bool, 3> periodic{false, false, false};
  std::array<double, 3> lo{0, 0, 0}, hi{0, 0, 0};  // used on periodic axes
};

struct SystemConfig {
  Material material;                // the powder's
  ContactTable contact;             // po/po, po/pl, po/bl
  Domain domain;
  double gravity = 9.81;            // along -z
  double dt = 0;                    // required: set from dt_fraction * rayleigh_dt() or explicit
  double skin = 0;                  // 0: 0.4 x the mean radius, set in initialize()
  // Contact candidates: list entries closer than R_i + R_j + candidate_margin x skin
  // (0 < fraction <= 1; at 1 every entry is a candidate until the next rebuild).
  double candidate_margin = 0.25;
  double overlap_abort = 0.05;      // delta / 2R above which the run stops as unstable
  double max_speed = 100.0;         // m/s; runaway above it
  int threads = 1;
  bool force_general_kernel = false;  // for tests: run the kernel with every effect compiled in
};

struct ContactCounts {
  size_t pair_contacts = 0;
  size_t wall_contacts = 0;
};

class System {
 public:
  // Systems at least this large sort their particles along the cell grid once at set-up
  // (neighbours close in memory); smaller ones keep the order particles were added in.
  static constexpr size_t kSortMinParticles = 1024;
  // Contacts evaluated per batch of the pair kernel (whole rows of the list are added
  // until the batch holds at least this many).
  static constexpr size_t kPairBatch = 512;
  // Systems smaller than this step on one thread (a team costs more than it saves).
  static constexpr size_t kParallelMinParticles = 2000;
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
  double max_overlap_ratio_seen() const { return max_overlap_seen_; }
  double last_max_overlap_ratio() const { return last_overlap_; }
  // Simulated time (s) at which max_overlap_ratio_seen() was reached.
  double max_overlap_time() const { return max_overlap_time_; }
  // The largest delta/2R seen per contact kind: "pairs" (2 min(R_i, R_j)), then each wall by
  // name, in wall order.
  std::vector<std::pair<std::string, double>> max_overlap_by_contact() const;
  // The contact with the largest overlap now: which particles or wall, where, how fast. A
  // scan of every contact, for the reason of an unstable run.
  std::string describe_largest_overlap() const;
  ContactCounts contact_counts() const { return counts_; }
  // Force the particles exerted on wall w during the last force evaluation (N), e.g. the
  // blade force; zero for an inactive wall.
  Vec3 wall_force(size_t w) const { return w < wall_force_.size() ? wall_force_[w] : Vec3{}; }
  int64_t rebuilds() const { return rebuilds_; }
  // Times the contact candidates were filtered from the neighbour list (every build, and
  // in between when the particles moved far enough).
  int64_t candidate_filters() const { return filters_; }
  // Candidate pairs now and neighbour-list entries now (contact-law work per step).
  size_t candidate_pairs() const { return ct_index_.size(); }
  size_t neighbour_entries() const { return nb_index_.size(); }
  const char* kernel_name() const { return kernel_name_; }

  double kinetic_energy() const;     // translational + rotational
  double potential_energy() const;   // gravity + Hertz elastic (no adhesion term)
  // Bytes held per particle in particle arrays, neighbour lists and contact history.
  size_t memory_bytes() const;
  // Mark the run failed/unstable from outside (e.g. a scene's own checks).
  void set_status(RunOutcome s, const std::string& reason);
  // Remove particles (e.g. powder that left the plate); history of the rest is kept.
  void remove_particles(const std::vector<size_t>& indices);

  // Relative vector x_j - x_i with the minimum image on periodic axes.
  Vec3 separation(size_t i, size_t j) const;

 private:
  // Forces of every contact, gravity, the rolling limit and (with `kick`) the closing half
  // kick, in one parallel region.
  template <bool kAdhesion, bool kRolling>
  void forces(bool kick);
  template <bool kAdhesion, bool kRolling>
  void wall_forces(size_t w, int thread);
  int threads_for(size_t n) const;
  void sort_spatially();
  void build_lists();
  void filter_candidates();
  bool needs_rebuild() const;
  Material wall_material(const BoxWall& w) const { return w.has_material ? w.material : cfg_.material; }

  SystemConfig cfg_;
  ParticleStore p_;
  std::vector<BoxWall> walls_;
  std::vector<ContactConstants> wall_constants_;
  ContactConstants pair_constants_;
  std::array<double, 3> period_{0, 0, 0};
  std::array<double, 3> half_period_{kInf, kInf, kInf};  // +inf on bounded axes

  // Half neighbour (Verlet) list in CSR form: pairs (i, j > i) closer than R_i + R_j + skin
  // at the last build; valid until the largest displacement reaches skin / 2.
  std::vector<int64_t> nb_offset_;
  std::vector<int32_t> nb_index_;
  // Contact candidates: the entries of the neighbour list closer than R_i + R_j + margin
  // (margin = skin / 4), filtered again whenever the particles may have moved margin / 2
  // since the last filter (bounded by the sum of the largest step displacements), and at
  // every list build. Every overlapping pair is a candidate, so the force loop scans these
  // instead of the whole list: in a resting bed that is a fraction of the entries. The
  // tangential history xi of each pair lives here (a pair out of the candidates is out of
  // contact and has none).
  std::vector<int64_t> ct_offset_;
  std::vector<int32_t> ct_index_;
  std::vector<double> hx_, hy_, hz_;
  std::vector<size_t> row_split_;  // rows of each thread in the pair loop
  std::vector<size_t> direct_from_, buffer_end_;  // per thread, see forces()
  double margin_ = 0;         // candidate margin (m)
  double margin_moved_ = 0;   // bound on any particle's displacement since the last filter
  int64_t filters_ = 0;
  // Per wall: candidate particles (sorted) and their history.
  struct WallList {
    std::vector<int32_t> index;
    std::vector<double> hx, hy, hz;
  };
  std::vector<WallList> wall_lists_;
  std::vector<double> x0_, y0_, z0_;  // positions at the last build
  std::vector<Vec3> wall_pos0_;       // wall lo corner at the last build
  std::vector<uint8_t> wall_active0_;  // wall activity at the last build
  double max_disp_ = 0;               // largest particle displacement since the build

  struct ThreadBuffer {
    std::vector<double> fx, fy, fz, tx, ty, tz, roll;
  };
  std::vector<ThreadBuffer> tbuf_;
  std::vector<PairBatch> batches_;  // per thread, kPairBatch + the longest list row

  void (System::*force_kernel_)(bool) = nullptr;
  std::vector<void (System::*)(size_t, int)> wall_kernels_;
  std::vector<double> tl_max_, tl_disp_;  // per-thread partial results of parallel loops
  std::vector<size_t> tl_count_, tl_wall_count_;
  std::vector<Vec3> tl_wall_force_;  // [thread * walls + wall]
  std::vector<double> tl_wall_max_;  // [thread * walls + wall]: the largest delta/2R
  std::vector<double> overlap_now_, overlap_seen_;  // [0] pairs, [1 + w] wall w
  double max_overlap_time_ = 0;
  std::vector<Vec3> wall_force_;
  const char* kernel_name_ = "";

  std::vector<uint8_t> kinematic_;
  bool any_rolling_ = false;
  bool initialized_ = false;
  double time_ = 0;
  int64_t steps_ = 0;
  int64_t rebuilds_ = 0;
  RunOutcome status_ = RunOutcome::Ok;
  std::string reason_;
  double max_overlap_seen_ = 0;
  double last_overlap_ = 0;
  ContactCounts counts_;
};

}  // namespace ss
