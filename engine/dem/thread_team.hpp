#pragma once
// How the engine's parallel loops run: a team of threads (or none for one thread) and the
// fixed block of rows each thread owns, so every result is the same for a thread count.
#include <omp.h>

#include <cstddef>

namespace ss {

// Systems smaller than this step on one thread (a team costs more than it saves).
inline constexpr size_t kParallelMinParticles = 2000;

// Below a few thousand particles a step is too short to amortise a thread team.
inline int threads_for(size_t n, int threads) { return n >= kParallelMinParticles ? threads : 1; }

// Runs `body` on a team of nt threads. With one thread, directly: entering a parallel
// region costs futex calls even for a team of one. Loops in `body` may be work-shared
// (orphaned `omp for`) either way.
template <class F>
void run_team(int nt, F&& body) {
  if (nt > 1) {
#pragma omp parallel num_threads(nt)
    body();
  } else {
    body();
  }
}

// Thread t's contiguous block [begin, end) of n rows out of nt equal blocks.
struct RowBlock {
  size_t begin, end;
};
inline RowBlock row_block(size_t n, int t, int nt) {
  return {n * static_cast<size_t>(t) / static_cast<size_t>(nt),
          n * static_cast<size_t>(t + 1) / static_cast<size_t>(nt)};
}

}  // namespace ss
