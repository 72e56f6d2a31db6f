#pragma once
// The stability monitors of physics.md and the system's diagnostics: the largest overlap per
// contact kind (pairs, each wall) now and over the run, contact counts and wall forces of
// the last force pass, the reasons a run stops as unstable (runaway or non-finite speed,
// overlap above the abort threshold, with the contact that has the largest overlap), and
// the kinetic and potential energies.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine/dem/box_wall.hpp"
#include "engine/dem/contact_candidates.hpp"
#include "engine/dem/contact_law.hpp"
#include "engine/dem/domain.hpp"
#include "engine/dem/neighbour_list.hpp"
#include "engine/dem/pair_forces.hpp"
#include "engine/dem/particle_store.hpp"
#include "engine/dem/wall_candidates.hpp"
#include "engine/dem/wall_forces.hpp"

namespace ss {

struct ContactCounts {
  size_t pair_contacts = 0;
  size_t wall_contacts = 0;
};

// Per-thread results of one force pass, combined by ContactMonitor::collect.
struct ForcePassTally {
  std::vector<PairTally> pairs;  // [thread]
  std::vector<WallTally> walls;  // [thread * walls + wall]
  void reset(int threads, size_t walls);
};

class ContactMonitor {
 public:
  // Combines the threads' results of the force pass done at simulated time `time`.
  void collect(const ForcePassTally& tally, int nt, size_t walls, double time);

  double last_max_overlap() const { return last_overlap_; }
  double max_overlap_seen() const { return max_overlap_seen_; }
  double max_overlap_time() const { return max_overlap_time_; }
  // The largest delta/2R seen: "pairs", then each wall by name, in wall order.
  std::vector<std::pair<std::string, double>> by_contact(const std::vector<BoxWall>& walls) const;
  ContactCounts counts() const { return counts_; }
  Vec3 wall_force(size_t w) const { return w < wall_force_.size() ? wall_force_[w] : Vec3{}; }

  // The monitors for a checkpoint (see NeighbourList::state_fields).
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.overlap_now_, s.overlap_seen_, s.last_overlap_, s.max_overlap_seen_, s.max_overlap_time_,
      s.counts_, s.wall_force_);
  }

 private:
  std::vector<double> overlap_now_, overlap_seen_;  // [0] pairs, [1 + w] wall w
  double last_overlap_ = 0;
  double max_overlap_seen_ = 0;
  double max_overlap_time_ = 0;
  ContactCounts counts_;
  std::vector<Vec3> wall_force_;
};

// Why a run with largest speed squared vmax2 is unstable at step `step`; empty if it is not.
std::string speed_problem(double vmax2, double max_speed, int64_t step);
std::string overlap_reason(double ratio, double abort, int64_t step, double time,
                           const std::string& largest);
std::string non_finite_overlap_reason(int64_t step);
// Why a run whose largest overlap ratio is `ratio` is unstable; empty if it is not.
// largest() describes the contact with the largest overlap (asked only for a finite ratio).
template <class Describe>
std::string overlap_problem(double ratio, double abort, int64_t step, double time,
                            Describe&& largest) {
  if (ratio <= abort) return {};
  return std::isfinite(ratio) ? overlap_reason(ratio, abort, step, time, largest())
                              : non_finite_overlap_reason(step);
}

// The contact with the largest overlap now: which particles or wall, where, how fast. A scan
// of every candidate pair and wall contact, for the reason of an unstable run.
std::string describe_largest_overlap(const ParticleStore& p, const PeriodicBox& box,
                                     const ContactCandidates& candidates,
                                     const std::vector<BoxWall>& walls,
                                     const WallCandidates& wall_candidates);

// Translational + rotational, of the particles not moved kinematically.
double kinetic_energy(const ParticleStore& p);
// Gravity and the Hertz elastic energy of every contact (no adhesion term).
double potential_energy(const ParticleStore& p, const PeriodicBox& box, double gravity,
                        const NeighbourList& list, const ContactConstants& pair_constants,
                        const std::vector<BoxWall>& walls, const WallCandidates& wall_candidates,
                        const std::vector<ContactConstants>& wall_constants);

}  // namespace ss
