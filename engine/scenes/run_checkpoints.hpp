#pragma once
// A run's checkpoints in its --checkpoint directory: when one is due (every N steps or S
// seconds of wall time, and when the run is cancelled), writing it beside the previous one
// (kept until the new one is complete), and finding the newest valid one to resume from.
// The scenes decide what goes into a checkpoint and where in their loops one may be taken
// (their pause points); this class only keeps the files.
#include <atomic>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "engine/dem/checkpoint.hpp"
#include "engine/scene.hpp"

namespace ss {

// The scene's identity for checkpoints: the SHA-256 of its JSON text (keys sorted), as a
// campaign's run hash is (orchestrator/campaign/campaign_plan.cpp), prefixed "sha256-".
std::string checkpoint_scene_hash(const nlohmann::json& scene);

class RunCheckpoints {
 public:
  explicit RunCheckpoints(const RunOptions& opts);

  bool enabled() const { return !o_.dir.empty(); }
  // The newest checkpoint in the directory that matches this run (binary, threads, scene);
  // each one skipped is reported on stderr with its reason. nullopt when there is none.
  std::optional<Checkpoint> newest() const;
  // Call where the run may stop and resume, at `step`, with `save(StateWriter&)` writing the
  // run's state. Writes a checkpoint when one is due or the run was cancelled. Returns false
  // when the run was cancelled (the caller stops it); true otherwise, and always when
  // checkpointing is off (the scene's own cancellation then applies).
  template <class Save>
  bool pause_point(int64_t step, Save&& save) {
    if (!enabled()) return true;
    const bool cancelled = cancel_ && cancel_->load();
    if (cancelled || due(step)) {
      if (step != last_step_ || !written_) {
        const double t0 = now();
        StateWriter out;
        save(out);
        write(step, out.bytes(), t0);
      }
    }
    return !cancelled;
  }
  // After a resume from `step`: the next checkpoint is counted from there; tells
  // RunOptions::resumed.
  void resumed_at(int64_t step);
  // For the result's timings.checkpoints: {"resumed_from_step" (null if none), "read_s" (from
  // opening the checkpoint to the state restored), "written", "write_s" (wall time spent
  // collecting and writing them), "last_bytes", "every_s", "every_steps"}.
  nlohmann::json summary() const;

 private:
  bool due(int64_t step) const;
  static double now();
  // `started`: when collecting the state began (write_s counts both).
  void write(int64_t step, const std::string& payload, double started);

  CheckpointOptions o_;
  CheckpointHeader header_;
  const std::atomic<bool>* cancel_;
  std::function<void(int64_t)> on_resumed_;
  int64_t last_step_ = 0;
  int64_t resumed_from_ = -1;
  mutable double read_started_ = 0;
  double read_s_ = 0;
  int64_t written_count_ = 0;
  double write_s_ = 0;
  size_t last_bytes_ = 0;
  double last_time_;
  bool written_ = false;
};

}  // namespace ss
