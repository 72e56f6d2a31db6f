#pragma once
// What the spreading scene measures while the blade travels (metrics.md): heap profiles and
// recoating angles, the flow-zone snapshot, the blade force, the heap's small/large particles;
// and the removal of powder that escaped past the plate. Each sampler observes the system
// after a step and writes its metrics and series into the result at the end.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/analysis/heap_metrics.hpp"
#include "engine/analysis/segregation.hpp"
#include "engine/scene.hpp"
#include "engine/scenes/spreading/params.hpp"
#include "engine/scenes/spreading/setup.hpp"

namespace ss {

// The blade's sweep: where its front face starts and how many steps it travels.
struct BladeTravel {
  double start_x = 0;  // [m]
  int64_t steps = 0;
};

// The heap geometry at a blade position: over the supply the heap rests on the feeding plate.
analysis::HeapGeometry heap_geometry(const SpreadingParams& P, double blade_front);

// Recoating angles: the heap measured at heap_samples blade positions over the building plate.
class HeapProfileSampler {
 public:
  explicit HeapProfileSampler(const SpreadingParams& P);
  void observe(const System& sys, double blade_front);
  // The angles' summaries (samples whose heap reaches the plate's far end left out), the full
  // RA_series, and the heap_profiles series.
  void write(Result& res) const;
  // What it has taken so far, for a checkpoint (engine/dem/checkpoint.hpp archives).
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.next_, s.samples_, s.profiles_);
  }

 private:
  const SpreadingParams& P_;
  std::vector<double> targets_;  // blade front positions [m]
  size_t next_ = 0;
  std::vector<analysis::HeapSample> samples_;
  json profiles_ = json::array();
};

// One flow-zone classification of the heap, when the blade reaches flow_snapshot_fraction.
class FlowSnapshotSampler {
 public:
  explicit FlowSnapshotSampler(const SpreadingParams& P);
  void observe(const System& sys, double blade_front);
  void write(Result& res) const;  // only once the snapshot was taken
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    auto& f = s.flow_;
    a(s.done_, f.blade_speed, f.indices, f.speed, f.surface_speed, f.linear, f.surface,
      f.linear_counts, f.surface_counts, s.snapshot_);
  }

 private:
  const SpreadingParams& P_;
  double target_;  // blade front position [m]
  bool done_;
  analysis::FlowZones flow_;
  json snapshot_;
};

// heap_small_large: the smallest (below D10) and largest (above D90) particles of the heap, at
// evenly spaced blade positions over the whole travel (supply and building plate).
class SmallLargeSampler {
 public:
  SmallLargeSampler(const SpreadingParams& P, const SupplyPowder& supply,
                    const BladeTravel& travel);
  void observe(const System& sys, double blade_front);
  void write(Result& res) const;
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.next_, s.samples_);
  }

 private:
  const SpreadingParams& P_;
  double r_small_, r_large_;
  std::vector<double> targets_;  // blade front positions [m]
  size_t next_ = 0;
  std::vector<analysis::SmallLargeSample> samples_;
};

// Blade force every step of the sweep: its maximum and mean, and a series of window means and
// maxima (about blade_force_points windows).
class BladeForceSampler {
 public:
  BladeForceSampler(const SpreadingParams& P, const BladeTravel& travel);
  void observe(const Vec3& force, double time, double blade_front, bool last_step);
  void write(Result& res) const;
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.max_, s.sum_, s.win_fx_, s.win_fz_, s.win_max_, s.n_, s.win_n_, s.t_, s.x_, s.fx_, s.fz_,
      s.fmax_);
  }

 private:
  const SpreadingParams& P_;
  int64_t stride_;  // steps per window
  double max_ = 0, sum_ = 0, win_fx_ = 0, win_fz_ = 0, win_max_ = 0;
  int64_t n_ = 0, win_n_ = 0;
  std::vector<double> t_, x_, fx_, fz_, fmax_;
};

// Every sampler of the sweep, observing in a fixed order after each step.
class SweepSamplers {
 public:
  SweepSamplers(const SpreadingParams& P, const SupplyPowder& supply, const BladeTravel& travel);
  // `blade_front`: x of the blade's front face (wall `blade_wall`) after the step.
  void observe(const System& sys, size_t blade_wall, double blade_front, bool last_step);
  // The segregation series only from a sound final state (as the bed's D43 profile).
  void write(Result& res, bool state_ok) const;
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    HeapProfileSampler::state_fields(a, s.heap_);
    FlowSnapshotSampler::state_fields(a, s.flow_);
    SmallLargeSampler::state_fields(a, s.small_large_);
    BladeForceSampler::state_fields(a, s.blade_force_);
  }

 private:
  const SpreadingParams& P_;
  HeapProfileSampler heap_;
  FlowSnapshotSampler flow_;
  SmallLargeSampler small_large_;
  BladeForceSampler blade_force_;
};

// Removes powder that escaped: a centre more than one largest diameter past the far end of the
// building plate, or below z = -d_max (fell off an edge); counts what it removed.
class EscapedPowderRemoval {
 public:
  EscapedPowderRemoval(const SpreadingParams& P, const SupplyPowder& supply);
  void remove_from(System& sys);
  size_t removed() const { return removed_; }
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a(s.removed_);
  }

 private:
  double x_beyond_, z_below_;
  size_t removed_ = 0;
};

}  // namespace ss
