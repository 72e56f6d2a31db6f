#pragma once
// The pair pass of a force evaluation: particle-particle contact forces over the contact
// candidates, in batches (contact_batch.hpp), with the rows split among threads so that
// each sum is that of a plain loop over the list for a given thread count.
//
// Thread t owns rows [row_split[t], row_split[t+1]) and, since the list holds j > i,
// writes particles i >= row_split[t] only. Rows from direct_from[t] on reach no particle a
// lower thread writes, so they add into the particle arrays directly; the rows before it
// add into the thread's load buffer, whose span [row_split[t], buffer_end[t]) is zeroed at
// the start of the pass and added to the particles, in thread order, after it. Thread 0
// writes directly throughout.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/dem/contact_batch.hpp"
#include "engine/dem/contact_candidates.hpp"
#include "engine/dem/contact_law.hpp"
#include "engine/dem/domain.hpp"
#include "engine/dem/particle_store.hpp"

namespace ss {

// One thread's share of a pair pass.
struct PairTally {
  double max_overlap = 0;  // largest delta / (2 min(R_i, R_j))
  size_t contacts = 0;
};

class PairForces {
 public:
  // Contacts evaluated per batch (whole rows of the list are added until the batch holds
  // at least this many).
  static constexpr size_t kBatch = 512;

  // One load buffer per thread (thread 0's stays empty), for n particles.
  void reset_buffers(size_t n, int threads);
  // The same buffers for n particles (after a removal).
  void resize_buffers(size_t n);
  // After each filter of the candidates: batch room for the longest row, and the rows of
  // each of nt threads.
  void plan(const ContactCandidates& candidates, int64_t longest_row, int nt, int threads);

  // The steps of a pass, called by every thread t of the force region in this order.
  // Zeroes thread t's buffer span and (work-shared) the particles' loads.
  template <bool kRolling>
  void clear_loads(int t, ParticleStore& p);
  // Forces, torques and rolling capacities of thread t's rows.
  template <bool kAdhesion, bool kRolling>
  PairTally add_forces(int t, ParticleStore& p, ContactCandidates& candidates,
                       const ContactConstants& cc, const PeriodicBox& box, double dt);
  // After all threads' rows (a barrier): adds the buffers to the particles in thread order
  // and then gravity, in one work-shared pass over the particles.
  template <bool kRolling>
  void collect_loads(int nt, ParticleStore& p, double gravity);

  size_t bytes() const;

  // The shapes of the load buffers and batches for a checkpoint (their contents are scratch,
  // rewritten by every pass; the shapes keep memory figures and reallocations as they were).
  // The row plan is not saved: plan() makes it again from the candidates.
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a.size_of(s.buffers_);
    for (auto& b : s.buffers_) b.for_each([&](auto& v) { a.shape(v); });
    a.size_of(s.batches_);
    for (auto& b : s.batches_) {
      uint64_t room = b.capacity();
      a(room);
      if constexpr (Archive::kLoading) b.resize(room);
    }
  }

 private:
  std::vector<size_t> row_split_;    // rows of each thread
  std::vector<size_t> direct_from_;  // per thread: first row written directly
  std::vector<size_t> buffer_end_;   // per thread: end of the span its buffered rows write
  std::vector<LoadBuffer> buffers_;
  std::vector<PairBatch> batches_;  // per thread, kBatch + the longest row
};

}  // namespace ss
