#pragma once
// The .vtp particle snapshots a spreading scene asks for (vtk_snapshots_ms): taken at the steps
// nearest the requested times, written only with an output directory, listed in the result.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "engine/scene.hpp"
#include "engine/io/vtk_writer.hpp"

namespace ss {

class VtkSnapshotSchedule {
 public:
  // Creates OUT/snapshots when there is something to write there.
  VtkSnapshotSchedule(const std::vector<double>& times_s, double dt, std::string out_dir);
  // Writes every snapshot whose step has come (the file and the updated .pvd collection).
  void take_due(const System& sys);
  // The step of the next snapshot still ahead of `step`, if any.
  std::optional<int64_t> next_step_after(int64_t step) const;
  // Series vtk_snapshots (time and file of each), with vtk_snapshots_skipped saying why some
  // requested times have none; nothing when none was requested.
  void write(Result& res) const;
  // The snapshots written so far, for a checkpoint (engine/dem/checkpoint.hpp archives).
  template <class Archive, class Self>
  static void state_fields(Archive& a, Self& s) {
    a.size_of(s.written_);
    for (auto& w : s.written_) a(w.time_s, w.file);
    a(s.next_);
  }

 private:
  std::vector<int64_t> steps_;
  std::vector<VtkSnapshot> written_;
  size_t next_ = 0;
  std::string out_dir_;
};

}  // namespace ss
